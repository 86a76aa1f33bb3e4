"""hosejax from Python: `hosejax.open` (sweep results, snapshot files, Koopman files) against the files
read with h5py, `hosejax.run` against the command line's result value for value, the readable reprs of
every model's parameters, and the typed DMD result against an independent numpy computation (the exact
DMD operator of a signal with known eigenvalue) and PyDMD."""

import shutil
import subprocess
import sys

import h5py
import jax
import numpy as np
import pytest
import xarray as xr
from pydmd import DMD

import hosejax
from hosejax.cli import main, one_line
from hosejax.koopman import DMDSettings, dmd, dmd_batch, dmd_sharded, frequencies
from hosejax.koopman.results import LEGACY_KEYS, DMDResult
from hosejax.models import MODELS

TINY = """\
model: tube3
params: {{rho: 9.0}}
grid:
  u0: {{start: 0.01, stop: 1.0, num: 6}}
  xi: {{start: 0.5, stop: 12.0, num: 5}}
compute: [equilibria, stability, folds]
fold_axis: u0
chunk: 10
output: {out}
"""


def _h5_variables(path) -> dict:
    """Every root-level dataset of the file with its attributes (h5py, independent of xarray)."""
    out = {}
    with h5py.File(path, "r") as f:
        for name, obj in f.items():
            if isinstance(obj, h5py.Dataset):
                out[name] = (obj[...], dict(obj.attrs))
    return out


def _check_against_h5(ds: xr.Dataset, path) -> None:
    """Every variable and coordinate of the file is in `ds` with its values; flags pass through."""
    stored = _h5_variables(path)
    assert set(stored) == set(ds.variables)
    for name, (values, attrs) in stored.items():
        got = ds[name].values
        if values.dtype.kind in "SO":  # fixed- or variable-length strings: xarray gives str
            values = np.vectorize(lambda b: b.decode() if isinstance(b, bytes) else b)(values)
        np.testing.assert_array_equal(got, values, err_msg=name)
        for key in ("flag_values", "flag_meanings", "units", "long_name"):
            if key in attrs:
                want = attrs[key]
                want = want.decode() if isinstance(want, bytes) else want
                np.testing.assert_array_equal(ds[name].attrs[key], want, err_msg=f"{name}.{key}")


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """A tiny sweep result written by the command line: (config path, result path)."""
    root = tmp_path_factory.mktemp("sweep")
    cfg = root / "tiny.yaml"
    out = root / "tiny.h5"
    cfg.write_text(TINY.format(out=out))
    assert main(["sweep", str(cfg), "--quiet"]) == 0
    return cfg, out


@pytest.fixture(scope="module")
def experiment(tmp_path_factory):
    """`hosejax synth --frames 6`, tracked and analysed: (snapshot file, Koopman file)."""
    root = tmp_path_factory.mktemp("exp")
    exp, snaps, koop = root / "exp", root / "snapshots.h5", root / "koopman.h5"
    assert main(["synth", "--out", str(exp), "--frames", "6"]) == 0
    track = ["track", "--left", exp / "left", "--right", exp / "right"]
    track += ["--rest-left", exp / "rest_left.png", "--rest-right", exp / "rest_right.png"]
    assert main([str(a) for a in [*track, "--dt", "1", "--out", snaps, "--quiet"]]) == 0
    assert main(["koopman", str(snaps), "--out", str(koop)]) == 0
    return snaps, koop


# ------------------------------------------------------------------------------------- hosejax.open


def test_open_a_sweep_result(sweep):
    _, out = sweep
    ds = hosejax.open(out)
    assert isinstance(ds, xr.Dataset)
    _check_against_h5(ds, out)
    assert ds["x_eq"].dims == ("u0", "xi", "branch")
    assert ds.attrs["status"] == "complete" and ds.attrs["hosejax_kind"] == "sweep"
    np.testing.assert_allclose(ds["u0"].values, np.linspace(0.01, 1.0, 6))
    picked = ds["x_eq"].sel(u0=0.5, method="nearest").values  # loaded: the file is closed
    assert picked.shape == (5, 4)  # (xi, branch)
    with hosejax.open(out, load=False) as lazy:
        xr.testing.assert_identical(lazy.load(), ds)


