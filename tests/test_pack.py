"""Packed results (issue 16): `storage: {compress: true}` and `hosejax pack` rewrite a complete result
chunked and gzip-compressed, with every value, dtype, dimension, coordinate and attribute unchanged;
incomplete results and other files are refused; a packed file still works with info, plot, --resume,
xarray and netCDF-C."""

import hashlib
import shutil
import textwrap
from pathlib import Path

import h5py
import numpy as np
import pytest
import xarray as xr

from hosejax import limits, locking
from hosejax.cli import main
from hosejax.sweep.config import load_config, parse_config
from hosejax.sweep.pack import CHUNK_BYTES, is_packed, pack_chunks
from hosejax.sweep.runner import run_sweep

BODY = """\
name: {name}
model: tube3
params: {{rho: 9.0}}
grid:
  u0: {{start: 0.01, stop: 1.2, num: 60}}
  xi: {{start: 0.05, stop: 12.0, num: 50}}
compute: [equilibria, stability, folds]
fold_axis: u0
fold_samples: 256
chunk: 1000
output: {out}
{extra}"""

#: attributes that differ between two runs of the same grid (timings, when, the config's text)
RUN_ATTRS = {"elapsed_s", "points_per_s", "compile_s", "grid_s", "created", "config", "name"}
SCALE_ATTRS = {"DIMENSION_LIST", "REFERENCE_LIST"}  # object references: compared as dims instead


def _write(tmp: Path, name: str, extra: str = "") -> Path:
    path = tmp / f"{name}.yaml"
    path.write_text(textwrap.dedent(BODY).format(name=name, out=tmp / f"{name}.h5", extra=extra))
    return path


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """(plain result, the same sweep with storage: {compress: true}, the latter's config)."""
    tmp = tmp_path_factory.mktemp("pack")
    quiet = lambda msg: None  # noqa: E731
    plain = run_sweep(load_config(_write(tmp, "plain")), log=quiet).path
    cfg = _write(tmp, "packed", "storage: {compress: true}\n")
    packed = run_sweep(load_config(cfg), log=quiet).path
    return plain, packed, cfg


def _objects(path) -> dict:
    """name -> (kind, attrs with their stored type and shape, dataset details)."""
    out = {}
    with h5py.File(path, "r") as f:

        def attrs(obj):
            got = {}
            for k in obj.attrs:
                if k in SCALE_ATTRS:
                    continue
                aid = obj.attrs.get_id(k)
                got[k] = (str(aid.dtype), aid.shape, obj.attrs[k])
            return got

        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                dims = [[s.name for s in dim.values()] for dim in obj.dims]
                out[name] = (
                    "dataset",
                    attrs(obj),
                    (obj.dtype.str, obj.id.get_type().get_class(), obj.shape, obj.maxshape),
                    obj[...],
                    dims,
                    obj.is_scale,
                )
            else:
                out[name] = ("group", attrs(obj))

        out["/"] = ("group", attrs(f))
        f.visititems(visit)
    return out


def _equal(a, b) -> bool:
    if isinstance(a, np.ndarray | np.generic) or isinstance(b, np.ndarray | np.generic):
        a, b = np.asarray(a), np.asarray(b)
        return (
            a.dtype == b.dtype
            and a.shape == b.shape
            and np.array_equal(a, b, equal_nan=a.dtype.kind == "f")
        )
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and a == b


def assert_same_content(path_a, path_b, ignore=frozenset()) -> None:
    """Every group and dataset, every attribute (value, stored type, shape), every dataset's values,
    dtype, shape, maximum shape and dimension scales equal (the attributes in `ignore` excepted)."""
    a, b = _objects(path_a), _objects(path_b)
    assert a.keys() == b.keys()
    for name in a:
        x, y = list(a[name]), list(b[name])
        x[1] = {k: v for k, v in x[1].items() if k not in ignore}
        y[1] = {k: v for k, v in y[1].items() if k not in ignore}
        assert _equal(tuple(x), tuple(y)), name


def _open(path):
    return xr.open_dataset(path, engine="h5netcdf")


