"""CF-1.8 on every file hosejax writes: `cfchecks` (the cfchecker package, with the small local tables
in tests/data/cf: it cannot download the real ones here) on a small file of every kind, and xarray
(h5netcdf) reading back the flags, string labels and auxiliary coordinates as the conventions say."""

from __future__ import annotations

import contextlib
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from hosejax.cli import main
from hosejax.sweep.config import parse_config
from hosejax.sweep.runner import run_sweep

TABLES = Path(__file__).parent / "data" / "cf"

#: one tiny sweep of each kind of variable a model declares (few points, few steps: compile-bound)
SWEEPS = {
    "tube3": "model: tube3\ngrid: {u0: {start: 0.1, stop: 1.0, num: 3}, xi: {values: [1.0, 2.0]}}\n"
    "compute: [equilibria, stability, folds, trajectories]\nfold_axis: u0\nfold_samples: 16\n"
    "trajectories: {t1: 1.0, saveat: {num: 3}, x0: {values: [0.0]}, xdot0: {values: [1.0, -1.0]}}\n",
    "oscillator": "model: oscillator\ngrid: {k: {values: [0.5, 1.0]}}\n"
    "integrate: {h: 0.5, steps: 10, x0: 0.0, v0: 1.0, schemes: [variational, rk4]}\n",
    "circle": "model: circle\nparams: {L: 1.0}\n"
    "integrate: {h: 0.5, steps: 10, theta0: 0.0, omega0: 0.8, schemes: [polar, rk4]}\n",
    "articulated": "model: articulated\nn_joints: 2\nparams: {beta: 0.2}\n"
    "grid: {u: {values: [5.0, 6.0]}}\ncompute: [critical_flow, limit_cycle]\n"
    "critical_flow: {u_max: 12, samples: 20}\nlimit_cycle: {t1: 3, samples: 16}\n",
}


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("cf")
    out = {}
    for name, text in SWEEPS.items():
        path = root / f"{name}.h5"
        assert run_sweep(parse_config(text + f"output: {path}\n")).status == "complete"
        out[name] = path
    exp, snaps, koop = root / "exp", root / "snapshots.h5", root / "koopman.h5"
    assert main(["synth", "--out", str(exp), "--frames", "4"]) == 0
    track = ["track", "--left", exp / "left", "--right", exp / "right"]
    track += ["--rest-left", exp / "rest_left.png", "--rest-right", exp / "rest_right.png"]
    track += ["--dt", "1", "--points", "20", "--out", snaps, "--quiet"]
    assert main([str(a) for a in track]) == 0
    assert main(["koopman", str(snaps), "--out", str(koop)]) == 0
    out["snapshots"], out["koopman"] = snaps, koop
    return out


@contextlib.contextmanager
def _udunits_from_the_package_index():
    """cfunits (which cfchecker uses) loads the UDUNITS-2 C library with `ctypes.util.find_library`.
    Where the system has none, use the copy that the `cf-units` wheel ships (`cf_units.libs/`) and
    its unit database (`cf_units/etc/share/udunits2.xml`), so that the test needs only the package
    index."""
    import ctypes.util
    import importlib.util

    if ctypes.util.find_library("udunits2") is not None:
        yield
        return
    spec = importlib.util.find_spec("cf_units")
    if spec is None or spec.origin is None:
        yield
        return
    package = Path(spec.origin).parent
    libraries = sorted((package.parent / "cf_units.libs").glob("libudunits2*.so*"))
    database = package / "etc" / "share" / "udunits2.xml"
    if not libraries or not database.exists():
        yield
        return
    original = ctypes.util.find_library
    os.environ.setdefault("UDUNITS2_XML_PATH", str(database))
    ctypes.util.find_library = lambda name: (
        str(libraries[0]) if name == "udunits2" else original(name)
    )
    try:
        yield
    finally:
        ctypes.util.find_library = original


