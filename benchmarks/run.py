"""Benchmark runner: `make bench` (or `python benchmarks/run.py [--only NAME] [--quick]`).

Each workload runs hosejax side by side with the tool a user would otherwise pick, on the same inputs in
the same run, and reports rates and ratios. Results go to benchmarks/results/<name>.json (one JSON
record per workload, with the machine and versions) and a table is printed.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

#: workload name -> module in benchmarks/ with run(quick: bool) -> dict
WORKLOADS = {
    "camera": "bench_camera",
    "distributed": "bench_distributed",
    "equilibria": "bench_equilibria",
    "koopman": "bench_koopman",
    "mpoint": "bench_mpoint",
    "pack": "bench_pack",
    "trajectories": "bench_trajectories",
    "variational": "bench_variational",
}


def machine() -> dict:
    import jax

    import hosejax

    return {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "hosejax": hosejax.__version__,
        "jax": jax.__version__,
        "devices": [f"{d.platform}:{d.id}" for d in jax.devices()],
        "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=sorted(WORKLOADS), action="append")
    parser.add_argument("--quick", action="store_true", help="smaller sizes, for a smoke run")
    args = parser.parse_args(argv)
    out = HERE / "results"
    out.mkdir(exist_ok=True)
    info = machine()
    for name in args.only or WORKLOADS:
        module = importlib.import_module(WORKLOADS[name])
        record = {"workload": name, "machine": info, **module.run(quick=args.quick)}
        (out / f"{name}.json").write_text(json.dumps(record, indent=2))
        print(f"\n== {name}: {record['description']}")
        width = max(len(r["method"]) for r in record["rows"])
        for row in record["rows"]:
            extra = f"  {row['note']}" if row.get("note") else ""
            print(
                f"  {row['method']:<{width}}  {row['rate']:>14,.0f} {record['unit']}  x{row['ratio']:>9,.1f}{extra}"
            )
        for line in record.get("summary", []):
            print(f"  {line}")
        print(f"  (written to {out / (name + '.json')})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