def test_open_refuses_an_incomplete_result_as_plot_does(sweep, tmp_path, capsys):
    _, out = sweep
    broken = tmp_path / "broken.h5"
    shutil.copy(out, broken)
    with h5py.File(broken, "r+") as f:  # as if stopped after the first chunk
        f["_hosejax"]["task_done"][1:] = 0
        f.attrs["status"] = "incomplete"
    capsys.readouterr()
    assert main(["plot", str(broken)]) == 2
    plot_says = capsys.readouterr().err.strip()
    assert "incomplete" in plot_says
    with pytest.raises(hosejax.UserError) as err:
        hosejax.open(broken)
    assert f"hosejax: error: {one_line(err.value)}" == plot_says


def test_open_refuses_what_it_cannot_read(tmp_path):
    with pytest.raises(hosejax.UserError, match="no such file"):
        hosejax.open(tmp_path / "missing.h5")
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = np.arange(3)
    with pytest.raises(hosejax.UserError, match="not a hosejax file"):
        hosejax.open(other)
    text = tmp_path / "notes.h5"
    text.write_text("not HDF5")
    with pytest.raises(hosejax.UserError, match="not a readable HDF5 file"):
        hosejax.open(text)


def test_open_a_snapshot_file(experiment):
    snaps, _ = experiment
    from hosejax.camera.pipeline import read_snapshots

    ds = hosejax.open(snaps)
    _check_against_h5(ds, snaps)
    ref = read_snapshots(snaps)
    assert ds["xyz"].dims == ("trial", "time", "point", "coord")
    assert ds["xyz"].shape == (1, 6, 100, 3)
    np.testing.assert_array_equal(ds["xyz"].values, ref["xyz"])
    np.testing.assert_array_equal(ds["time"].values, ref["time"])
    assert ds.attrs["dt"] == ref["dt"] == 1.0 and ds.attrs["hosejax_kind"] == "snapshots"
    assert list(ds["coord"].values) == ["x", "y", "z"]  # decoded from bytes
    assert ds["xyz"].sel(coord="z").shape == (1, 6, 100)


def test_open_a_koopman_file(experiment):
    _, koop = experiment
    ds = hosejax.open(koop)
    _check_against_h5(ds, koop)
    assert ds.attrs["hosejax_kind"] == "koopman"
    assert {"trial", "mode"} <= set(ds.dims)
    assert ds["cond"].dims == ("trial",)


# -------------------------------------------------------------------------------------- hosejax.run


def _same_result(ds: xr.Dataset, reference_path) -> None:
    with xr.open_dataset(reference_path, engine="h5netcdf") as ref:
        xr.testing.assert_equal(ds, ref.load())  # values, NaNs in place, dims and coordinates
    for name, (values, _) in _h5_variables(reference_path).items():
        np.testing.assert_array_equal(ds[name].values, values, err_msg=name)


def test_run_from_yaml_text_a_path_and_a_dict_equals_the_command_line(sweep, tmp_path):
    cfg, cli_out = sweep
    from_text = hosejax.run(TINY.format(out=tmp_path / "text.h5"))
    assert (tmp_path / "text.h5").exists()
    _same_result(from_text, cli_out)
    from_path = hosejax.run(cfg, out=tmp_path / "path.h5")
    _same_result(from_path, cli_out)
    from_str_path = hosejax.run(str(cfg), out=tmp_path / "strpath.h5")
    _same_result(from_str_path, cli_out)
    import yaml

    from_dict = hosejax.run(yaml.safe_load(TINY.format(out=tmp_path / "dict.h5")))
    _same_result(from_dict, cli_out)
    # an existing result: refused as the command refuses it, unless resume (complete: as it is) or force
    with pytest.raises(hosejax.UserError):
        hosejax.run(cfg, out=tmp_path / "path.h5")
    _same_result(hosejax.run(cfg, out=tmp_path / "path.h5", resume=True), cli_out)
    _same_result(hosejax.run(cfg, out=tmp_path / "path.h5", force=True), cli_out)
    with pytest.raises(hosejax.UserError, match="model"):
        hosejax.run("grid: {u0: {start: 0, stop: 1, num: 3}}\n")