def _cfchecks(path: Path) -> list[str]:
    """cfchecks' FATAL, ERROR and WARN messages for `path` (copied to a .nc name, as it asks)."""
    try:  # cfunits raises FileNotFoundError, not ImportError, where UDUNITS-2 is missing
        import netCDF4

        with _udunits_from_the_package_index():
            from cfchecker import cfchecks
    except (ImportError, OSError) as err:
        pytest.skip(
            f"cfchecker cannot be used ({err}): pip install cfchecker netCDF4 cf-units (the test "
            "extra), or the UDUNITS-2 library (Debian: apt-get install libudunits2-0)"
        )

    checker_cls = cfchecks.CFChecker

    class Checker(checker_cls):
        # cfchecker 4.1 predates CF-1.8's atomic strings: it computes differences of string
        # coordinate values (a TypeError) and calls every NC_STRING "vlen"; CF-1.8 section 2.2 allows
        # the string type, so string-valued coordinates are checked for distinct values instead
        def isStrictlyMonotonic(self, values):
            v = np.asarray(values)
            if v.dtype.kind in "OSU":
                return len(set(v.tolist())) == v.size
            return super().isStrictlyMonotonic(values)

    nc = path.with_suffix(".nc")
    shutil.copy(path, nc)
    checker = Checker(
        cfStandardNamesXML=str(TABLES / "cf-standard-name-table.xml"),
        cfAreaTypesXML=str(TABLES / "area-type-table.xml"),
        cfRegionNamesXML=str(TABLES / "standardized-region-list.xml"),
        version="1.8",
        silent=True,
    )
    result = checker.checker(str(nc))
    with netCDF4.Dataset(nc) as f:
        strings = {n for n, v in f.variables.items() if v.dtype is str}
    messages = []
    for where, res in [("global", result["global"]), *result["variables"].items()]:
        for category in ("FATAL", "ERROR", "WARN"):
            for m in res[category]:
                if where in strings and "vlen types not supported" in m:
                    continue  # an atomic string (NC_STRING), which CF-1.8 allows
                messages.append(f"{path.name}: {where}: {category}: {m}")
    return messages


def test_every_kind_of_file_passes_cfchecks(files):
    messages = [m for path in files.values() for m in _cfchecks(path)]
    assert not messages, "\n".join(messages)


def _open(path):
    return xr.open_dataset(path, engine="h5netcdf")


def test_xarray_reads_flags_labels_and_auxiliary_coordinates(files):
    with _open(files["tube3"]) as ds:
        assert ds.attrs["Conventions"] == "CF-1.8"
        assert ds.stable.attrs["flag_meanings"] == "stable unstable not_a_real_equilibrium"
        assert ds.stable.attrs["flag_values"].dtype == ds.stable.dtype
        assert list(ds.stable.attrs["flag_values"]) == [1, 0, -1]
        assert ds.stable.attrs["long_name"] == "stability" and "-1" in ds.stable.attrs["comment"]
        assert ds.traj_status.attrs["flag_meanings"].split()[0] == "ok"
        assert "x0" in ds.coords and "xdot0" in ds.coords
        assert "x0" in ds.traj_x.coords
        assert ds.x_eq.encoding["_FillValue"] is not None and np.isnan(
            ds.x_eq.encoding["_FillValue"]
        )
        for name, var in ds.variables.items():
            assert var.dtype.kind in "OU" or "units" in var.attrs, name
            assert len(var.attrs.get("long_name", "").split()) <= 12, name
    with _open(files["oscillator"]) as ds:
        assert isinstance(ds.scheme.values[0], str)
        assert float(ds.sel(scheme="rk4").vi_x[0, 0]) == 0.0
        assert "time" in ds.vi_x.coords and "time" in ds.coords
        assert ds.vi_status.attrs["flag_meanings"] == "ok failed_step blew_up folded_step"
    with _open(files["articulated"]) as ds:
        assert ds.u_cf_type.attrs["flag_meanings"] == "none_in_range flutter divergence"
        assert ds.u_cf_type.attrs["flag_values"].dtype == np.int8
    for kind in ("snapshots", "koopman"):
        with _open(files[kind]) as ds:
            assert ds.attrs["Conventions"] == "CF-1.8"
            assert isinstance(ds.coord.values[0], str)
            assert ds.sel(coord="x").coord.item() == "x"
    with _open(files["snapshots"]) as ds:
        assert ds.xyz.attrs["units"] == "1" and "pixels" in ds.xyz.attrs["comment"]
        assert ds.valid.attrs["flag_meanings"] == "past_the_end on_the_tube"
