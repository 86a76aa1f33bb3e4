"""The parts of a multi-process run (`hosejax.sweep.distributed`): where each process writes its part
(``<out>.parts/``), what `hosejax merge` reads of one, and `absorb_parts`, which copies every finished chunk
of every part into the result (`hosejax.sweep.store.ResultWriter`)."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from hosejax.grid import flat_range_slabs
from hosejax.progress import Progress
from hosejax.sweep.store import _BOOK, ResultError, ResultWriter

__all__ = ["parts_dir", "part_path", "part_files", "read_range", "read_part", "absorb_parts"]


def parts_dir(out: str | Path) -> Path:
    """Where the processes of a multi-process run write their parts: ``<out>.parts/`` beside it."""
    out = Path(out)
    return out.with_name(out.name + ".parts")


def part_path(out: str | Path, process_id: int, num_processes: int) -> Path:
    return parts_dir(out) / f"process-{process_id:03d}-of-{num_processes:03d}.h5"


def part_files(out: str | Path) -> list[Path]:
    folder = parts_dir(out)
    return sorted(folder.glob("process-*-of-*.h5")) if folder.is_dir() else []


def read_range(f: h5py.File, group, start: int, stop: int) -> dict[str, np.ndarray]:
    """The results of flat items [start, stop) of a task group, as `ResultWriter.write` takes them."""
    slabs = flat_range_slabs(group.base_shape, start, stop)
    out = {}
    for var in group.variables:
        dset = f[var.name]
        tail = dset.shape[len(group.base_shape) :]
        pieces = [
            np.asarray(dset[index + (slice(None),) * len(tail)]).reshape(
                (int(np.prod(block, dtype=np.int64)), *tail)
            )
            for index, _offset, block in slabs
        ]
        out[var.name] = np.concatenate(pieces) if pieces else np.empty((0, *tail), dset.dtype)
    return out


def read_part(path: Path) -> dict:
    """What `hosejax merge` needs to know of a part: its config, fingerprint, process and timing."""
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("hosejax_kind") != "sweep-part" or _BOOK not in f:
                raise ResultError(f"{path}: not a part of a multi-process hosejax sweep")
            book = f[_BOOK]
            a = f.attrs
            return {
                "config": str(a["config"]),
                "name": str(a["name"]),
                "description": str(a.get("description", "")),
                "fingerprint": str(book.attrs["fingerprint"]),
                "process_id": int(book.attrs["process_id"]),
                "num_processes": int(book.attrs["num_processes"]),
                "devices": str(a["devices"]),
                "elapsed_s": float(a["elapsed_s"]),
                "compile_s": float(a["compile_s"]),
                "grid_points": int(a.get("grid_points", 0)),
                "grid_s": float(a.get("grid_s", 0.0)),
                "chunks": int(np.asarray(book["task_done"][...]).sum()),
            }
    except (OSError, KeyError) as err:
        raise ResultError(f"{path}: a damaged part file ({err}); remove it and --resume") from None


def absorb_parts(writer: ResultWriter, parts: list[Path], fingerprint: str) -> int:
    """Copy every finished chunk of each part that `writer` lacks into it; return how many.

    Safe to repeat and to interrupt: a chunk is marked done in the result only after its data is
    flushed there, so absorbing the same parts again continues where it stopped.
    """
    copied = 0
    offsets = writer.layout.offsets
    with Progress(int((~writer.done).sum()), "chunks", desc="merge parts") as bar:
        for path in parts:
            try:
                f = h5py.File(path, "r")
            except OSError as err:
                raise ResultError(
                    f"{path}: an unreadable part file ({err}); remove it and --resume"
                ) from None
            with f:
                if str(f[_BOOK].attrs.get("fingerprint", "")) != fingerprint:
                    raise ResultError(
                        f"{path}: a part written by a different config; remove {path.parent} or use --force"
                    )
                done = np.asarray(f[_BOOK]["task_done"][...]).astype(bool)
                if done.size != writer.done.size:
                    raise ResultError(
                        f"{path}: a part with {done.size} chunks, the run has {writer.done.size}"
                    )
                for group in writer.layout.groups:
                    first = offsets[group.name]
                    for k in range(group.n_tasks):
                        task = first + k
                        if done[task] and not writer.done[task]:
                            start, stop = group.task_range(k)
                            writer.write(group.name, start, stop, read_range(f, group, start, stop))
                            writer.mark_done(task)
                            copied += 1
                            bar.update(1)
    return copied
