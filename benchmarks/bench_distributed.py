"""Scaling of one sweep over processes and devices: 1 process x 1 device, 1 x 2, and 2 processes x 1
device (jax.distributed on 127.0.0.1, gloo), each a fresh `hosejax sweep` command, in one run.

The processes of the 2 x 1 layout run bound to one core each, as `srun` binds its tasks, and once
unbound. The workload is a (u0, xi) grid with equilibria, stability and folds, and an ensemble of trajectories
at every grid point (adaptive diffrax solves: most of the time). Reported per layout: the wall time of
the whole command (start-up, connecting, compiling, computing, writing, merging), and the rate of
the trajectory phase alone. The baseline a user would otherwise use is the same sweep on one process
and one device. All three results are checked equal value for value.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

TEXT = """\
name: bench_distributed
model: tube3
params: {{rho: 9.0}}
grid:
  u0: {{start: 0.3, stop: 1.0, num: {n_u}}}
  xi: {{start: 0.5, stop: 5.0, num: {n_xi}}}
compute: [equilibria, stability, folds, trajectories]
fold_axis: u0
fold_samples: 512
chunk: 1000
trajectories:
  t1: 5.0
  saveat: {{num: 51}}
  x0: {{start: -1.5, stop: 9.0, num: {n_x}}}
  xdot0: {{start: -4.0, stop: 4.0, num: {n_v}}}
  rtol: 1e-8
  atol: 1e-8
  chunk: 500
output: {out}
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _pin(core: int) -> list[str]:
    """A command prefix that binds a process to one core, as srun's --cpu-bind does (Linux)."""
    taskset = shutil.which("taskset")
    return [taskset, "-c", str(core % (os.cpu_count() or 1))] if taskset else []


def _sweep(cfg: Path, out: Path, processes: int, devices: int, pinned: bool = False) -> float:
    env = dict(
        os.environ,
        HOSEJAX_CPU_DEVICES=str(devices),
        PYTHONWARNINGS="ignore",
        HOSEJAX_CACHE_DIR="off",
    )
    base = [sys.executable, "-m", "hosejax", "sweep", str(cfg), "--out", str(out), "--quiet"]
    base.append("--force")
    t0 = time.perf_counter()
    if processes == 1:
        res = subprocess.run(base, capture_output=True, text=True, env=env)
        codes = [(res.returncode, res.stderr)]
    else:
        port = _free_port()
        procs = [
            subprocess.Popen(
                (_pin(i) if pinned else [])
                + base
                + ["--coordinator", f"127.0.0.1:{port}", "--num-processes", str(processes)]
                + ["--process-id", str(i)],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
                env=env,
            )
            for i in range(processes)
        ]
        codes = [(p.wait(), p.communicate()[1]) for p in procs]
    wall = time.perf_counter() - t0
    for code, err in codes:
        if code != 0:
            raise RuntimeError(f"sweep failed ({processes} x {devices}): {err[-2000:]}")
    return wall


def _datasets(path: Path) -> dict:
    data = {}
    with h5py.File(path, "r") as f:
        f.visititems(
            lambda n, o: data.__setitem__(n, o[...]) if isinstance(o, h5py.Dataset) else None
        )
    return data


def run(quick: bool = False) -> dict:
    sizes = dict(n_u=4, n_xi=5, n_x=5, n_v=5) if quick else dict(n_u=20, n_xi=20, n_x=20, n_v=20)
    n_traj = sizes["n_u"] * sizes["n_xi"] * sizes["n_x"] * sizes["n_v"]
    rows, files = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cfg = tmp / "bench.yaml"
        cfg.write_text(TEXT.format(out=tmp / "unused.h5", **sizes))
        for processes, devices, pinned in (
            (1, 1, False),
            (1, 2, False),
            (2, 1, True),
            (2, 1, False),
        ):
            out = tmp / f"p{processes}d{devices}{'pinned' if pinned else ''}.h5"
            wall = _sweep(cfg, out, processes, devices, pinned)
            files[(processes, devices, pinned)] = _datasets(out)
            with h5py.File(out, "r") as f:
                in_run = float(f.attrs["elapsed_s"])  # from the start of the run to the merged file
                compile_s = float(f.attrs["compile_s"])  # the slowest process's
                merge_s = float(f.attrs.get("merge_s", 0.0))
            rows.append(
                {
                    "method": f"{processes} process{'es' if processes > 1 else ''} x "
                    f"{devices} device{'s' if devices > 1 else ''}"
                    + (", each bound to a core" if pinned else "")
                    + (", unbound" if processes > 1 and not pinned else ""),
                    "rate": n_traj / wall,
                    "seconds": wall,
                    "in_run_s": in_run,
                    "compile_s": compile_s,
                    "merge_s": merge_s,
                    "note": f"{wall:.1f} s wall = start-up + {in_run:.1f} s run "
                    f"(of which compiling {compile_s:.1f} s"
                    + (f", merging {merge_s:.2f} s)" if processes > 1 else ")"),
                }
            )
        reference = files[(1, 1, False)]
        for layout, data in files.items():
            assert data.keys() == reference.keys(), layout
            for k in reference:
                np.testing.assert_array_equal(data[k], reference[k], err_msg=f"{layout}: {k}")
    one = rows[0]["rate"]
    for row in rows:
        row["ratio"] = row["rate"] / one
    return {
        "description": f"one sweep: {sizes['n_u'] * sizes['n_xi']} grid points with equilibria, "
        f"stability and folds, and {n_traj:,} trajectories (rtol 1e-8); wall time of the whole "
        "command (fresh processes, no compilation cache)",
        "unit": "trajectories/s",
        "rows": rows,
        "summary": [
            f"1 process x 2 devices: x{rows[1]['ratio']:.2f}; 2 processes x 1 device: "
            f"x{rows[2]['ratio']:.2f} bound to a core each (as srun binds tasks), "
            f"x{rows[3]['ratio']:.2f} unbound (over 1 process x 1 device, on {os.cpu_count()} cores)",
            "the result files are identical value for value",
            "two processes compile the kernels at the same time on the shared cores (the compile "
            "column), and unbound, each XLA runtime sizes its thread pool to all cores and they "
            "contend; on separate hosts neither happens",
        ],
    }
