"""HDF5 results: netCDF-4 compatible layout, streamed writes, and the bookkeeping that makes resume safe.

Layout (`xarray.open_dataset(path, engine="h5netcdf")` gives named dimensions):

- one coordinate variable per swept axis, named after the parameter (a dimension scale), and the model
  dimensions as integer coordinates (`branch`, `mode`, and `fold` when folds are computed);
- the data variables, (*axes, *model dims) or, for folds, (*other axes, fold);
- global attributes: `hosejax_version`, `model`, `name`, `config` (the YAML text), `param_<name>` for each
  fixed parameter, `created`, `jax_version`, `devices`, `git_commit` (when known), `elapsed_s`,
  `points_per_s`, `compile_s` and `status` (`complete` only once every chunk is written);
- a group `/_hosejax` (invisible to xarray) with `task_done`, one byte per chunk, and the config's
  fingerprint for `--resume`.

A multi-process run (`hosejax.sweep.distributed`) has each process write a *part*: a file of the same
layout (`hosejax_kind = "sweep-part"`, sparse on disk: only its chunks are written) with the chunks it
owns in `/_hosejax/task_share`. Process 0 (or `hosejax merge`) copies every finished chunk of every part
into the result with `hosejax.sweep.parts.absorb_parts`; the result is complete only when every chunk
is present. Results are read with `hosejax.sweep.results.open_result`.

Crash safety: the whole file structure is created under a temporary name and renamed into place, and
every dataset is allocated when it is created (contiguous, `H5D_ALLOC_TIME_EARLY`, no fill write), so
that after creation a run only writes raw data. A chunk's data is flushed before its `task_done` byte,
so a process killed at any moment (SIGKILL included) leaves a file whose metadata is intact and whose
`task_done` never claims a chunk that was not fully written.
"""

from __future__ import annotations

import dataclasses
import errno
import json
import os
from pathlib import Path

import h5py
import numpy as np
from h5py import h5d, h5p, h5s, h5t

from hosejax import h5files, limits
from hosejax.errors import UserError
from hosejax.grid import flat_range_slabs
from hosejax.model import Coordinate
from hosejax.spec import SweepConfig

__all__ = [
    "ResultWriter",
    "ResultError",
    "FORMAT_VERSION",
    "PartInfo",
    "check_resumable",
    "check_bookkeeping",
    "stored_plan",
]

FORMAT_VERSION = 1
_BOOK = "_hosejax"
#: room for a result's metadata (object headers, attributes, the config text) beyond its data
_METADATA_BYTES = 1 << 20


def _reserve(path: Path) -> None:
    """Reserve the disk blocks of the whole file now (the datasets are allocated but sparse), so that
    later writes of raw data cannot fail for want of space. Filesystems without the call skip it."""
    fd = os.open(path, os.O_RDWR)
    try:
        os.posix_fallocate(fd, 0, os.fstat(fd).st_size)
    except OSError as err:
        if err.errno not in (errno.EOPNOTSUPP, errno.ENOSYS, errno.EINVAL):
            raise
    finally:
        os.close(fd)


class ResultError(UserError, ValueError):
    """A result file that cannot be used as asked (missing, damaged, or not a hosejax result)."""


