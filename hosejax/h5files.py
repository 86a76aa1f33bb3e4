"""Small helpers shared by the HDF5 files that are written in one go (snapshots, Koopman results).

A file is written under a temporary name in the target's folder and renamed into place only when it is
complete, so a failure (bad input found late, Ctrl-C, a full disk) never leaves a half-written file and
never damages an existing one.
"""

from __future__ import annotations

import contextlib
import datetime
import io
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import h5py
import numpy as np

from hosejax.errors import UserError


class OutputError(UserError, ValueError):
    """The output cannot be written as asked (exists without --force, folder missing, ...)."""


def attr_text(value) -> str:
    """An HDF5 attribute or string value as `str` (h5py returns `bytes` for fixed-length strings)."""
    return value.decode() if isinstance(value, bytes) else str(value)


def check_output(path: Path, force: bool, what: str) -> Path:
    path = Path(path)
    if path.suffix not in (".h5", ".hdf5", ".nc"):
        raise OutputError(f"{path}: give the {what} file a name ending in .h5")
    if path.exists() and not force:
        raise OutputError(f"{path} exists; use --force to replace it, or choose another --out")
    if not path.parent.exists():
        raise OutputError(f"{path.parent}: no such folder for the {what} file; create it first")
    return path


@contextlib.contextmanager
def atomic_h5(path: Path):
    """Yield an open h5py.File that becomes `path` when the block ends without error.

    The file is built in memory and written out under a temporary name beside `path`, then renamed:
    a failure (bad input found late, Ctrl-C, a full disk) leaves no file and an earlier one unchanged.
    Writing the finished bytes with plain file I/O (not from inside HDF5) makes a full disk one clean
    `hosejax.limits.DiskSpaceError` (exit 1), checked against the free space first."""
    path = Path(path)
    buffer = io.BytesIO()
    with h5py.File(buffer, "w") as f:
        yield f
    atomic_write(path, buffer.getbuffer())


def atomic_write(path: Path, data: bytes) -> Path:
    """Write `data` to `path` under a temporary name beside it, renamed into place: a failure leaves
    no file and an earlier one unchanged; a full disk is one `hosejax.limits.DiskSpaceError`."""
    from hosejax import limits

    path = Path(path)
    limits.check_disk(path, len(data), "the file")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    unchanged = "nothing was written (an earlier file of that name is unchanged): free space or write it elsewhere (--out)"
    try:
        with limits.disk_full_is_one_line(path, unchanged, len(data)):
            with os.fdopen(fd, "wb") as out:
                out.write(data)
            os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def git_commit() -> str | None:
    """The commit of the hosejax checkout this hosejax runs from (with `-dirty` for uncommitted
    changes), or None when it runs from an installed copy (the version alone says which it is)."""
    return checkout_commit(Path(__file__).resolve().parent)


def checkout_commit(package: Path) -> str | None:
    """The commit of the hosejax checkout whose package directory is `package`, or None.

    Only a hosejax checkout counts: `package`'s parent must be the top of a git work tree and hold the
    pyproject.toml of the project named hosejax. A copy installed inside some other git repository (a
    virtual environment or site-packages in a user's project) is not the user's commit, so None."""
    root = Path(package).parent
    if not (root / ".git").exists():
        return None
    try:
        import tomllib

        with open(root / "pyproject.toml", "rb") as f:
            name = tomllib.load(f).get("project", {}).get("name")
    except (OSError, ValueError):
        return None
    if name != "hosejax":
        return None
    try:
        top = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--show-toplevel", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
        )
        lines = top.stdout.splitlines()
        if top.returncode != 0 or len(lines) != 2 or Path(lines[0]).resolve() != root.resolve():
            return None
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=5,
        )
        if dirty.returncode != 0:
            return None
        return lines[1] + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None


#: the CF version every hosejax file follows (its global `Conventions` attribute)
CONVENTIONS = "CF-1.8"


#: units that UDUNITS does not know, written as "1" with what they are in the `comment`
PIXEL_UNITS = {
    "px": "in pixels",
    "length units (--scale per pixel)": "in the length units of --scale (the length of a pixel)",
}


