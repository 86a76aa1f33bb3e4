"""A sweep's result file from start to finish, and what a run reports.

Whether a run may start (an existing output needs --resume or --force; --resume refuses a file of
another config), opening or creating the result (taking in the parts a multi-process run left), and
finishing it; `SweepSummary` and the errors that `hosejax.sweep.runner.run_sweep` raises. Shared by the
single-process loop (`hosejax.sweep.runner`) and the multi-process side (`hosejax.sweep.assemble`).
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import jax

from hosejax.errors import UserError
from hosejax.spec import SweepConfig
from hosejax.sweep.parts import absorb_parts, part_files, parts_dir
from hosejax.sweep.store import Layout, ResultError, ResultWriter, check_resumable

__all__ = ["SweepError", "SweepInterrupted", "SweepIncomplete", "SweepSummary"]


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
