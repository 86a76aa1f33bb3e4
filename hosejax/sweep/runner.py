"""Run a sweep: chunks of the grid -> one compiled, sharded kernel -> streamed HDF5, resumable.

The data path runs one way: config -> grid -> kernel (per point, vmapped, sharded over the local
devices) -> store. Each chunk is one call of a kernel compiled ahead of time for the run's batch shape
(the last chunk is padded), so nothing recompiles per chunk. Chunk k+1 is dispatched before chunk k is
written (JAX dispatches asynchronously), so computing and writing overlap.

Opening, resuming and finishing the result file, `SweepSummary` and the errors are in
`hosejax.sweep.lifecycle`; the multi-process side (parts, assembly, `merge_parts`) is in
`hosejax.sweep.assemble`.
"""

from __future__ import annotations

import contextlib
import logging
import signal
import threading
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from hosejax import devices as hdev
from hosejax import limits, locking
from hosejax.progress import Progress
from hosejax.spec import SweepConfig
from hosejax.sweep import tasks
from hosejax.sweep.assemble import _run_distributed
from hosejax.sweep.lifecycle import (
    SweepInterrupted,
    SweepSummary,
    _check_start,
    _describe_work,
    _finish_result,
    _open_result,
    _resume_command,
    _saved_where,
    working_file,
)
from hosejax.sweep.parts import part_files
from hosejax.sweep.store import Layout, stored_plan
from hosejax.sweep.tasks import layout

__all__ = ["run_sweep", "layout"]

LOGGER = logging.getLogger(__name__)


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

    Progress (points or lines computed, rate, ETA) and log lines go to the ``hosejax`` logger
    (`hosejax.progress`): shown once logging is configured for INFO (the command line does it;
    ``hosejax.progress.configure()`` in a notebook). `progress` is kept for compatibility and no
    longer needed; `log` (a callable taking a message) replaces the logger for the run's messages.
    """
    log = log or LOGGER.info
    out = Path(out) if out is not None else cfg.output
    lay = _planned_layout(cfg, out, resume and not force)
    devices = list(jax.local_devices() if devices is None else devices)
    if processes is not None and processes.num_processes > 1:
        return _run_distributed(
            cfg, out, lay, devices, processes, resume, force, progress, log, _compute
        )
    described = _describe_devices(lay, devices)
    with locking.hold(out, "hosejax sweep"):  # one writer per output, for the whole run
        return _run_locked(cfg, out, lay, devices, described, resume, force, progress, log)


def _planned_layout(cfg: SweepConfig, out: Path, resume: bool) -> Layout:
    """The run's layout: for --resume, the chunk sizes of the file being continued (or of a part a
    multi-process run left), else the config's, fitted to this machine's memory."""
    if resume:
        for path in (working_file(out), *part_files(out)):
            plan = stored_plan(path) if path.exists() else None
            if plan is not None:
                return layout(cfg, per_task=plan)
    return layout(cfg)


def _run_locked(cfg, out, lay, devices, described, resume, force, progress, log) -> SweepSummary:
    _check_start(cfg, out, resume, force)
    writer = _open_result(cfg, out, lay, resume, force, described, log)
    if not writer.missing.size:
        already = writer.status == "complete"
        if not already:
            _finish_result(writer, cfg.compress)  # every chunk came from the parts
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


def _compute(
    cfg, writer, lay, devices, described, progress, out, distributed, label="", resume=None
):
    """Compute the chunks `writer` lacks on these devices; Ctrl-C / SIGTERM between chunks.
    `resume`: what an interrupted run tells the user to run (default: the sweep's --resume)."""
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
            resume or _resume_command(cfg, out, distributed),
            label,
        )


def _run_tasks(
    cfg, writer, lay, mesh, ndev, described, stop_request, progress, resume_hint, label=""
) -> SweepSummary:
    """Compute every chunk `writer` should hold and lacks, then finish it."""
    out = writer.target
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

            todo = sum(b - a for a, b in (group.task_range(k) for k in pending))
            LOGGER.debug(
                "%s%s: compiling the kernel (%s per chunk, %d device(s))",
                label,
                group.name,
                f"{batch:,}",
                1 if group.single_device else ndev,
            )
            compile_s += kernel_for(pending[0])[3]
            LOGGER.debug(
                "%s%s: %s %s in %d chunk(s)",
                label,
                group.name,
                f"{todo:,}",
                group.unit,
                len(pending),
            )
            desc, unit = _progress_names(group)
            bar = Progress(todo, unit, desc=desc, label=label)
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
                LOGGER.debug(
                    "%s%s: chunk %d written (rows %d-%d)", label, group.name, k, start, stop
                )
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
            _finish_result(writer, cfg.compress)
        status = "complete"
    except KeyboardInterrupt:
        elapsed = time.perf_counter() - t_start
        writer.add_timing(elapsed, grid_points, grid_s, compile_s)
        done, total = int((writer.done & writer.share).sum()), int(writer.share.sum())
        writer.close()
        raise SweepInterrupted(
            f"interrupted: {done} of {total} chunks are saved {_saved_where(writer)}; to finish it, "
            f"{resume_hint}"
        ) from None
    except OSError as err:  # a part (sparse) or a filesystem without reservation ran out of space
        if not limits.is_disk_full(err):
            raise
        done, total = int((writer.done & writer.share).sum()), int(writer.share.sum())
        with contextlib.suppress(Exception):
            writer.close()
        raise limits.disk_full(
            writer.path,
            f"{done} of {total} chunks are saved and the file can be continued: free space, then "
            f"{resume_hint}",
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


def _progress_names(group) -> tuple[str, str]:
    """What a group's progress says: ("sweep folds (along u0)", "lines") for "lines along u0",
    ("sweep refine (n, scaling)", "cases") for "(n, scaling) cases", ("sweep vi", "parameter points")."""
    if " along " in group.unit:
        unit, _, along = group.unit.partition(" ")
        return f"sweep {group.name} ({along})", unit
    if ")" in group.unit:  # "(n, scaling) cases": what is counted is the last word
        head, _, unit = group.unit.rpartition(" ")
        return f"sweep {group.name} {head}", unit
    return f"sweep {group.name}", group.unit
