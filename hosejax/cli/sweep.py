"""`hosejax sweep`: run a YAML-configured sweep into an HDF5 file (alone or as one of N processes)."""

from __future__ import annotations

import json
import logging
import math
import re
import sys
from pathlib import Path

from hosejax.cli.common import UsageError, count, number

__all__ = ["add_parser", "run", "MAX_TIMEOUT_S"]

#: the one line `hosejax --help` shows for this command
HELP = "run a YAML-configured sweep into an HDF5 file (the main job)"

#: the longest timeout the flags take (seconds, 11.6 days): the runtime keeps them as 32-bit integers
MAX_TIMEOUT_S = 1_000_000


def add_parser(sub) -> None:
    sweep = sub.add_parser(
        "sweep",
        help=HELP,
        description="Run the sweep a YAML config describes (see configs/ and the docs) and stream its "
        "results into a netCDF-4 compatible HDF5 file. Ctrl-C stops cleanly; --resume continues.",
    )
    sweep.add_argument("config", metavar="CONFIG", help="the YAML config ('-': read it from stdin)")
    sweep.add_argument(
        "overrides",
        nargs="*",
        metavar="KEY=VALUE",
        help="config values that replace the file's, e.g. grid.u0.num=400 params.rho=9 "
        "compute=[equilibria] (YAML values; checked like the file)",
    )
    sweep.add_argument(
        "--print-config",
        action="store_true",
        help="print the resolved config (with overrides and defaults) as YAML and stop",
    )
    sweep.add_argument(
        "--json", action="store_true", help="print the run's summary as one JSON object"
    )
    sweep.add_argument(
        "--out", metavar="PATH", help="the result file (default: the config's output)"
    )
    sweep.add_argument("--resume", action="store_true", help="continue an interrupted result file")
    sweep.add_argument("--force", action="store_true", help="overwrite an existing result file")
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
    shares = sweep.add_argument_group(
        "array jobs (--share; see the docs)",
        "Split the sweep into N shares that run apart, in any order, with no coordinator (a SLURM "
        "job array, submitit, N shell jobs); hosejax merge RESULT.h5 assembles the result.",
    )
    shares.add_argument(
        "--share",
        metavar="I/N",
        help="compute share I of N alone into RESULT.h5.parts/ (0 <= I < N, counted from 0 like "
        "--process-id; a SLURM array --array=0-<N-1> gives --share "
        "$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT); excludes --coordinator, --num-processes "
        "and --process-id",
    )
    sweep.set_defaults(run=run)


def run(args) -> int:
    from hosejax.limits import no_hugepage_stalls
    from hosejax.sweep import distributed
    from hosejax.sweep.config import load_config
    from hosejax.sweep.runner import run_sweep
    from hosejax.sweep.share import run_share

    share = _share(args)
    cfg = load_config(args.config, args.overrides)
    no_hugepage_stalls()  # every chunk's results come to the host in fresh arrays
    if args.print_config:
        from hosejax.sweep.config import resolved_config

        sys.stdout.write(resolved_config(cfg))
        return 0
    out = Path(args.out) if args.out else cfg.output
    if args.out and out.suffix not in (".h5", ".nc", ".hdf5"):
        raise UsageError(f"--out {args.out}: give a file name ending in .h5")
    if args.single_process and args.coordinator is not None:
        raise UsageError("--single-process and --coordinator exclude each other")
    if args.heartbeat_timeout < 1:
        raise UsageError(f"--heartbeat-timeout must be at least 1 s, got {args.heartbeat_timeout}")
    group = None
    # the flags, else a cluster launcher's environment (srun, mpirun); a share runs alone
    if share is None and not args.single_process:
        group = distributed.initialize(
            args.coordinator,
            args.num_processes,
            args.process_id,
            heartbeat_timeout_s=args.heartbeat_timeout,
            init_timeout_s=max(1, math.ceil(args.startup_timeout)),
            log=logging.getLogger("hosejax.sweep.distributed").info,
        )

    # Ctrl-C and SIGTERM stop the run cleanly between chunks (see run_sweep)
    try:
        progress = not args.quiet and sys.stderr.isatty()
        if share is not None:
            summary = run_share(
                cfg, out, *share, resume=args.resume, force=args.force, progress=progress
            )
        else:
            summary = run_sweep(
                cfg,
                out,
                resume=args.resume,
                force=args.force,
                progress=progress,
                processes=group,
            )
    finally:
        if group is not None:
            distributed.leave(group)
    if args.json:
        print(json.dumps(summary_record(summary)))
        return 0
    if share is not None and summary.part is not None:
        print(_share_line(summary, *share))
        return 0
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


def _share(args) -> tuple[int, int] | None:
    """--share I/N as (I, N), or None; a malformed value, or one with the flags of a jax.distributed
    run, is a one-line `UsageError`."""
    if args.share is None:
        return None
    match = re.fullmatch(r"\s*(\d+)\s*/\s*(\d+)\s*", args.share, re.ASCII)
    if not match or not 0 <= int(match.group(1)) < int(match.group(2)):
        raise UsageError(
            f"--share {args.share!r}: give I/N, share I of N with whole numbers 0 <= I < N "
            "(counted from 0: --share 0/8 ... --share 7/8)"
        )
    given = [
        flag
        for flag, value in (
            ("--coordinator", args.coordinator),
            ("--num-processes", args.num_processes),
            ("--process-id", args.process_id),
        )
        if value is not None
    ]
    if given:
        raise UsageError(
            f"--share excludes {', '.join(given)}: a share runs alone, with no coordinator (those "
            "flags are for the processes of one jax.distributed run)"
        )
    return int(match.group(1)), int(match.group(2))


def _share_line(summary, index: int, count: int) -> str:
    merge = f"when all {count} shares are done: hosejax merge {summary.path}"
    if summary.status == "complete":
        return f"share {index} of {count} is already complete in {summary.part}; nothing to do ({merge})"
    kept = f", {summary.skipped_tasks} chunks kept from before" if summary.skipped_tasks else ""
    return (
        f"share {index} of {count}: wrote {summary.computed_tasks} chunks to {summary.part} in "
        f"{summary.elapsed_s:.1f} s (on {summary.devices}; compile {summary.compile_s:.1f} s{kept}); "
        f"{merge}"
    )


def summary_record(summary) -> dict:
    """The run's summary (`SweepSummary`) as plain JSON values: paths as strings, rates in points/s."""
    import dataclasses

    record = dataclasses.asdict(summary)
    for key in ("path", "part"):
        record[key] = None if record[key] is None else str(record[key])
    record["kind"] = "sweep"
    return record