def _sha(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def test_compress_config_gives_the_same_result_compressed_and_smaller(runs):
    plain, packed, _ = runs
    assert_same_content(plain, packed, ignore=RUN_ATTRS)
    with _open(plain) as a, _open(packed) as b:
        assert a.sizes == b.sizes
        assert list(a.coords) == list(b.coords)
        for name in a.variables:
            assert a[name].dims == b[name].dims, name
            assert a[name].dtype == b[name].dtype, name
            assert _equal(dict(a[name].attrs), dict(b[name].attrs)), name
            xr.testing.assert_identical(a[name].drop_attrs(), b[name].drop_attrs())
    with h5py.File(packed, "r") as f, h5py.File(plain, "r") as g:
        assert is_packed(f) and not is_packed(g)
        for name in ("x_eq", "eig_re", "eig_im", "x_eq_imag"):
            d = f[name]
            assert d.compression == "gzip" and d.shuffle and d.chunks is not None
            assert g[name].compression is None and g[name].chunks is None
            assert d.chunks == pack_chunks(d.shape, d.dtype.itemsize)
    assert packed.stat().st_size < 0.7 * plain.stat().st_size
    assert not [
        p for p in packed.parent.iterdir() if ".packing-" in p.name or p.name.endswith(".lock")
    ]


def test_netcdf_c_reads_the_packed_file(runs):
    netCDF4 = pytest.importorskip("netCDF4")
    plain, packed, _ = runs
    with netCDF4.Dataset(plain) as a, netCDF4.Dataset(packed) as b:
        assert list(a.dimensions) == list(b.dimensions)
        assert b["x_eq"].filters()["zlib"] and b["x_eq"].filters()["shuffle"]
        for name in a.variables:
            assert a[name].dimensions == b[name].dimensions
            np.testing.assert_array_equal(a[name][...], b[name][...])


def test_pack_command_rewrites_an_existing_result_exactly_and_is_idempotent(runs, tmp_path, capsys):
    plain, packed, _ = runs
    copy = tmp_path / "copy.h5"
    shutil.copyfile(plain, copy)
    assert main(["pack", str(copy)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"packed {copy}:") and "smaller" in out
    assert_same_content(plain, copy)  # every attribute too: nothing of the run's record changes
    with _open(plain) as a, _open(copy) as b:
        xr.testing.assert_identical(a, b)
    with h5py.File(copy, "r") as f, h5py.File(packed, "r") as g:
        assert f["x_eq"].chunks == g["x_eq"].chunks and f["x_eq"].compression == "gzip"
    before = _sha(copy)
    assert main(["pack", str(copy)]) == 0
    assert "packed already" in capsys.readouterr().out
    assert _sha(copy) == before
    assert [p.name for p in tmp_path.iterdir()] == ["copy.h5"]  # no temporary file, no lock left


def test_info_plot_and_resume_work_on_a_packed_result(runs, tmp_path, capsys):
    _, packed, cfg = runs
    assert main(["info", str(packed)]) == 0
    out = capsys.readouterr().out
    assert "complete" in out and "(u0, xi, branch)" in out and "INCOMPLETE" not in out
    assert main(["plot", str(packed), "--out", str(tmp_path)]) == 0
    paths = [Path(p) for p in capsys.readouterr().out.split()]
    assert paths and all(p.stat().st_size > 10_000 for p in paths)
    before = _sha(packed)
    assert main(["sweep", str(cfg), "--resume", "--quiet"]) == 0
    assert "already complete" in capsys.readouterr().out
    assert _sha(packed) == before


def test_storage_is_validated_and_not_in_the_fingerprint(tmp_path):
    text = textwrap.dedent(BODY).format(name="f", out=tmp_path / "f.h5", extra="")
    plain = parse_config(text)
    packed = parse_config(text + "storage: {compress: true}\n")
    assert not plain.compress and packed.compress
    assert plain.fingerprint() == packed.fingerprint()
    assert not parse_config(text + "storage: {compress: false}\n").compress
    with pytest.raises(ValueError, match=r"storage.compress: expected true or false"):
        parse_config(text + "storage: {compress: 1}\n", "c.yaml")
    with pytest.raises(ValueError, match="level"):
        parse_config(text + "storage: {level: 9}\n", "c.yaml")


def _incomplete(source: Path, dest: Path) -> Path:
    shutil.copyfile(source, dest)
    with h5py.File(dest, "r+") as f:
        f["_hosejax"]["task_done"][0] = 0
        f.attrs["status"] = "incomplete"
    return dest


def test_refusals_leave_the_file_unchanged(runs, tmp_path, capsys):
    plain, _, _ = runs
    bad = _incomplete(plain, tmp_path / "incomplete.h5")
    before = _sha(bad)
    assert main(["pack", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "incomplete" in err and "--resume" in err
    assert _sha(bad) == before

    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = np.arange(10_000.0)
    assert main(["pack", str(other)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a hosejax sweep result" in err

    text = tmp_path / "notes.h5"
    text.write_text("not HDF5")
    assert main(["pack", str(text)]) == 2
    assert "not a readable HDF5 file" in capsys.readouterr().err
    assert main(["pack", str(tmp_path / "missing.h5")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["incomplete.h5", "notes.h5", "other.h5"]


def test_pack_holds_the_lock_and_checks_the_disk(runs, tmp_path, capsys, monkeypatch):
    plain, _, _ = runs
    copy = tmp_path / "copy.h5"
    shutil.copyfile(plain, copy)
    before = _sha(copy)
    with locking.hold(copy, "hosejax sweep"):
        assert main(["pack", str(copy)]) == 2
    assert "is being written by another hosejax pack" in capsys.readouterr().err
    monkeypatch.setattr(limits, "free_disk", lambda path: 1000)
    assert main(["pack", str(copy)]) == 1
    assert "disk space" in capsys.readouterr().err
    assert _sha(copy) == before
    assert [p.name for p in tmp_path.iterdir()] == ["copy.h5"]


def test_chunks_are_balanced_over_the_axes_and_about_a_quarter_mebibyte():
    assert CHUNK_BYTES == 1 << 18
    # worked by hand: halve the longest chunk axis until the chunk holds at most 2^18 bytes
    assert pack_chunks((32, 32, 32, 32, 3), 8) == (8, 8, 8, 16, 3)  # 24,576 x 8 B = 197 kB
    assert pack_chunks((1000, 4), 8) == (1000, 4)  # fits whole
    assert pack_chunks((10**6,), 8) == (31250,)  # 10^6 / 32
    assert pack_chunks((4, 10**6), 1) == (4, 62500)
    assert pack_chunks((2, 2, 10**7), 8) == (2, 2, 4883)  # ceil-halved 11 times
    for shape, size in [((32, 32, 32, 32, 3), 8), ((7, 9999, 13), 8), ((3,), 8)]:
        chunks = pack_chunks(shape, size)
        assert np.prod(chunks) * size <= CHUNK_BYTES or np.prod(chunks) == 1
        assert all(1 <= c <= n for c, n in zip(chunks, shape, strict=True))


def test_an_interrupted_pack_leaves_the_result_as_it_was(runs, tmp_path, capsys, monkeypatch):
    from hosejax.sweep import pack

    plain, _, _ = runs
    copy = tmp_path / "copy.h5"
    shutil.copyfile(plain, copy)
    before = _sha(copy)
    copied = []

    def stop_after_one(src, group, name, level):
        if copied:
            raise KeyboardInterrupt
        copied.append(name)
        return original(src, group, name, level)

    original = pack._copy_dataset
    monkeypatch.setattr(pack, "_copy_dataset", stop_after_one)
    assert main(["pack", str(copy)]) == 130
    assert _sha(copy) == before
    assert [p.name for p in tmp_path.iterdir()] == ["copy.h5"]


def test_a_sweep_without_room_to_pack_is_complete_and_says_so(tmp_path, capsys, monkeypatch):
    from hosejax.sweep import pack

    monkeypatch.setattr(pack, "_METADATA_BYTES", 1 << 60)  # only the packing finds the disk full
    cfg = _write(tmp_path, "full", "storage: {compress: true}\n")
    assert main(["sweep", str(cfg), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "is complete but was not packed" in err and "hosejax pack" in err
    out = tmp_path / "full.h5"
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "complete" and not is_packed(f)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["full.h5", "full.yaml"]