def _allocated_dataset(
    group: h5py.Group,
    name: str,
    shape: tuple[int, ...],
    dtype: np.dtype,
    resizable: int | None = None,
) -> h5py.Dataset:
    """A dataset whose storage is allocated now (so later writes touch raw data only): contiguous, or,
    when axis `resizable` may shrink at the end of the run, chunked (one chunk per leading index)."""
    dcpl = h5p.create(h5p.DATASET_CREATE)
    dcpl.set_alloc_time(h5d.ALLOC_TIME_EARLY)
    dcpl.set_fill_time(h5d.FILL_TIME_NEVER)
    if resizable is not None:
        chunks = [1] * len(shape)
        size = 1
        for axis in range(len(shape) - 1, -1, -1):  # trailing axes whole, up to ~1 MiB per chunk
            chunks[axis] = max(1, min(shape[axis], (1 << 17) // size))
            size *= chunks[axis]
        dcpl.set_chunk(tuple(chunks))
        maxshape = tuple(h5s.UNLIMITED if a == resizable else n for a, n in enumerate(shape))
        space = h5s.create_simple(shape, maxshape)
    else:
        space = h5s.create_simple(shape) if shape else h5s.create(h5s.SCALAR)
    dsid = h5d.create(group.id, name.encode(), h5t.py_create(np.dtype(dtype)), space, dcpl=dcpl)
    return h5py.Dataset(dsid)


@dataclasses.dataclass(frozen=True)
class PartInfo:
    """One process's part of a multi-process run: which process, of how many, and its chunks."""

    process_id: int
    num_processes: int
    share: (
        np.ndarray
    )  # bool, one per chunk (task) of the run: True for the chunks this process owns


@dataclasses.dataclass(frozen=True)
class Layout:
    """Where things go: the coordinates, the task groups and their variables, and fixed variables."""

    coords: tuple[Coordinate, ...]
    groups: tuple  # of kernels.Group
    statics: tuple[
        tuple[str, tuple[str, ...], np.ndarray, dict], ...
    ] = ()  # (name, dims, data, attrs)
    #: dimensions that shrink when the run is complete, to the largest count in a variable, e.g.
    #: {"branch": "n_equilibria"}: sized for the most equilibria found anywhere on the grid
    shrink: tuple[tuple[str, str], ...] = ()

    def group(self, name: str):
        return next(g for g in self.groups if g.name == name)

    @property
    def offsets(self) -> dict[str, int]:
        """The first task id of each group (task ids run over all groups, in order)."""
        out, k = {}, 0
        for g in self.groups:
            out[g.name] = k
            k += g.n_tasks
        return out

    @property
    def n_tasks(self) -> int:
        return sum(g.n_tasks for g in self.groups)

    @property
    def data_bytes(self) -> int:
        """The bytes a result file of this layout holds once created (every dataset is allocated at
        its full size when the file is made): every group's variables (the group's index space times
        the variable's own dimensions), the coordinates, the fixed variables and the `task_done`
        flags. A Python int (no overflow); HDF5's metadata comes on top."""
        sizes = {c.name: len(c.values) for c in self.coords}
        total = sum(_array_bytes(c.values) for c in self.coords)
        for g in self.groups:
            for var in g.variables:
                n = 1
                for dim in (*g.base_dims, *var.dims):
                    n *= int(sizes[dim])
                total += n * np.dtype(var.dtype).itemsize
        total += sum(_array_bytes(np.asarray(data)) for _, _, data, _ in self.statics)
        return int(total + self.n_tasks)


def _array_bytes(values: np.ndarray) -> int:
    if values.dtype == object:  # labels, stored as variable-length strings
        return sum(len(str(v).encode()) + 16 for v in values.reshape(-1))
    return int(values.nbytes)


#: a coordinate's declared long_name of more words than this is moved into its comment
_LONG_NAME_WORDS = 6


def _coordinate_attrs(name: str, dtype, attrs: dict) -> dict:
    """A coordinate's (or fixed variable's) declared attributes with CF's defaults: `units` "1" on
    numbers that declare none, none on strings; a long_name that explains (more than a few words,
    or a legend such as "0: x = 0; 1-3: ...") becomes the `comment`, the name the long_name."""
    out = dict(attrs)
    long_name = str(out.get("long_name", ""))
    if len(long_name.split()) > _LONG_NAME_WORDS or any(c in long_name for c in ":;"):
        # an explanation, not a label: the label is the coordinate's name, the text its comment
        out["long_name"] = name.replace("_", " ")
        out["comment"] = f"{long_name}; {out['comment']}" if out.get("comment") else long_name
    units = out.pop("units", "")
    cf = h5files.cf_attrs(dtype, units=units)
    cf.pop("_FillValue", None)  # coordinates have no missing values
    out.update(cf)
    return out


class ResultWriter:
    """Creates (or reopens for resume) a result file and writes chunks into it."""

    def __init__(self, path: Path, file: h5py.File, layout: Layout):
        self.path = path
        #: the file this one becomes when complete (itself, or the result a --force run replaces)
        self.target = path
        self.file = file
        self.layout = layout
        self._done = file[_BOOK]["task_done"]
        self.done = np.asarray(self._done[...]).astype(bool)
        book = file[_BOOK]
        #: the chunks this file is to hold: all of them, or a part's share
        self.share = (
            np.asarray(book["task_share"][...]).astype(bool)
            if "task_share" in book
            else np.ones_like(self.done)
        )
        self.is_part = "task_share" in book

    # -- creation ------------------------------------------------------------------------------

    @classmethod
    def create(
        cls,
        path: Path,
        cfg: SweepConfig,
        layout: Layout,
        devices: str,
        jax_version: str,
        part: PartInfo | None = None,
    ) -> ResultWriter:
        """A new result file (or, with `part`, one process's part of a multi-process run).

        The disk space the file needs is checked first (`DiskSpaceError`, exit 1, where it is not
        free) and, for a result, reserved when it is created (`posix_fallocate`), so that the run
        cannot fail later on a full disk; a part (sparse: only its chunks) is checked for its share."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        need = layout.data_bytes
        if part is not None:
            need = need * int(np.sum(part.share)) // max(1, len(part.share))
        limits.check_disk(path, need + _METADATA_BYTES, "the result")
        tmp = path.with_name(f".{path.name}.creating-{os.getpid()}")
        try:
            with h5py.File(tmp, "w", libver="earliest") as f:
                cls._write_structure(f, cfg, layout)
                book = f.create_group(_BOOK)
                _allocated_dataset(book, "task_done", (layout.n_tasks,), np.uint8)
                book["task_done"][...] = 0
                book.attrs["fingerprint"] = cfg.fingerprint()
                book.attrs["semantic"] = json.dumps(cfg.semantic(), sort_keys=True)
                book.attrs["plan"] = json.dumps(
                    [
                        {"group": g.name, "tasks": g.n_tasks, "per_task": g.per_task}
                        for g in layout.groups
                    ]
                )
                book.attrs["format_version"] = FORMAT_VERSION
                if part is not None:
                    book["task_share"] = np.asarray(part.share, np.uint8)
                    book.attrs["process_id"] = part.process_id
                    book.attrs["num_processes"] = part.num_processes
                a = f.attrs
                h5files.provenance(f, "sweep" if part is None else "sweep-part")
                a["model"] = cfg.model
                a["name"] = cfg.name
                a["description"] = cfg.description
                a["config"] = cfg.source
                a["compute"] = ",".join(cfg.compute)
                a["axes"] = ",".join(cfg.axis_names)
                if cfg.fold_axis:
                    a["fold_axis"] = cfg.fold_axis
                for k, v in cfg.params.items():
                    a[f"param_{k}"] = float(v)
                a["jax_version"] = jax_version
                a["devices"] = devices
                a["elapsed_s"] = 0.0
                a["points_per_s"] = 0.0
                a["compile_s"] = 0.0
                a["grid_points"] = 0
                a["grid_s"] = 0.0
                a["status"] = "incomplete"
            if part is None:
                _reserve(tmp)
            os.replace(tmp, path)
        except OSError as err:
            if not limits.is_disk_full(err):
                raise
            raise limits.disk_full(
                path, "nothing was written: free space or write it elsewhere (--out)", need
            ) from None
        finally:
            if tmp.exists():
                tmp.unlink()
        return cls(path, h5py.File(path, "r+"), layout)

    @staticmethod
    def _write_structure(f: h5py.File, cfg: SweepConfig, layout: Layout) -> None:
        """Coordinates, variables and fixed variables with their CF-1.8 attributes (from the
        model's `Coordinate`s and `Variable`s): labels as UTF-8 strings, `units` everywhere ("1"
        for dimensionless), flags for status codes, `_FillValue` NaN on floats, and `coordinates`
        naming the fixed (auxiliary) variables, e.g. `x0(ic)`, `time(step)`, each uses."""
        shrinking = {dim for dim, _ in layout.shrink}
        for coord in layout.coords:
            values = coord.values
            if values.dtype.kind in "OSU":  # labels (e.g. scheme names): UTF-8 strings, read as str
                values = h5files.string_values(values)
            if coord.name in shrinking:
                d = f.create_dataset(coord.name, data=values, maxshape=(None,), chunks=True)
            else:
                d = f.create_dataset(coord.name, data=values)
            d.make_scale(coord.name)
            h5files.set_attrs(d, _coordinate_attrs(coord.name, d.dtype, coord.attrs))
        sizes = {c.name: len(c.values) for c in layout.coords}
        auxiliary = {name: tuple(dims) for name, dims, _, _ in layout.statics}
        for g in layout.groups:
            for var in g.variables:
                dims = [*g.base_dims, *var.dims]
                axis = next((i for i, n in enumerate(dims) if n in shrinking), None)
                d = _allocated_dataset(f, var.name, tuple(sizes[n] for n in dims), var.dtype, axis)
                for i, dim in enumerate(dims):
                    d.dims[i].attach_scale(f[dim])
                h5files.set_attrs(d, var.attrs())
                used = [n for n, ad in auxiliary.items() if ad and set(ad) <= set(dims)]
                if used:
                    d.attrs["coordinates"] = " ".join(used)
        for name, dims, data, attrs in layout.statics:
            data = np.asarray(data)
            if data.dtype.kind in "OSU":
                data = h5files.string_values(data)
            d = f.create_dataset(name, data=data)
            for i, dim in enumerate(dims):
                d.dims[i].attach_scale(f[dim])
            h5files.set_attrs(d, _coordinate_attrs(name, d.dtype, attrs))
        f.flush()

    # -- resume --------------------------------------------------------------------------------

    @classmethod
    def reopen(cls, path: Path, cfg: SweepConfig, layout: Layout) -> ResultWriter:
        """Open an existing result to continue it; refuse one written by a different config."""
        try:
            f = h5py.File(path, "r+")
        except OSError as err:
            raise ResultError(
                f"{path}: cannot resume: the file is not a readable HDF5 file ({err}); remove it or use --force"
            ) from None
        try:
            _check_same_config(f, path, cfg)
            check_bookkeeping(f, path, layout)
        except ResultError:
            f.close()
            raise
        return cls(path, f, layout)

    # -- writing -------------------------------------------------------------------------------

    @property
    def status(self) -> str:
        return str(self.file.attrs["status"])

    def write(self, group_name: str, start: int, stop: int, results: dict[str, np.ndarray]) -> None:
        """Write the results of flat items [start, stop) of a task group."""
        group = self.layout.group(group_name)
        slabs = flat_range_slabs(group.base_shape, start, stop)
        for var in group.variables:
            data = results[var.name]
            dset = self.file[var.name]
            tail = data.shape[1:]
            for index, offset, block in slabs:
                count = int(np.prod(block, dtype=np.int64))
                dset[index + (slice(None),) * len(tail)] = data[offset : offset + count].reshape(
                    block + tail
                )

    def mark_done(self, task: int) -> None:
        self.file.flush()  # the data first ...
        self._done[task] = 1  # ... then the claim that it is there
        self.file.flush()
        self.done[task] = True

    def add_timing(self, elapsed_s: float, points: int, grid_s: float, compile_s: float) -> None:
        a = self.file.attrs
        a["elapsed_s"] = float(a["elapsed_s"]) + elapsed_s
        a["compile_s"] = float(a["compile_s"]) + compile_s
        if grid_s > 0 and points > 0:
            a["points_per_s"] = points / grid_s
            a["grid_points"] = int(points)
            a["grid_s"] = float(grid_s)

    @property
    def missing(self) -> np.ndarray:
        """Ids of the chunks this file should hold but does not yet."""
        return np.flatnonzero(self.share & ~self.done)

    def finish(self) -> None:
        if self.missing.size:
            raise RuntimeError("finish() before every chunk is written")
        if self.is_part:  # a part is only ever merged; the result's dimensions shrink, not its
            self.file.attrs["status"] = "complete"
            self.file.flush()
            return
        for dim, count_name in self.layout.shrink:
            self._shrink(dim, count_name)
        self.file.flush()
        self.file.attrs["status"] = "complete"
        self.file.flush()

    def _shrink(self, dim: str, count_name: str) -> None:
        """Cut dimension `dim` to the largest value of `count_name` (read in slabs: bounded memory)."""
        counts = self.file[count_name]
        largest = 0
        step = max(1, (1 << 22) // max(1, int(np.prod(counts.shape[1:], dtype=np.int64))))
        if counts.shape:
            for start in range(0, counts.shape[0], step):
                largest = max(largest, int(np.max(counts[start : start + step])))
        else:
            largest = int(counts[()])
        size = len(self.file[dim])
        new = max(1, min(size, largest))
        if new == size:
            return
        for name, d in self.file.items():
            if not isinstance(d, h5py.Dataset):
                continue
            if name == dim:
                d.resize((new,))
                continue
            for axis, scale in enumerate(d.dims):
                if len(scale) and scale[0].name.lstrip("/") == dim:
                    d.resize(new, axis=axis)

    def close(self) -> None:
        if self.file.id.valid:
            self.file.close()


def check_bookkeeping(f: h5py.File, path: Path, layout: Layout | None = None) -> None:
    """Raise `ResultError` unless the file's bookkeeping is intact: every `task_done` byte 0 or 1 (as
    many as the run has chunks) and every variable of the layout present. A damaged file is never
    continued or called complete."""
    where = f"{path}: damaged bookkeeping"
    fix = "remove it or use --force to start over"
    book = f[_BOOK]
    if "status" not in f.attrs:
        raise ResultError(
            f"{path}: not a complete hosejax sweep result: no 'status' attribute (the file was "
            f"damaged or written by another program); {fix}"
        )
    if "task_done" not in book:
        raise ResultError(f"{where} (no task_done); {fix}")
    done = np.asarray(book["task_done"][...])
    if done.ndim != 1 or not np.isin(done, (0, 1)).all():
        raise ResultError(f"{where}: task_done holds values other than 0 and 1; {fix}")
    if layout is None:
        return
    if done.size != layout.n_tasks:
        raise ResultError(f"{where}: {done.size} chunk flags for a run of {layout.n_tasks}; {fix}")
    missing = [v.name for g in layout.groups for v in g.variables if v.name not in f]
    if missing:
        raise ResultError(f"{where}: the variable(s) {', '.join(missing)} are missing; {fix}")


def _check_same_config(f: h5py.File, path: Path, cfg: SweepConfig) -> None:
    if _BOOK not in f or "fingerprint" not in f[_BOOK].attrs:
        raise ResultError(
            f"{path}: cannot resume: it is not a hosejax sweep result; remove it or use --force"
        )
    book = f[_BOOK]
    if book.attrs["fingerprint"] != cfg.fingerprint():
        stored = json.loads(book.attrs["semantic"])
        ours = cfg.semantic()
        diff = [k for k in sorted(set(stored) | set(ours)) if stored.get(k) != ours.get(k)]
        what = ", ".join(diff) or "its stored fingerprint, which its settings no longer give"
        raise ResultError(
            f"{path}: refusing to resume: it was written by a different config "
            f"(differs in: {what}); use the config that made it, or --force to start over"
        )


def stored_plan(path: Path) -> dict[str, int] | None:
    """The chunk sizes (group name -> items per chunk) an existing result or part was laid out with,
    or None where `path` is missing or not readable as one (the start-up checks then say why). A
    resumed or merged run keeps them: automatic chunk sizes follow the memory of the machine that
    started the run."""
    try:
        with h5py.File(path, "r") as f:
            plan = json.loads(f[_BOOK].attrs["plan"])
        return {str(g["group"]): int(g["per_task"]) for g in plan}
    except (OSError, KeyError, ValueError, TypeError):
        return None


def check_resumable(path: Path, cfg: SweepConfig) -> None:
    """Raise ResultError unless `path` (a result or a part) can be continued with `cfg` (reads only)."""
    try:
        f = h5py.File(path, "r")
    except OSError as err:
        raise ResultError(
            f"{path}: cannot resume: the file is not a readable HDF5 file ({err}); remove it or use --force"
        ) from None
    with f:
        _check_same_config(f, Path(path), cfg)
        check_bookkeeping(f, Path(path))
