"""Run a sweep: chunks of the grid -> one compiled, sharded kernel -> streamed HDF5, resumable.

The data path runs one way: config -> grid -> kernel (per point, vmapped, sharded over the local
devices) -> store. Each chunk is one call of a kernel compiled ahead of time for the run's batch shape
(the last chunk is padded), so nothing recompiles per chunk. Chunk k+1 is dispatched before chunk k is
written (JAX dispatches asynchronously), so computing and writing overlap.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import os
import shutil
import signal
import sys
import threading
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from hosejax import devices as hdev
from hosejax.errors import UserError
from hosejax.spec import SweepConfig
from hosejax.sweep import tasks
from hosejax.sweep.tasks import layout
from hosejax.sweep.progress import Progress
from hosejax.sweep.store import (
    Layout,
    PartInfo,
    ResultError,
    ResultWriter,
    absorb_parts,
    check_resumable,
    part_files,
    part_path,
    parts_dir,
    read_part,
)

__all__ = [
    "SweepError",
    "SweepInterrupted",
    "SweepIncomplete",
    "SweepSummary",
    "run_sweep",
    "merge_parts",
    "layout",
]


class SweepError(UserError, ValueError):
    """The sweep cannot start as asked (an existing output, a config mismatch on resume)."""


class SweepInterrupted(UserError):
    """Ctrl-C or SIGTERM: what was written is kept; the message says how to resume."""

    exit_code = 130


class SweepIncomplete(UserError):
    """A multi-process run ended with chunks missing (a process died); the message says how to finish."""

    exit_code = 1


@dataclasses.dataclass(frozen=True)
class SweepSummary:
    path: Path
    status: str
    points: int
    computed_tasks: int
    skipped_tasks: int
    elapsed_s: float
    points_per_s: float
    compile_s: float
    devices: str
    work: str = ""  # what was computed, e.g. "30,000 points, 150 lines along u0"
    #: in a multi-process run: this process's part file (None for process 0, which writes `path`)
    part: Path | None = None
    processes: int = 1


def _describe_work(lay: Layout) -> str:
    def one(g):
        unit = g.unit
        if g.size == 1:  # "1 point", "1 line along u0", "1 trajectory", "1 parameter point"
            unit = (
                unit.replace("points", "point")
                .replace("lines", "line")
                .replace("trajectories", "trajectory")
            )
        return f"{g.size:,} {unit}"

    return ", ".join(one(g) for g in lay.groups)


class _StopRequest:
    signal_name: str | None = None


@contextlib.contextmanager
def _stop_between_chunks():
    """Ctrl-C / SIGTERM ask the run to stop at the next chunk boundary; a second one stops at once.

    (An exception raised by a signal in the middle of an HDF5 call can be swallowed by the library's
    callbacks, so the first signal only sets a flag that the loop checks.) SIGINT is caught even where
    the parent started us with it ignored, as background jobs are.
    """
    request = _StopRequest()
    if threading.current_thread() is not threading.main_thread():
        yield request
        return

    def handler(signum, frame):
        if request.signal_name is not None:
            raise KeyboardInterrupt
        request.signal_name = signal.Signals(signum).name

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield request
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def _round_up(n: int, k: int) -> int:
    return -(-n // k) * k


def _padded(block: np.ndarray, size: int) -> np.ndarray:
    """Pad a batch to `size` rows by repeating its last row (valid parameters, results discarded)."""
    if len(block) == size:
        return block
    return np.concatenate([block, np.repeat(block[-1:], size - len(block), axis=0)])


def _compile(fn, mesh, example_args, batched_argnums):
    """AOT-compile `fn` with the batch axis of `batched_argnums` split over the mesh's devices, followed
    by a separately compiled `tasks.assemble` (stacking in its own computation keeps XLA from
    recomputing the kernel per stacked element). Returns (run, compile seconds, input shardings).

    The kernel runs under `shard_map`: every device works on its own slice with no communication.
    Under plain sharding a vmapped adaptive ODE solve would agree across devices on every step whether
    any trajectory is still running (measured: 2 devices 3x slower than 1 for small chunks).
    """
    from jax.sharding import PartitionSpec

    batch = hdev.batch_sharding(mesh)
    rep = hdev.replicated(mesh)
    in_shardings = tuple(batch if i in batched_argnums else rep for i in range(len(example_args)))
    in_specs = tuple(
        PartitionSpec("batch") if i in batched_argnums else PartitionSpec()
        for i in range(len(example_args))
    )
    per_device = jax.shard_map(
        fn, mesh=mesh, in_specs=in_specs, out_specs=PartitionSpec("batch"), check_vma=False
    )
    t0 = time.perf_counter()
    compiled = (
        jax.jit(per_device, in_shardings=in_shardings, out_shardings=batch)
        .lower(*example_args)
        .compile()
    )
    shapes = compiled.out_info  # (no second trace of the kernel)
    stacker = (
        jax.jit(tasks.assemble, in_shardings=batch, out_shardings=batch).lower(shapes).compile()
    )

    def run(*args):
        return stacker(compiled(*args))

    return run, time.perf_counter() - t0, in_shardings


def _resume_command(cfg: SweepConfig, out: Path, distributed: bool) -> str:
    if distributed:
        return "start the same processes again with --resume (or one process with --resume)"
    how = (
        f"run: hosejax sweep {cfg.path} --resume"
        if cfg.path
        else "run the sweep again with --resume"
    )
    return how + (f" --out {out}" if out != cfg.output else "")


def _check_start(cfg: SweepConfig, out: Path, resume: bool, force: bool) -> None:
    """Refuse to start (SweepError) where the output exists and neither --resume nor --force says what
    to do with it, or where --resume would continue a file of another config. Reads only."""
    parts = part_files(out)
    if force or not (out.exists() or parts):
        return
    if not resume:
        if out.exists():
            raise SweepError(
                f"{out} exists; add --resume to continue it, or --force to overwrite it"
            )
        raise SweepError(
            f"{parts_dir(out)} holds the parts of an unfinished multi-process run of {out}; add "
            "--resume to finish it, or --force to start over"
        )
    try:
        if out.exists():
            check_resumable(out, cfg)
        for part in parts:
            check_resumable(part, cfg)
    except ResultError as err:
        raise SweepError(str(err)) from None


def _open_result(
    cfg: SweepConfig, out: Path, lay: Layout, resume: bool, force: bool, described: str, log
) -> ResultWriter:
    """Create the result file, or reopen it for --resume taking in the chunks of any parts left by a
    multi-process run (`_check_start` has said this is allowed)."""
    folder = parts_dir(out)
    if force and folder.exists():
        shutil.rmtree(folder)
    if out.exists() and not force:
        try:
            writer = ResultWriter.reopen(out, cfg, lay)
        except ResultError as err:
            raise SweepError(str(err)) from None
    else:
        if resume and not out.exists() and not folder.exists():
            log(f"{out} does not exist yet: starting the sweep from the beginning")
        writer = ResultWriter.create(out, cfg, lay, described, jax.__version__)
    parts = part_files(out)
    if parts:
        try:
            taken = absorb_parts(writer, parts, cfg.fingerprint())
        except ResultError as err:
            writer.close()
            raise SweepError(str(err)) from None
        log(f"took {taken} chunks from {len(parts)} part files in {folder}")
        for part in parts:  # every chunk they held is now flushed into the result
            part.unlink()
    return writer


def _finish_result(writer: ResultWriter) -> None:
    """Mark the result complete and remove the parts it was assembled from."""
    writer.finish()
    folder = parts_dir(writer.path)
    if folder.exists():
        shutil.rmtree(folder, ignore_errors=True)


def _describe_devices(lay: Layout, devices) -> str:
    # groups that run on one device (the m-point kernels) say so in the file and the summary
    return hdev.describe(devices[:1] if all(g.single_device for g in lay.groups) else devices)


def run_sweep(
    cfg: SweepConfig,
    out: Path | None = None,
    *,
    resume: bool = False,
    force: bool = False,
    progress: bool = False,
    devices=None,
    log=None,
    processes=None,
) -> SweepSummary:
    """Run (or continue) a sweep and return what happened.

    `out` defaults to the config's output. An existing file is continued with `resume=True` (only the
    missing chunks are computed; a file from another config is refused), replaced with `force=True`, and
    otherwise refused (`SweepError`). Ctrl-C raises `SweepInterrupted` after closing the file cleanly.

    `processes` (a `distributed.ProcessGroup`, after `distributed.initialize`) splits the run over the
    processes of a multi-process run; every process calls `run_sweep` with the same arguments.
    """
    log = log or (lambda msg: print(msg, file=sys.stderr))
    out = Path(out) if out is not None else cfg.output
    lay = layout(cfg)
    devices = list(jax.local_devices() if devices is None else devices)
    if processes is not None and processes.num_processes > 1:
        return _run_distributed(cfg, out, lay, devices, processes, resume, force, progress, log)
    described = _describe_devices(lay, devices)

    _check_start(cfg, out, resume, force)
    writer = _open_result(cfg, out, lay, resume, force, described, log)
    if not writer.missing.size:
        already = writer.status == "complete"
        if not already:
            _finish_result(writer)  # every chunk came from the parts
        writer.close()
        return SweepSummary(
            out,
            "complete",
            cfg.size,
            0,
            int(writer.done.size),
            0.0,
            0.0,
            0.0,
            described,
            _describe_work(lay),
        )

    return _compute(cfg, writer, lay, devices, described, progress, out, distributed=False)


def _compute(cfg, writer, lay, devices, described, progress, out, distributed, label=""):
    """Compute the chunks `writer` lacks on these devices; Ctrl-C / SIGTERM between chunks."""
    with _stop_between_chunks() as stop_request:
        return _run_tasks(
            cfg,
            writer,
            lay,
            hdev.batch_mesh(devices),
            len(devices),
            described,
            stop_request,
            progress,
            _resume_command(cfg, out, distributed),
            label,
        )


def _run_distributed(cfg, out, lay, devices, group, resume, force, progress, log) -> SweepSummary:
    """One process's side of a multi-process run (see `hosejax.sweep.distributed`)."""
    from hosejax.sweep import distributed as dist

    t_start = time.perf_counter()
    me, n = group.process_id, group.num_processes
    fingerprint = int.from_bytes(hashlib.sha256(cfg.fingerprint().encode()).digest()[:7], "little")
    out_id = int.from_bytes(hashlib.sha256(str(out.resolve()).encode()).digest()[:7], "little")

    # 1. every process checks that it can start; all stop if one cannot
    problem = None
    try:
        _check_start(cfg, out, resume, force)
    except SweepError as err:
        problem = err
    table = dist.gather([problem is None, fingerprint, out_id, len(devices)])
    if problem is not None:
        raise problem
    refused = [i for i in range(n) if not table[i, 0]]
    if refused:
        raise SweepError(
            f"process(es) {_ids(refused)} cannot start (see their messages); nothing was written"
        )
    differ = [i for i in range(n) if tuple(table[i, 1:3]) != tuple(table[0, 1:3])]
    if differ:
        raise SweepError(
            f"process(es) {_ids(differ)} were given another config or output than process 0; "
            "start every process with the same CONFIG (and --out)"
        )
    described = f"{n} processes, {int(table[:, 3].sum())} devices ({devices[0].platform})"

    # 2. process 0 opens the result (taking in old parts) and tells everyone the missing chunks
    n_tasks = lay.n_tasks
    message = np.zeros(n_tasks + 2, np.int64)  # [ok, token, missing chunk flags ...]
    if group.is_main:
        try:
            writer = _open_result(cfg, out, lay, resume, force, described, log)
            complete = not writer.missing.size
            if complete and writer.status != "complete":
                _finish_result(writer)
            missing = ~writer.done
            writer.close()
            token = int.from_bytes(os.urandom(6), "little")
            folder = parts_dir(out)
            if not complete:
                folder.mkdir(exist_ok=True)
                (folder / f".run-{token}").write_text(f"{n} processes\n")
            message[:2] = 1, token
            message[2:] = missing
        except (SweepError, ResultError, OSError) as err:
            problem = err
    message = dist.broadcast(message, is_source=group.is_main)
    if problem is not None:
        raise problem if isinstance(problem, SweepError) else SweepError(str(problem))
    if not message[0]:
        raise SweepError(f"process 0 could not open {out} (see its message); nothing was written")
    missing = message[2:].astype(bool)
    if not missing.any():
        return SweepSummary(
            out,
            "complete",
            cfg.size,
            0,
            n_tasks,
            0.0,
            0.0,
            0.0,
            described,
            _describe_work(lay),
            None,
            n,
        )
    token_file = parts_dir(out) / f".run-{int(message[1])}"
    sees = dist.gather([token_file.exists()])
    blind = [i for i in range(n) if not sees[i, 0]]
    if blind:
        raise SweepError(
            f"process(es) {_ids(blind)} cannot see {parts_dir(out)}, which process 0 created: the "
            "output folder must be on a filesystem every process shares (see the README)"
        )

    # 3. this process's share: every n-th missing chunk, into its own part file
    share = np.zeros(n_tasks, bool)
    share[np.flatnonzero(missing)[me::n]] = True
    part = part_path(out, me, n)
    writer = ResultWriter.create(
        part, cfg, lay, hdev.describe(devices), jax.__version__, PartInfo(me, n, share)
    )
    if share.any():
        mine = _compute(
            cfg, writer, lay, devices, described, progress, out, True, label=f"[{me}/{n}] "
        )
    else:
        writer.finish()
        writer.close()
        mine = SweepSummary(part, "complete", cfg.size, 0, 0, 0.0, 0.0, 0.0, described)

    # 4. the live processes meet; process 0 assembles the result from every part
    alive = dist.live_processes("hosejax-sweep-assemble")
    if not group.is_main:
        return dataclasses.replace(mine, path=out, status="part", part=part, processes=n)
    dead = [i for i in range(n) if i not in alive]
    return _assemble(cfg, out, lay, t_start, dead, n, described)


