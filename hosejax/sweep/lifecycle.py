"""A sweep's result file from start to finish, and what a run reports.

Whether a run may start (an existing output needs --resume or --force; --resume refuses a file of
another config), opening or creating the result (taking in the parts a multi-process run left), and
finishing it; `SweepSummary` and the errors that `hosejax.sweep.runner.run_sweep` raises. Shared by the
single-process loop (`hosejax.sweep.runner`) and the multi-process side (`hosejax.sweep.assemble`).
"""

from __future__ import annotations

import dataclasses
import logging
import os
import shutil
from pathlib import Path

import jax

from hosejax.errors import UserError
from hosejax.spec import SweepConfig
from hosejax.sweep.parts import absorb_parts, part_files, parts_dir
from hosejax.sweep.store import Layout, ResultError, ResultWriter, check_resumable

__all__ = ["SweepError", "SweepInterrupted", "SweepIncomplete", "SweepSummary"]

LOGGER = logging.getLogger(__name__)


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


def pending_path(out: Path) -> Path:
    """Where a `--force` run over an existing result writes the new one until it is complete (the old
    file stays in place until then, and is replaced by a rename)."""
    out = Path(out)
    return out.with_name(f".{out.name}.replacing")


def working_file(out: Path) -> Path:
    """The file a run of `out` writes: the unfinished replacement of a `--force` run where there is
    one, else `out` itself."""
    pending = pending_path(out)
    return pending if pending.exists() else Path(out)


def _check_start(cfg: SweepConfig, out: Path, resume: bool, force: bool) -> None:
    """Refuse to start (SweepError) where the output exists and neither --resume nor --force says what
    to do with it, or where --resume would continue a file of another config. Reads only."""
    parts = part_files(out)
    pending = pending_path(out)
    if force or not (out.exists() or parts or pending.exists()):
        return
    if not resume:
        if pending.exists():
            raise SweepError(
                f"{out}: a --force run that was to replace it stopped before the end (its new "
                f"result is in {pending}; {out} is unchanged); add --resume to finish the "
                "replacement, or --force to start it over"
            )
        if out.exists():
            raise SweepError(
                f"{out} exists; add --resume to continue it, or --force to overwrite it"
            )
        raise SweepError(
            f"{parts_dir(out)} holds the parts of an unfinished multi-process run of {out}; add "
            "--resume to finish it, or --force to start over"
        )
    try:
        if out.exists() or pending.exists():
            check_resumable(working_file(out), cfg)
        for part in parts:
            check_resumable(part, cfg)
    except ResultError as err:
        raise SweepError(str(err)) from None


def _open_result(
    cfg: SweepConfig, out: Path, lay: Layout, resume: bool, force: bool, described: str, log
) -> ResultWriter:
    """Create the result file, or reopen it for --resume taking in the chunks of any parts left by a
    multi-process run (`_check_start` has said this is allowed). `log`: where its messages go (None:
    the logger, at INFO)."""
    log = log or LOGGER.info
    folder = parts_dir(out)
    pending = pending_path(out)
    if force and folder.exists():
        shutil.rmtree(folder)
    if (out.exists() or pending.exists()) and not force:
        try:
            writer = ResultWriter.reopen(working_file(out), cfg, lay)
        except ResultError as err:
            raise SweepError(str(err)) from None
    else:
        if resume and not out.exists() and not folder.exists():
            log(f"{out} does not exist yet: starting the sweep from the beginning")
        if pending.exists():  # what a stopped --force run left: started over
            pending.unlink()
        # with --force over an existing result, the new one is written beside it and renamed into
        # place when complete (`_finish_result`): a run stopped part-way leaves the old file intact
        path = pending if out.exists() else out
        writer = ResultWriter.create(path, cfg, lay, described, jax.__version__)
    writer.target = Path(out)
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


def _finish_result(writer: ResultWriter, compress: bool | None = None) -> None:
    """Mark the result complete, put a `--force` run's new result in place of the old one, remove
    the parts it was assembled from, and pack it (`hosejax.sweep.pack`: chunked, compressed) where
    `compress` (the config's `storage: {compress: true}`; None: the config stored in the result)
    asks for it. The caller holds the output's lock; the writer is closed when the result is packed."""
    from hosejax import limits
    from hosejax.sweep import pack

    if compress is None:
        compress = pack.compress_requested(writer.file)
    writer.finish()
    if writer.path != writer.target:
        writer.close()
        os.replace(writer.path, writer.target)
    folder = parts_dir(writer.target)
    if folder.exists():
        shutil.rmtree(folder, ignore_errors=True)
    if compress:
        writer.close()
        try:
            pack.pack_result(writer.target, locked=True)
        except limits.DiskSpaceError as err:  # the result is complete all the same: say so, go on
            LOGGER.warning(
                "%s is complete but was not packed (%s); pack it later with: hosejax pack %s",
                writer.target,
                err,
                writer.target,
            )


def _saved_where(writer: ResultWriter) -> str:
    """'in out.h5', or, for a --force run's unfinished replacement, where it is and that the old
    result is unchanged."""
    if writer.path == writer.target:
        return f"in {writer.path}"
    return f"in {writer.path}, the replacement of {writer.target} (which is unchanged until it completes)"
