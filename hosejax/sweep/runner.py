"""Run a sweep: chunks of the grid -> one compiled, sharded kernel -> streamed HDF5, resumable.

The data path runs one way: config -> grid -> kernel (per point, vmapped, sharded over the local
devices) -> store. Each chunk is one call of a kernel compiled ahead of time for the run's batch shape
(the last chunk is padded), so nothing recompiles per chunk. Chunk k+1 is dispatched before chunk k is
written (JAX dispatches asynchronously), so computing and writing overlap.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import signal
import sys
import threading
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from hosejax import devices as hdev
from hosejax.sweep import kernels
from hosejax.sweep.config import SweepConfig
from hosejax.sweep.grid import chunk_range, n_chunks, points
from hosejax.sweep.progress import Progress
from hosejax.sweep.store import Layout, ResultError, ResultWriter

__all__ = ["SweepError", "SweepInterrupted", "SweepSummary", "run_sweep", "plan"]


class SweepError(ValueError):
    """The sweep cannot start as asked (an existing output, a config mismatch on resume)."""


class SweepInterrupted(Exception):
    """Ctrl-C or SIGTERM: what was written is kept; the message says how to resume."""


@dataclasses.dataclass(frozen=True)
class Plan:
    grid_chunk: int  # grid points per task
    n_grid_tasks: int
    lines: int  # lines along the fold axis (points of the other axes)
    lines_per_task: int
    n_fold_tasks: int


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


def plan(cfg: SweepConfig) -> Plan:
    grid_chunk = min(cfg.chunk, cfg.size)
    n_grid = n_chunks(cfg.size, grid_chunk)
    if "folds" in cfg.compute:
        lines = math.prod(a.num for a in cfg.axes if a.name != cfg.fold_axis)
        lines_per_task = max(1, min(lines, cfg.chunk // cfg.fold_samples))
        n_fold = n_chunks(lines, lines_per_task)
    else:
        lines, lines_per_task, n_fold = 0, 0, 0
    return Plan(grid_chunk, n_grid, lines, lines_per_task, n_fold)


def layout(cfg: SweepConfig) -> Layout:
    return Layout(
        axes=tuple((a.name, a.values, a.spacing) for a in cfg.axes),
        model_dims=dict(kernels.MODEL_SPECS[cfg.model].dims),
        grid_vars=kernels.grid_variables(cfg),
        fold_vars=kernels.fold_variables(cfg),
        fold_axis=cfg.fold_axis,
        max_folds=cfg.max_folds,
    )


def _round_up(n: int, k: int) -> int:
    return -(-n // k) * k


def _padded(block: np.ndarray, size: int) -> np.ndarray:
    """Pad a batch to `size` rows by repeating its last row (valid parameters, results discarded)."""
    if len(block) == size:
        return block
    return np.concatenate([block, np.repeat(block[-1:], size - len(block), axis=0)])


def _compile(fn, mesh, example_args, batched_argnums):
    """AOT-compile `fn` with the batch axis of `batched_argnums` sharded over the mesh, followed by a
    separately compiled `kernels.assemble` (stacking in its own computation keeps XLA from recomputing
    the kernel per stacked element). Returns (run, compile seconds, input shardings)."""
    batch = hdev.batch_sharding(mesh)
    rep = hdev.replicated(mesh)
    in_shardings = tuple(batch if i in batched_argnums else rep for i in range(len(example_args)))
    t0 = time.perf_counter()
    compiled = (
        jax.jit(fn, in_shardings=in_shardings, out_shardings=batch).lower(*example_args).compile()
    )
    shapes = jax.eval_shape(fn, *example_args)
    stacker = (
        jax.jit(kernels.assemble, in_shardings=batch, out_shardings=batch).lower(shapes).compile()
    )

    def run(*args):
        return stacker(compiled(*args))

    return run, time.perf_counter() - t0, in_shardings


def run_sweep(
    cfg: SweepConfig,
    out: Path | None = None,
    *,
    resume: bool = False,
    force: bool = False,
    progress: bool = False,
    devices=None,
    log=None,
) -> SweepSummary:
    """Run (or continue) a sweep and return what happened.

    `out` defaults to the config's output. An existing file is continued with `resume=True` (only the
    missing chunks are computed; a file from another config is refused), replaced with `force=True`, and
    otherwise refused (`SweepError`). Ctrl-C raises `SweepInterrupted` after closing the file cleanly.
    """
    log = log or (lambda msg: print(msg, file=sys.stderr))
    out = Path(out) if out is not None else cfg.output
    the_plan = plan(cfg)
    lay = layout(cfg)
    devices = list(jax.local_devices() if devices is None else devices)
    mesh = hdev.batch_mesh(devices)
    ndev = len(devices)
    described = hdev.describe(devices)

    if out.exists() and not force:
        if not resume:
            raise SweepError(
                f"{out} exists; add --resume to continue it, or --force to overwrite it"
            )
        try:
            writer = ResultWriter.reopen(out, cfg, lay)
        except ResultError as err:
            raise SweepError(str(err)) from None
        if writer.status == "complete" and writer.done.all():
            writer.close()
            return SweepSummary(
                out, "complete", cfg.size, 0, int(writer.done.size), 0.0, 0.0, 0.0, described
            )
    else:
        if resume and not out.exists():
            log(f"{out} does not exist yet: starting the sweep from the beginning")
        writer = ResultWriter.create(
            out,
            cfg,
            lay,
            the_plan.n_grid_tasks,
            the_plan.n_fold_tasks,
            the_plan.lines_per_task,
            described,
            jax.__version__,
        )

    with _stop_between_chunks() as stop_request:
        return _run_tasks(cfg, out, writer, the_plan, mesh, ndev, described, stop_request, progress)


def _run_tasks(
    cfg, out, writer, the_plan, mesh, ndev, described, stop_request, progress
) -> SweepSummary:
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
        fixed = kernels.fixed_params(cfg)
        axes_values = [a.values for a in cfg.axes]

        # ---- grid tasks ----
        pending = [k for k in range(the_plan.n_grid_tasks) if not writer.done[k]]
        if pending:
            batch = _round_up(the_plan.grid_chunk, ndev)
            example = (jnp.zeros((batch, len(cfg.axes))), fixed)
            kernel, dt, shardings = _compile(kernels.make_grid_kernel(cfg), mesh, example, {0})
            compile_s += dt
            todo = sum(
                b - a for a, b in (chunk_range(k, cfg.size, the_plan.grid_chunk) for k in pending)
            )
            bar = Progress(todo, "points", enabled=progress)
            t0 = time.perf_counter()

            def dispatch(k):
                start, stop = chunk_range(k, cfg.size, the_plan.grid_chunk)
                pts = _padded(points(axes_values, start, stop), batch)
                return k, start, stop, kernel(jax.device_put(pts, shardings[0]), fixed)

            in_flight = dispatch(pending[0])
            for i in range(len(pending)):
                k, start, stop, result = in_flight
                if i + 1 < len(pending):
                    in_flight = dispatch(pending[i + 1])
                host = {name: np.asarray(v)[: stop - start] for name, v in result.items()}
                writer.write_grid(start, stop, host)
                writer.mark_done(k)
                computed += 1
                grid_points += stop - start
                bar.update(stop - start)
                check_stop()
            grid_s = time.perf_counter() - t0
            bar.close()

        # ---- fold tasks ----
        n0 = the_plan.n_grid_tasks
        pending = [k for k in range(the_plan.n_fold_tasks) if not writer.done[n0 + k]]
        if pending:
            others = [a.values for a in cfg.axes if a.name != cfg.fold_axis]
            samples = jnp.asarray(kernels.fold_samples(cfg))
            batch = _round_up(the_plan.lines_per_task, ndev)
            example = (jnp.zeros((batch, len(others))), samples, fixed)
            kernel, dt, shardings = _compile(kernels.make_fold_kernel(cfg), mesh, example, {0})
            compile_s += dt
            bar = Progress(the_plan.lines, f"lines along {cfg.fold_axis}", enabled=progress)
            for k in pending:
                start, stop = chunk_range(k, the_plan.lines, the_plan.lines_per_task)
                pts = points(others, start, stop) if others else np.zeros((stop - start, 0))
                result = kernel(jax.device_put(_padded(pts, batch), shardings[0]), samples, fixed)
                writer.write_folds(
                    start, stop, {n: np.asarray(v)[: stop - start] for n, v in result.items()}
                )
                writer.mark_done(n0 + k)
                computed += 1
                bar.update(stop - start)
                check_stop()
            bar.close()

        elapsed = time.perf_counter() - t_start
        writer.add_timing(elapsed, grid_points, grid_s, compile_s)
        writer.finish()
        status = "complete"
    except KeyboardInterrupt:
        elapsed = time.perf_counter() - t_start
        writer.add_timing(elapsed, grid_points, grid_s, compile_s)
        done, total = int(writer.done.sum()), int(writer.done.size)
        writer.close()
        how = (
            f"hosejax sweep {cfg.path} --resume"
            if cfg.path
            else "run the sweep again with --resume"
        )
        if out != cfg.output:
            how += f" --out {out}"
        raise SweepInterrupted(
            f"interrupted: {done} of {total} chunks are saved in {out}; to finish it run: {how}"
        ) from None
    finally:
        writer.close()
    pps = grid_points / grid_s if grid_s > 0 else 0.0
    return SweepSummary(
        out, status, cfg.size, computed, skipped, elapsed, pps, compile_s, described
    )