def test_import_hosejax_stays_light():
    code = (
        "import sys, hosejax; "
        "heavy = [m for m in ('xarray', 'h5netcdf', 'hosejax.sweep.runner') if m in sys.modules]; "
        "assert not heavy, heavy; assert callable(hosejax.open) and callable(hosejax.run)"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


# ---------------------------------------------------------------------------------- readable params


@pytest.mark.parametrize("name", list(MODELS))
def test_default_params_repr_shows_the_numbers(name):
    model = MODELS[name]
    p = model.Params()
    text = repr(p)
    assert "f64[" not in text, text
    assert text.startswith(f"{type(p).__name__}(")
    for field, value in model.defaults.items():
        assert f"{field}={float(value)!r}" in text, (field, text)


def test_params_repr_arrays_compact_and_tracers_as_before():
    p = hosejax.Tube3Params(u0=np.linspace(0.1, 1.0, 50), xi=[1.0, 2.0, 3.0])
    text = repr(p)
    assert "xi=[1.0, 2.0, 3.0]" in text and "u0=f64[50](0.1..1)" in text and "h=0.1" in text
    assert "\n" not in text
    seen = []
    jax.jit(lambda q: seen.append(repr(q)) or q.h)(hosejax.Tube3Params())
    assert seen == [
        "Tube3Params(h=f64[], T=f64[], mu0=f64[], rho=f64[], F1=f64[], alpha=f64[], beta=f64[], "
        "xi=f64[], u0=f64[])"
    ]


# ------------------------------------------------------------------------------- typed DMD result

LAM = 0.99 * np.exp(0.3j)  # |lambda| = 0.99, arg lambda = 0.3
DT = 0.05


def _signal(n=6, m=24, seed=5):
    """x_k = Re(a lambda^k v): one conjugate pair of discrete eigenvalues, rank 2."""
    rng = np.random.default_rng(seed)
    v = rng.normal(size=n) + 1j * rng.normal(size=n)
    a = 1.3 - 0.4j
    k = np.arange(m)
    return np.real(a * np.outer(v, LAM**k))


def _exact_dmd_numpy(S, r):
    """Eigenvalues and unit modes of the exact DMD operator, rank r (Tu et al. 2014), in numpy."""
    X, Y = S[:, :-1], S[:, 1:]
    U, s, Vh = np.linalg.svd(X, full_matrices=False)
    U, s, V = U[:, :r], s[:r], Vh[:r].conj().T
    Atilde = U.conj().T @ Y @ V / s
    lam, W = np.linalg.eig(Atilde)
    phi = Y @ V / s @ W
    return lam, phi / np.linalg.norm(phi, axis=0)


def test_dmd_result_fields_against_numpy_and_the_known_eigenvalue():
    S = _signal()
    out = dmd(S, DMDSettings("exact"), DT)
    assert isinstance(out, DMDResult)
    r = int(out.rank)
    assert r == 2
    lam_np, phi_np = _exact_dmd_numpy(S, 2)
    order_np = np.argsort(-lam_np.imag)
    eigs = np.asarray(out.eigs[:r])
    order = np.argsort(-eigs.imag)
    np.testing.assert_allclose(eigs[order], lam_np[order_np], rtol=0, atol=1e-12)
    np.testing.assert_allclose(eigs[order], [LAM, np.conj(LAM)], rtol=0, atol=1e-12)
    # modes equal up to a phase
    u, w = np.asarray(out.modes[:, :r])[:, order], phi_np[:, order_np]
    phase = np.sum(np.conj(u) * w, axis=0)
    np.testing.assert_allclose(np.abs(phase), 1.0, rtol=1e-12)
    np.testing.assert_allclose(u * phase, w, rtol=0, atol=1e-12)
    # the rates, from the formulas and from the known eigenvalue
    log = np.log(eigs)
    np.testing.assert_allclose(out.omega[:r], log / DT, rtol=1e-14)
    np.testing.assert_allclose(out.frequency[:r], np.angle(eigs) / (2 * np.pi * DT), rtol=1e-14)
    np.testing.assert_allclose(out.growth_rate[:r], log.real / DT, rtol=1e-14)
    np.testing.assert_allclose(np.asarray(out.growth_rate[:r]), np.real(np.asarray(out.omega[:r])))
    np.testing.assert_allclose(
        np.sort(np.asarray(out.frequency[:r])), [-0.3 / (2 * np.pi * DT), 0.3 / (2 * np.pi * DT)]
    )
    np.testing.assert_allclose(out.growth_rate[:r], np.log(0.99) / DT, rtol=1e-10)
    assert float(out.dt) == DT
    # PyDMD's frequency, and our real rates
    with pytest.warns(UserWarning, match="condition number"):  # rank-2 data, as intended
        theirs = DMD(svd_rank=2, exact=True).fit(S)
    theirs.original_time["dt"] = DT
    np.testing.assert_allclose(np.sort(out.frequency[:r]), np.sort(theirs.frequency), atol=1e-12)
    f = frequencies(out.eigs, DT)
    np.testing.assert_allclose(f["hz"], out.frequency, rtol=1e-14)
    np.testing.assert_allclose(f["omega"], np.imag(out.omega), rtol=1e-14)
    np.testing.assert_allclose(f["growth"], out.growth_rate, rtol=1e-14)
    # padding past the rank is NaN in every per-mode field
    for name in ("eigs", "amplitudes", "mode_norm", "frequency", "omega", "growth_rate"):
        assert np.all(np.isnan(np.asarray(getattr(out, name))[r:])), name
    # the default dt is 1: rates per sample
    per_sample = dmd(S, DMDSettings("exact"))
    assert float(per_sample.dt) == 1.0
    np.testing.assert_allclose(
        per_sample.frequency[:r], np.angle(per_sample.eigs[:r]) / (2 * np.pi)
    )


def test_dmd_result_reads_by_the_old_keys():
    S = _signal()
    out = dmd(S, DMDSettings("svd"), DT)
    assert (
        list(out.keys())
        == list(LEGACY_KEYS)
        == [
            "eigenvalues",
            "modes",
            "amplitudes",
            "mode_norms",
            "rank",
            "numerical_rank",
            "cond",
            "singular_values",
        ]
    )
    assert out["eigenvalues"] is out.eigs and out["mode_norms"] is out.mode_norm
    assert out["modes"] is out.modes and out["cond"] is out.cond and "eigenvalues" in out
    old = dict(out)
    assert set(old) == set(LEGACY_KEYS) and len(out) == 8
    np.testing.assert_array_equal(old["singular_values"], out.singular_values)
    as_numpy = {k: np.asarray(v) for k, v in out.items()}
    assert as_numpy["eigenvalues"].dtype == np.complex128
    with pytest.raises(KeyError):
        out["frequency_hz"]


def test_dmd_result_is_a_pytree_that_vmaps_and_jits():
    S = np.stack([_signal(seed=s) for s in range(3)])
    dts = np.array([0.05, 0.1, 0.2])
    settings = DMDSettings("svd")
    batch = dmd_batch(S, settings, dts)
    assert isinstance(batch, DMDResult) and batch.eigs.shape == (3, 23)
    assert len(jax.tree.leaves(batch)) == 12
    mapped = jax.jit(jax.vmap(lambda s, d: dmd(s, settings, d)))(S, dts)
    sharded = dmd_sharded(S, settings, dt=dts)
    for i in range(3):
        one = dmd(S[i], settings, dts[i])
        for other in (batch, mapped, sharded):
            for name in ("eigs", "frequency", "growth_rate", "omega", "dt", "rank"):
                np.testing.assert_allclose(
                    np.asarray(getattr(other, name))[i],
                    np.asarray(getattr(one, name)),
                    rtol=1e-10,
                    atol=1e-12,
                    err_msg=name,
                )
    host = jax.tree.map(np.asarray, batch)
    assert isinstance(host, DMDResult) and isinstance(host.frequency, np.ndarray)
    np.testing.assert_allclose(dmd_batch(S, settings, 0.05).dt, 0.05)
