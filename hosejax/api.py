"""hosejax from Python (a script, a notebook): `open` any hosejax file as an `xarray.Dataset`, `run` a
sweep and get its result as one.

    >>> import hosejax
    >>> ds = hosejax.run("configs/fig3_2.yaml")          # or YAML text, or a dict
    >>> ds = hosejax.open("sweeps/fig3_2.h5")            # a sweep result, snapshots, Koopman
    >>> ds["x_eq"].sel(u0=0.5, method="nearest")

Both refuse what the command line refuses, with the same one-line `UserError` messages. xarray, h5py
and the sweep engine are imported only when called, so that `import hosejax` stays light.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

from hosejax.errors import UserError

if TYPE_CHECKING:
    import xarray

__all__ = ["open", "run"]

#: what `open` reads, by the `hosejax_kind` attribute the writers put on every file
KINDS = ("sweep", "snapshots", "koopman")


class OpenError(UserError, ValueError):
    """A file `hosejax.open` cannot read (missing, not HDF5, not a hosejax file)."""


def _kind(path: Path) -> str | None:
    """The file's `hosejax_kind`; "sweep" for a result without one (older files); None if neither."""
    import h5py

    from hosejax.sweep.store import _BOOK

    try:
        f = h5py.File(path, "r")
    except OSError as err:
        first = str(err).splitlines()[0] if str(err).strip() else type(err).__name__
        raise OpenError(f"{path}: not a readable HDF5 file ({first})") from None
    with f:
        kind = f.attrs.get("hosejax_kind")
        kind = kind.decode() if isinstance(kind, bytes) else kind
        if kind is None and _BOOK in f:
            return "sweep"
        return None if kind is None else str(kind)


def _check_sweep(path: Path) -> None:
    """Refuse what `hosejax plot` refuses: not a result, a part, damaged, or incomplete (its message)."""
    from hosejax.sweep.results import open_result

    with open_result(path) as result:  # missing, damaged, a part: ResultError (a UserError)
        result.require_complete()


def open(path: str | Path, *, load: bool = True) -> xarray.Dataset:  # noqa: A001 (hosejax.open)
    """Any hosejax file as an `xarray.Dataset`: a sweep result (`hosejax sweep`), a snapshot file
    (`hosejax track`) or a Koopman file (`hosejax koopman`).

    Dimensions, coordinates, units and `long_name`s are the file's; flag variables keep their CF
    `flag_values` / `flag_meanings` attributes as written; byte-string coordinates (e.g. `coord`:
    x, y, z) are decoded to `str`. The file's global attributes (config, provenance) are `ds.attrs`.

    A sweep result is refused as `hosejax plot` refuses it: missing, damaged, one process's part, or
    incomplete (same message: finish it with `hosejax sweep CONFIG --resume`). Refusals are
    `hosejax.UserError`s.

    `load=True` (default) reads everything into memory and closes the file (nothing stays open, the
    file may be rewritten); `load=False` returns the lazy dataset, to close yourself (`with
    hosejax.open(path, load=False) as ds:`).
    """
    import numpy as np
    import xarray as xr

    path = Path(path)
    if not path.exists():
        from hosejax.sweep.parts import parts_dir

        if parts_dir(path).is_dir():
            _check_sweep(path)  # open_result's message: how to merge a multi-process run's parts
        raise OpenError(
            f"{path}: no such file; give an .h5 that hosejax sweep, track or koopman wrote"
        )
    if path.is_dir():
        raise OpenError(
            f"{path}: is a folder; give an .h5 that hosejax sweep, track or koopman wrote"
        )
    kind = _kind(path)
    if kind in ("sweep", "sweep-part"):
        _check_sweep(path)
    elif kind == "snapshots":
        from hosejax.camera.pipeline import read_snapshots

        read_snapshots(path)  # refuses an incomplete or damaged snapshot file (CameraError)
    elif kind != "koopman":
        what = f"a {kind!r} file" if kind else "not a hosejax file (no hosejax_kind attribute)"
        raise OpenError(
            f"{path}: {what}; hosejax.open reads sweep results, snapshot files and Koopman files"
        )
    ds = xr.open_dataset(path, engine="h5netcdf")
    try:
        if load:
            ds.load()
        for name in list(ds.coords):
            values = ds[name].values
            if values.dtype.kind == "S":
                ds = ds.assign_coords(
                    {name: (ds[name].dims, np.char.decode(values, "utf-8"), ds[name].attrs)}
                )
    except BaseException:
        ds.close()
        raise
    if load:
        ds.close()
    return ds


def run(
    config: str | Path | Mapping,
    out: str | Path | None = None,
    *,
    force: bool = False,
    resume: bool = False,
    progress: bool = False,
    load: bool = True,
) -> xarray.Dataset:
    """Run a sweep from Python and return its result as `hosejax.open` does.

    `config`: a path to a YAML config (a `Path`, or a `str` without a newline that names an existing
    file or ends in .yaml/.yml), the YAML text itself, or a mapping (the parsed YAML). It is validated
    as `hosejax sweep CONFIG` validates it (`ConfigError` naming the key). `out`, `force`, `resume` are
    the command's `--out`, `--force`, `--resume`: the result goes to `out` (default: the config's
    `output`, relative to the working folder as on the command line); an existing result is refused
    unless `force` (replace it) or `resume` (continue it; a complete one is returned as it is).
    Progress and log lines go to the ``hosejax`` logger (`hosejax.progress`), silent until logging
    is configured for INFO; `progress=True` does that unless it is configured already
    (`hosejax.progress.configure()`: a bar on a terminal, else a line every 30 s; in a notebook
    call ``hosejax.progress.configure(bars=True)`` first for a bar). `load` as in `open`.
    """
    from hosejax.sweep.config import load_config, parse_config
    from hosejax.sweep.runner import run_sweep

    if isinstance(config, Mapping):
        import yaml

        cfg = parse_config(yaml.safe_dump(dict(config), sort_keys=False), source="<config>")
    elif isinstance(config, Path) or (
        isinstance(config, str)
        and "\n" not in config
        and (Path(config).is_file() or Path(config).suffix in (".yaml", ".yml"))
    ):
        cfg = load_config(config)
    elif isinstance(config, str):
        cfg = parse_config(config, source="<config>")
    else:
        raise TypeError(
            f"config must be a path, YAML text or a mapping, got {type(config).__name__}"
        )
    if out is not None:
        out = Path(out)
        if out.suffix not in (".h5", ".nc", ".hdf5"):
            raise UserError(f"out={str(out)!r}: give a file name ending in .h5")
    if progress:
        from hosejax import progress as reporting

        if not reporting.LOGGER.isEnabledFor(logging.INFO):
            reporting.configure()
    summary = run_sweep(cfg, out, resume=resume, force=force)
    return open(summary.path, load=load)