def cf_attrs(dtype, long_name: str = "", units: str = "", comment: str = "", flags=()) -> dict:
    """The CF-1.8 attributes of a variable: `long_name`, `units` ("1" for dimensionless; none for
    strings), `comment`, `flag_values` (of the variable's dtype) and `flag_meanings` for status or
    type codes, and `_FillValue` NaN on floating-point variables (they use NaN for missing)."""
    dtype = np.dtype(dtype)
    if units in PIXEL_UNITS:  # image units are no UDUNITS unit: dimensionless, said in the comment
        said = PIXEL_UNITS[units]
        units, comment = "1", f"{said}; {comment}" if comment else said
    out: dict = {}
    if long_name:
        out["long_name"] = long_name
    if dtype.kind not in "OSUT":
        out["units"] = units or "1"
    if comment:
        out["comment"] = comment
    if flags:
        out["flag_values"] = np.array([v for v, _ in flags], dtype=dtype)
        out["flag_meanings"] = " ".join(m.replace(" ", "_") for _, m in flags)
    if dtype.kind == "f" and not flags:
        out["_FillValue"] = np.array(np.nan, dtype=dtype)
    return out


def string_values(values) -> np.ndarray:
    """Labels as variable-length UTF-8 strings: netCDF-4 NC_STRING, read back as `str` by h5netcdf
    and xarray (so `ds.sel(coord="x")` works), where fixed-length bytes would come back as bytes."""
    return np.array(
        [v.decode() if isinstance(v, bytes) else str(v) for v in np.asarray(values).reshape(-1)],
        dtype=h5py.string_dtype("utf-8"),
    ).reshape(np.shape(values))


def _stored(values) -> np.ndarray:
    arr = np.asarray(values)
    return string_values(arr) if arr.dtype.kind in "OSU" else arr


def set_attrs(ds, attrs: dict) -> None:
    """Write the attributes `attrs` on `ds` (a dataset or file)."""
    for k, v in attrs.items():
        ds.attrs[k] = v


def provenance(f: h5py.File, kind: str) -> None:
    """Global attributes every hosejax file carries: `Conventions` (CF-1.8), kind, versions,
    creation time, command, commit."""
    import jax

    import hosejax

    f.attrs["Conventions"] = CONVENTIONS
    f.attrs["hosejax_kind"] = kind
    f.attrs["hosejax_version"] = hosejax.__version__
    f.attrs["jax_version"] = jax.__version__
    f.attrs["created"] = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    f.attrs["command"] = " ".join(["hosejax", *sys.argv[1:]]) if sys.argv else ""
    commit = git_commit()
    if commit:
        f.attrs["git_commit"] = commit


def dimension(
    f: h5py.File, name: str, values, units: str = "", long_name: str = "", comment: str = ""
) -> h5py.Dataset:
    """A coordinate variable (a dimension scale) that xarray reads as a named dimension; labels are
    stored as UTF-8 strings (read back as `str`), numbers get `units` ("1" when dimensionless)."""
    ds = f.create_dataset(name, data=_stored(values))
    ds.make_scale(name)
    attrs = cf_attrs(ds.dtype, long_name, units, comment)
    attrs.pop("_FillValue", None)  # coordinates have no missing values
    set_attrs(ds, attrs)
    return ds


def variable(
    f: h5py.File,
    name: str,
    data,
    dims: tuple[str, ...],
    units: str = "",
    long_name: str = "",
    comment: str = "",
    flags=(),
    coordinates: str = "",
):
    """A data variable with its dimensions attached (the scales must exist) and its CF attributes
    (`cf_attrs`; `coordinates`: the auxiliary coordinates it uses, space-separated)."""
    ds = f.create_dataset(name, data=_stored(data))
    for i, d in enumerate(dims):
        ds.dims[i].attach_scale(f[d])
    set_attrs(ds, cf_attrs(ds.dtype, long_name, units, comment, flags))
    if coordinates:
        ds.attrs["coordinates"] = coordinates
    return ds
