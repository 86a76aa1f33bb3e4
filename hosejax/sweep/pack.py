"""Packing a complete result: the crash-safe contiguous layout rewritten chunked and compressed.

While a sweep runs its result is contiguous and allocated early (`hosejax.sweep.store`), so that a
killed run leaves a file that can be continued. Once it is complete nothing is written into it again,
and `pack_result` rewrites it with HDF5 chunks balanced over the grid's axes (about `CHUNK_BYTES` each,
about as long along every axis, so that a slice along any of them reads a similar share) and the standard gzip and
shuffle filters, which h5py, netCDF-C and xarray read without plugins. A sweep does this itself at the
end when its config says ``storage: {compress: true}``; ``hosejax pack RESULT.h5`` does it for an
existing result.

Everything else is copied exactly: every dataset's values, dtype and shape (and maximum shape), the
dimension scales (so xarray shows the same named dimensions and coordinates), every attribute of the
file, of the group `/_hosejax` and of the variables, and string datasets. The copy is written under a
temporary name beside the result and renamed over it only once it is complete and closed: a failure
(a full disk, Ctrl-C, a crash) leaves the result as it was. Datasets smaller than `SMALL_BYTES`, scalars
and variable-length strings keep their layout (compression would make them larger or is not portable).

A result is *packed* when every dataset that would be compressed is; packing a packed result changes
nothing and says so.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import h5py
import numpy as np
import yaml

from hosejax import limits, locking
from hosejax.progress import Progress
from hosejax.sweep.results import open_result
from hosejax.sweep.store import ResultError

__all__ = [
    "CHUNK_BYTES",
    "GZIP_LEVEL",
    "SMALL_BYTES",
    "PackReport",
    "pack_result",
    "pack_chunks",
    "is_packed",
    "compress_requested",
]

#: the target size of one chunk (uncompressed). Measured on surface4d (`benchmarks/bench_pack.py`,
#: 2 cores): reading a 2-D slice from an open packed file takes at most 11x the contiguous time
#: (1.3-1.6x with opening the file) at 256 KiB, 19x at 1 MiB, and 32x with chunks spanning the
#: trailing axes whole; the file is 2.7x smaller in each case
CHUNK_BYTES = 1 << 18
#: datasets smaller than this keep their layout (a chunk index costs more than it saves)
SMALL_BYTES = 16 << 10
#: gzip level: on surface4d (208 MB) level 1 packs in 4.9 s to 77.0 MB, level 4 in 7.9 s to 75.0 MB,
#: level 6 in 23 s to 73.3 MB; reading is as fast at every level
GZIP_LEVEL = 1
#: attributes HDF5's dimension-scale API writes (object references into the file): recreated, not copied
_SCALE_ATTRS = ("CLASS", "NAME", "REFERENCE_LIST", "DIMENSION_LIST")
#: bytes the rewritten file may need beyond its data (metadata, chunk indexes)
_METADATA_BYTES = 1 << 20
_MIB = 1 << 20


class _Copied:
    """The progress of the copy in hand (MiB of data rewritten), set by `_write_packed`."""

    bar: Progress | None = None
    nbytes = 0

    @classmethod
    def add(cls, nbytes: int) -> None:
        cls.nbytes += nbytes
        if cls.bar is not None:
            cls.bar.update(cls.nbytes // _MIB - cls.bar.done)


@dataclasses.dataclass(frozen=True)
class PackReport:
    path: Path
    packed: bool  # False: it was packed already, nothing was written
    before: int  # file size in bytes
    after: int


def pack_chunks(
    shape: tuple[int, ...], itemsize: int, target: int = CHUNK_BYTES
) -> tuple[int, ...]:
    """Chunk shape for a dataset of `shape`, about `target` bytes (at least one element): the whole
    dataset, with the longest chunk axis halved until it fits, so chunks are about as long along
    every grid axis and a slice along any of them decompresses about the same share of the data
    (measured on surface4d in `benchmarks/bench_pack.py`)."""
    budget = max(1, target // max(1, itemsize))
    chunks = [max(1, int(n)) for n in shape]
    while int(np.prod(chunks, dtype=np.int64)) > budget:
        longest = int(np.argmax(chunks))
        chunks[longest] = -(-chunks[longest] // 2)
    return tuple(chunks)


def _compressible(d: h5py.Dataset) -> bool:
    if d.ndim == 0 or d.size == 0 or d.dtype.kind not in "biuf":
        return False
    return d.size * d.dtype.itemsize >= SMALL_BYTES


def _datasets(f: h5py.File) -> list[h5py.Dataset]:
    out: list[h5py.Dataset] = []
    f.visititems(lambda _, obj: out.append(obj) if isinstance(obj, h5py.Dataset) else None)
    return out


def is_packed(f: h5py.File) -> bool:
    """Whether every dataset of `f` that packing compresses is compressed already."""
    return all(d.compression == "gzip" and d.shuffle for d in _datasets(f) if _compressible(d))


def compress_requested(f: h5py.File) -> bool:
    """Whether the config stored in result `f` (its `config` attribute) says
    ``storage: {compress: true}`` (validated when the run started)."""
    text = f.attrs.get("config", "")
    if isinstance(text, bytes):
        text = text.decode()
    try:
        data = yaml.safe_load(str(text)) or {}
    except yaml.YAMLError:
        return False
    storage = data.get("storage") if isinstance(data, dict) else None
    return isinstance(storage, dict) and storage.get("compress") is True


def _copy_attrs(src, dst) -> None:
    """Every attribute of `src` onto `dst`, type and shape exactly (the scale attributes excepted)."""
    for name in src.attrs:
        if name in _SCALE_ATTRS:
            continue
        aid = h5py.h5a.open(src.id, name.encode())
        space = aid.get_space()
        tid = aid.get_type()
        if space.get_simple_extent_type() == h5py.h5s.NULL:
            dst.attrs[name] = h5py.Empty(aid.dtype)
            continue
        data = np.empty(aid.shape, dtype=aid.dtype)
        aid.read(data)
        h5py.h5a.create(dst.id, name.encode(), tid, space).write(data)


def _slabs(d: h5py.Dataset, chunks: tuple[int, ...] | None, step_bytes: int = 64 << 20):
    """Index tuples covering `d` in slabs of its leading axis, about `step_bytes` each (bounded
    memory), aligned to `chunks` (those of the copy) where it has any: every chunk written once."""
    if d.ndim == 0:
        yield ()
        return
    row = max(1, int(np.prod(d.shape[1:], dtype=np.int64)) * d.dtype.itemsize)
    step = max(1, step_bytes // row)
    if chunks:
        step = max(chunks[0], step // chunks[0] * chunks[0])
    for start in range(0, d.shape[0], step):
        yield (slice(start, min(d.shape[0], start + step)),)


def _copy_dataset(src: h5py.Dataset, group: h5py.Group, name: str, level: int) -> h5py.Dataset:
    kwargs: dict = {"shape": src.shape, "dtype": src.dtype}
    if src.maxshape != src.shape:
        kwargs["maxshape"] = src.maxshape
    if _compressible(src):
        kwargs.update(
            chunks=pack_chunks(src.shape, src.dtype.itemsize),
            compression="gzip",
            compression_opts=level,
            shuffle=True,
        )
    elif src.chunks is not None:
        kwargs.update(chunks=src.chunks)
        if src.compression is not None:
            kwargs.update(compression=src.compression, compression_opts=src.compression_opts)
        if src.shuffle:
            kwargs["shuffle"] = True
    if src.dtype.kind in "biuf" and src.fillvalue is not None:
        kwargs["fillvalue"] = src.fillvalue
    d = group.create_dataset(name, **kwargs)
    if src.size:
        row = src.dtype.itemsize * int(np.prod(src.shape[1:], dtype=np.int64))
        for index in _slabs(src, d.chunks):
            d[index] = src[index]
            rows = index[0].stop - index[0].start if index else 1
            _Copied.add(rows * row)
    _copy_attrs(src, d)
    return d


def _copy_tree(src: h5py.Group, dst: h5py.Group, level: int, scales: dict, attach: list) -> None:
    for name, obj in src.items():
        if isinstance(obj, h5py.Group):
            sub = dst.create_group(name)
            _copy_attrs(obj, sub)
            _copy_tree(obj, sub, level, scales, attach)
        elif isinstance(obj, h5py.Dataset):
            d = _copy_dataset(obj, dst, name, level)
            if obj.is_scale:
                label = obj.attrs.get("NAME", b"")
                label = label.decode() if isinstance(label, bytes) else str(label)
                scales[obj.name] = (d, label)
            else:
                for axis, dim in enumerate(obj.dims):
                    for scale in dim.values():
                        attach.append((d, axis, scale.name))


def _write_packed(src: h5py.File, tmp: Path, level: int) -> None:
    libver = src.libver
    total = sum(d.size * d.dtype.itemsize for d in _datasets(src))
    with (
        h5py.File(tmp, "w", libver=libver) as dst,
        Progress(-(-total // _MIB), "MiB", desc=f"pack {Path(src.filename).name}") as bar,
    ):
        _Copied.bar, _Copied.nbytes = bar, 0
        try:
            _copy_attrs(src, dst)
            scales: dict = {}
            attach: list = []
            _copy_tree(src, dst, level, scales, attach)
            bar.update(bar.total - bar.done)  # the last, partial MiB
        finally:
            _Copied.bar = None
        for d, label in scales.values():
            d.make_scale(label)
        for d, axis, scale_name in attach:
            if scale_name not in scales:
                raise ResultError(f"{src.filename}: a dimension scale {scale_name} is missing")
            d.dims[axis].attach_scale(scales[scale_name][0])


def _sync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    except OSError:  # a filesystem (or a folder) that cannot be synced: the rename is still atomic
        pass
    finally:
        os.close(fd)


def pack_result(path: str | Path, *, locked: bool = False, level: int = GZIP_LEVEL) -> PackReport:
    """Rewrite complete result `path` chunked and compressed (see the module docstring).

    Takes the result's lock (`hosejax.locking.hold`) unless `locked` says the caller holds it (a
    sweep finishing its own result). Refuses (`ResultError`, exit 2) a missing file, one that is not a
    hosejax sweep result and an incomplete result; checks the free disk space first
    (`DiskSpaceError`, exit 1). A result that is packed already is left as it is."""
    path = Path(path)
    if not locked:
        with locking.hold(path, "hosejax pack"):
            return pack_result(path, locked=True, level=level)
    result = open_result(path)  # refuses a missing, unreadable, damaged file, a part, a non-result
    src = result.file
    before = path.stat().st_size
    tmp = path.with_name(f".{path.name}.packing-{os.getpid()}")
    try:
        with src:
            result.require_complete()
            if is_packed(src):
                return PackReport(path, False, before, before)
            # the copy is at most as large as the data, which is at most the file's size
            limits.check_disk(path, before + _METADATA_BYTES, "the packed result")
            unchanged = "nothing was changed (the result is as it was): free space first"
            with limits.disk_full_is_one_line(path, unchanged, before):
                _write_packed(src, tmp, level)
        os.chmod(tmp, path.stat().st_mode & 0o7777)
        _sync(tmp)  # on disk before it replaces the result: a power cut leaves one or the other
        os.replace(tmp, path)
        _sync(path.parent)
    finally:
        if tmp.exists():
            tmp.unlink()
    return PackReport(path, True, before, path.stat().st_size)