def _ids(ids) -> str:
    return ", ".join(str(i) for i in ids)


def _assemble(cfg, out, lay, t_start, dead, n, described) -> SweepSummary:
    parts = part_files(out)
    writer = ResultWriter.reopen(out, cfg, lay)
    try:
        t_merge = time.perf_counter()
        absorb_parts(writer, parts, cfg.fingerprint())
        writer.file.attrs["merge_s"] = time.perf_counter() - t_merge
        writer.file.attrs["processes"] = n
        infos = [read_part(p) for p in parts]
        grid_points = sum(i["grid_points"] for i in infos)
        grid_s = max((i["grid_s"] for i in infos), default=0.0)
        compile_s = max((i["compile_s"] for i in infos), default=0.0)
        elapsed = time.perf_counter() - t_start
        writer.add_timing(elapsed, grid_points, grid_s, compile_s)
        missing = writer.missing
        if missing.size:
            who = f"process(es) {_ids(dead)} stopped before finishing; " if dead else ""
            raise SweepIncomplete(
                f"{out} is incomplete: {missing.size} of {writer.done.size} chunks are missing "
                f"({who}their finished chunks are kept in {parts_dir(out)}); to finish it, "
                f"{_resume_command(cfg, out, distributed=True)}"
            )
        _finish_result(writer)
    finally:
        writer.close()
    computed = sum(i["chunks"] for i in infos)
    return SweepSummary(
        out,
        "complete",
        cfg.size,
        computed,
        int(writer.done.size) - computed,
        elapsed,
        grid_points / grid_s if grid_s > 0 else 0.0,
        compile_s,
        described,
        _describe_work(lay),
        None,
        n,
    )


