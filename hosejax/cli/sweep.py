"""`hosejax sweep`: run a YAML-configured sweep into an HDF5 file (alone or as one of N processes)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

from hosejax.cli.common import UsageError, count, number

__all__ = ["add_parser", "run", "MAX_TIMEOUT_S"]

#: the longest timeout the flags take (seconds, 11.6 days): the runtime keeps them as 32-bit integers
MAX_TIMEOUT_S = 1_000_000


def add_parser(sub) -> None:
    sweep = sub.add_parser(
        "sweep",
        help="run a YAML-configured sweep into an HDF5 file (the main job)",
        description="Run the sweep a YAML config describes (see configs/ and the docs) and stream its "
        "results into a netCDF-4 compatible HDF5 file. Ctrl-C stops cleanly; --resume continues.",
    )
    sweep.add_argument("config", metavar="CONFIG", help="the YAML config")
    sweep.add_argument(
        "--out", metavar="PATH", help="the result file (default: the config's output)"
    )
    sweep.add_argument("--resume", action="store_true", help="continue an interrupted result file")
    sweep.add_argument("--force", action="store_true", help="overwrite an existing result file")
    sweep.add_argument("--quiet", action="store_true", help="no progress bar")
    multi = sweep.add_argument_group(
        "multi-process runs (jax.distributed; see the docs)",
        "Start N processes with the same CONFIG and --coordinator, each with its own --process-id. "
        "Under srun or mpirun these come from the environment and the flags can be left out.",
    )
    multi.add_argument(
        "--coordinator", metavar="HOST:PORT", help="host of process 0 and a free port on it"
    )
    multi.add_argument("--num-processes", type=count(1), metavar="N", help="how many processes")
    multi.add_argument("--process-id", type=count(0), metavar="I", help="this process, 0 to N-1")
    multi.add_argument(
        "--startup-timeout",
        type=number(0, MAX_TIMEOUT_S, exclusive="lo"),
        default=120.0,
        metavar="SECONDS",
        help="multi-process runs: how long each process waits for the others to join "
        "(jax.distributed) before giving up (default 120)",
    )
    multi.add_argument(
        "--heartbeat-timeout",
        type=count(1, MAX_TIMEOUT_S),
        default=100,
        metavar="S",
        help="seconds without a heartbeat after which a process counts as dead and its chunks as "
        "missing (default 100)",
    )
    multi.add_argument(
        "--single-process",
        action="store_true",
        help="run alone even inside a cluster launcher's environment (srun, mpirun)",
    )
    sweep.set_defaults(run=run)


def run(args) -> int:
    from hosejax.sweep import distributed
    from hosejax.sweep.config import load_config
    from hosejax.sweep.runner import run_sweep

    cfg = load_config(args.config)
    out = Path(args.out) if args.out else cfg.output
    if args.out and out.suffix not in (".h5", ".nc", ".hdf5"):
        raise UsageError(f"--out {args.out}: give a file name ending in .h5")
    if args.single_process and args.coordinator is not None:
        raise UsageError("--single-process and --coordinator exclude each other")
    if args.heartbeat_timeout < 1:
        raise UsageError(f"--heartbeat-timeout must be at least 1 s, got {args.heartbeat_timeout}")
    group = None
    if not args.single_process:  # the flags, else a cluster launcher's environment (srun, mpirun)
        group = distributed.initialize(
            args.coordinator,
            args.num_processes,
            args.process_id,
            heartbeat_timeout_s=args.heartbeat_timeout,
            init_timeout_s=max(1, math.ceil(args.startup_timeout)),
            log=lambda msg: print(f"hosejax: {msg}", file=sys.stderr),
        )

    # Ctrl-C and SIGTERM stop the run cleanly between chunks (see run_sweep)
    try:
        summary = run_sweep(
            cfg,
            out,
            resume=args.resume,
            force=args.force,
            progress=not args.quiet and sys.stderr.isatty(),
            processes=group,
        )
    finally:
        if group is not None:
            distributed.leave(group)
    if summary.status == "part":
        print(
            f"process {group.process_id} of {group.num_processes}: wrote {summary.computed_tasks} "
            f"chunks to {summary.part} in {summary.elapsed_s:.1f} s; process 0 assembles {summary.path}"
        )
        return 0
    if summary.computed_tasks == 0 and summary.status == "complete":
        print(
            f"{summary.path} is already complete; nothing to do (plot it with: hosejax plot {summary.path})"
        )
        return 0
    big = summary.points >= 10_000 and summary.points_per_s > 0
    rate = f", {summary.points_per_s / 1e6:.2f} M points/s" if big else ""
    resumed = f", {summary.skipped_tasks} chunks kept from before" if summary.skipped_tasks else ""
    print(
        f"wrote {summary.path}: {summary.work} in {summary.elapsed_s:.1f} s "
        f"(on {summary.devices}{rate}; compile {summary.compile_s:.1f} s{resumed}); "
        f"plot it with: hosejax plot {summary.path}"
    )
    return 0