def merge_parts(out: Path, log=None) -> tuple[ResultWriter, int]:
    """`hosejax merge`: assemble `out` from the parts a multi-process run left beside it.

    Returns (the closed writer, chunks taken). The config comes from the parts themselves."""
    from hosejax.sweep.config import parse_config

    out = Path(out)
    parts = part_files(out)
    if not parts:
        where = parts_dir(out)
        raise SweepError(
            f"{where}: no part files to merge (a multi-process run of {out} writes its parts there)"
        )
    info = read_part(parts[0])
    cfg = parse_config(info["config"], source=f"{parts[0]} (its stored config)")
    cfg = dataclasses.replace(cfg, name=info["name"], description=info["description"])
    if cfg.fingerprint() != info["fingerprint"]:
        raise SweepError(
            f"{parts[0]}: its stored config no longer gives the same sweep with this version of "
            "hosejax; finish the run with hosejax sweep CONFIG --resume instead"
        )
    lay = layout(cfg)
    for part in parts[1:]:
        try:
            check_resumable(part, cfg)
        except ResultError as err:
            raise SweepError(str(err)) from None
    n = info["num_processes"]
    described = f"{n} processes ({info['devices']} on process {info['process_id']})"
    if out.exists():
        try:
            writer = ResultWriter.reopen(out, cfg, lay)
        except ResultError as err:
            raise SweepError(str(err)) from None
    else:
        writer = ResultWriter.create(out, cfg, lay, described, jax.__version__)
    try:
        taken = absorb_parts(writer, parts, cfg.fingerprint())
        if not writer.missing.size:
            _finish_result(writer)
    finally:
        writer.close()
    return writer, taken


def _run_tasks(
    cfg, writer, lay, mesh, ndev, described, stop_request, progress, resume_hint, label=""
) -> SweepSummary:
    """Compute every chunk `writer` should hold and lacks, then finish it."""
    out = writer.path
    t_start = time.perf_counter()
    computed = 0
    skipped = int(writer.done.sum())
    compile_s = 0.0
    grid_s = 0.0
    grid_points = 0

    def check_stop():
        if stop_request.signal_name is not None:
            raise KeyboardInterrupt

    try:
        for group in lay.groups:
            offset = lay.offsets[group.name]
            todo_mask = writer.share & ~writer.done
            pending = [k for k in range(group.n_tasks) if todo_mask[offset + k]]
            if not pending:
                continue
            batch = _round_up(group.per_task, 1 if group.single_device else ndev)
            compiled = {}

            def kernel_for(k, group=group, batch=batch, compiled=compiled):
                """One compiled kernel per group, or per task for groups that vary by task."""
                key = k if group.varying else None
                if key not in compiled:
                    gk = tasks.group_kernel(cfg, group, k)
                    example = (jnp.zeros((batch, gk.inputs(0, 1).shape[1])), *gk.statics)
                    # a kernel with LAPACK eigenvalues inside a loop deadlocks on 2 CPU devices
                    # (measured): such groups run on one device
                    group_mesh = (
                        hdev.batch_mesh(mesh.devices.flat[:1]) if group.single_device else mesh
                    )
                    kernel, dt, shardings = _compile(gk.fn, group_mesh, example, {0})
                    compiled[key] = (gk, kernel, shardings, dt)
                return compiled[key]

            compile_s += kernel_for(pending[0])[3]
            todo = sum(b - a for a, b in (group.task_range(k) for k in pending))
            bar = Progress(todo, group.unit, enabled=progress, label=label)
            t0 = time.perf_counter()

            def dispatch(k, group=group, batch=batch, compiled=compiled):
                nonlocal compile_s
                fresh = (k if group.varying else None) not in compiled
                gk, kernel, shardings, dt = kernel_for(k)
                compile_s += dt if fresh else 0.0
                start, stop = group.task_range(k)
                rows = _padded(gk.inputs(start, stop), batch)
                return k, start, stop, kernel(jax.device_put(rows, shardings[0]), *gk.statics)

            in_flight = dispatch(pending[0])
            for i in range(len(pending)):
                k, start, stop, result = in_flight
                if i + 1 < len(pending):
                    in_flight = dispatch(
                        pending[i + 1]
                    )  # compute the next chunk while writing this one
                host = {name: np.asarray(v)[: stop - start] for name, v in result.items()}
                writer.write(group.name, start, stop, host)
                writer.mark_done(offset + k)
                computed += 1
                bar.update(stop - start)
                check_stop()
            bar.close()
            if group.name == "grid":
                grid_s = time.perf_counter() - t0
                grid_points = todo

        elapsed = time.perf_counter() - t_start
        writer.add_timing(elapsed, grid_points, grid_s, compile_s)
        if writer.is_part:
            writer.finish()
        else:
            _finish_result(writer)
        status = "complete"
    except KeyboardInterrupt:
        elapsed = time.perf_counter() - t_start
        writer.add_timing(elapsed, grid_points, grid_s, compile_s)
        done, total = int((writer.done & writer.share).sum()), int(writer.share.sum())
        writer.close()
        raise SweepInterrupted(
            f"interrupted: {done} of {total} chunks are saved in {out}; to finish it, {resume_hint}"
        ) from None
    finally:
        writer.close()
    pps = grid_points / grid_s if grid_s > 0 else 0.0
    return SweepSummary(
        out,
        status,
        cfg.size,
        computed,
        skipped,
        elapsed,
        pps,
        compile_s,
        described,
        _describe_work(lay),
    )
