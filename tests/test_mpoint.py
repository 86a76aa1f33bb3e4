"""The m-point tube (§4): against the 3-point tube at n = 2, against an independent symbolic derivation of
(4.9) at n = 3, 4, and its equilibria against the exact structure of its static equations."""

import dataclasses
import functools
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as ref

from hosejax.models.mpoint import equations as mpoint
from hosejax.models.tube3 import equations as tube3
from hosejax.models.tube3 import trajectories as tube3_trajectories
from hosejax.models.tube3.params import Tube3Params
from hosejax.numerics.roots import Search

CLOSURES = ("uniform", "momentum")


def params(d):
    return Tube3Params(**{k: float(v) for k, v in d.items()})


def random_states(rng, n, d, scale=0.6):
    return [rng.uniform(-scale, scale, d) for _ in range(3)]


@pytest.mark.parametrize("closure", CLOSURES)
def test_two_segments_is_exactly_the_three_point_tube(closure, rng):
    model = mpoint.MPoint(2, closure)
    res = jax.jit(lambda x, xp, xpp, p: mpoint.residual(model, x, xp, xpp, p))
    for _ in range(20):
        p = params(ref.random_params(rng))
        x, xp, xpp = rng.uniform(-0.8, 0.8, 3)
        expected = float(tube3.residual(x, xp, xpp, p))
        got = float(res(jnp.array([x]), jnp.array([xp]), jnp.array([xpp]), p)[0])
        assert abs(got - expected) <= 1e-12 * max(1.0, abs(expected))


@pytest.mark.parametrize(
    "n,closure", [(3, "uniform"), (3, "momentum"), (4, "uniform"), (4, "momentum")]
)
def test_point_equations_match_a_symbolic_derivation(n, closure, rng):
    model = mpoint.MPoint(n, closure)
    res = jax.jit(lambda x, xp, xpp, p: mpoint.residual(model, x, xp, xpp, p))
    for _ in range(6):
        pd = {k: float(v) for k, v in ref.random_params(rng).items()}
        x, xp, xpp = random_states(rng, n, n - 1)
        expected = ref.mpoint_residual(n, closure, x, xp, xpp, **pd)
        got = np.asarray(res(x, xp, xpp, params(pd)))
        np.testing.assert_allclose(got, expected, rtol=1e-11, atol=1e-11 * np.max(np.abs(expected)))


def test_closures_agree_at_two_segments_and_differ_beyond(rng):
    pd = {k: float(v) for k, v in ref.random_params(rng).items()}
    p = params(pd)
    x, xp, xpp = random_states(rng, 2, 1)
    a = mpoint.residual(mpoint.MPoint(2, "uniform"), x, xp, xpp, p)
    b = mpoint.residual(mpoint.MPoint(2, "momentum"), x, xp, xpp, p)
    np.testing.assert_allclose(a, b, rtol=1e-13)
    x, xp, xpp = random_states(rng, 3, 2)
    a = mpoint.residual(mpoint.MPoint(3, "uniform"), x, xp, xpp, p)
    b = mpoint.residual(mpoint.MPoint(3, "momentum"), x, xp, xpp, p)
    assert np.max(np.abs(np.asarray(a) - np.asarray(b))) > 1e-3 * np.max(np.abs(np.asarray(a)))


@functools.cache
def _analyzer(n, closure, starts, max_roots):
    model = mpoint.MPoint(n, closure)
    search = Search(starts=starts, max_roots=max_roots)
    points = jnp.asarray(search.start_points(model.dof))
    return model, jax.jit(lambda p: mpoint.analyze(model, p, points, search))


def _analyze(n, closure, p, starts=256, max_roots=32):
    model, fn = _analyzer(n, closure, starts, max_roots)
    return model, {k: np.asarray(v) for k, v in fn(p).items()}


@pytest.mark.parametrize("closure", CLOSURES)
def test_two_segment_equilibria_and_roots_match_tube3(closure):
    for u0 in (0.2, 0.5, 1.0):
        p = dataclasses.replace(Tube3Params(), u0=u0)
        _, a = _analyze(2, closure, p, starts=64)
        found = a["x"][:, 0]
        ok = np.isfinite(found)
        t = tube3.equilibria(p)
        real = np.asarray(t.x)[np.asarray(t.is_real)]
        np.testing.assert_allclose(np.sort(found[ok]), np.sort(real), atol=1e-9)
        assert int(a["count"]) == len(real)
        for xe, re, im in zip(found[ok], a["eig_re"][ok], a["eig_im"][ok], strict=False):
            c2, c1, c0 = ref.char_coeffs(xe, **dict(ref.THESIS, u0=u0))
            expected = np.sort_complex(np.roots([c2, c1, c0]))
            np.testing.assert_allclose(
                np.sort_complex(re + 1j * im), expected, rtol=1e-8, atol=1e-8
            )


def test_three_segment_equilibria_are_the_exact_static_cascade():
    """Uniform closure: at rest R_1 + R_2 depends on x_1 alone (it is the n = 2 equation) and R_2 = 0
    is a polynomial in x_2 for fixed x_1, so the equilibria are exactly {(a, b): a a root of the first,
    b of the second}, from numpy.roots on the symbolic static equations."""
    pd = dict(ref.THESIS, u0=1.0)
    _, a = _analyze(3, "uniform", params(pd), starts=512)
    expected = [
        (x1, x2)
        for x1 in ref.mpoint_static_roots(2, "uniform", [], **pd)
        for x2 in ref.mpoint_static_roots(3, "uniform", [x1], **pd)
        if abs(x2) <= 12.0
    ]
    found = a["x"][np.isfinite(a["x"][:, 0])]
    assert int(a["count"]) == len(expected) == len(found) == 16
    for e in expected:
        assert np.min(np.max(np.abs(found - np.asarray(e)), axis=1)) < 1e-8, e
    assert np.all(a["residual"][np.isfinite(a["residual"])] < 1e-9)


@pytest.mark.parametrize("closure", CLOSURES)
def test_reported_equilibria_have_small_residuals_and_fd_eigenvalues(closure):
    p = dataclasses.replace(Tube3Params(), u0=0.7, xi=2.0)
    model, a = _analyze(3, closure, p, starts=128)
    ok = np.isfinite(a["x"][:, 0])
    assert ok.sum() >= 4 and np.all(a["residual"][ok] < 1e-9)
    # x = 0 is branch 0
    assert np.all(a["x"][0] == 0.0)
    field = jax.jit(lambda y: mpoint.vector_field(model, 0.0, y, p))
    for xe, re, im in list(zip(a["x"][ok], a["eig_re"][ok], a["eig_im"][ok], strict=False))[:4]:
        np.testing.assert_allclose(np.asarray(mpoint.steady_residual(model, xe, p)), 0.0, atol=1e-9)
        y0 = np.concatenate([xe, np.zeros(2)])
        eps = 1e-6
        cols = [
            (np.asarray(field(y0 + eps * e)) - np.asarray(field(y0 - eps * e))) / (2 * eps)
            for e in np.eye(4)
        ]
        fd = np.sort_complex(np.linalg.eigvals(np.stack(cols, axis=1)))
        got = np.sort_complex(re + 1j * im)
        np.testing.assert_allclose(got, fd, rtol=1e-5, atol=1e-5 * np.max(np.abs(fd)))


def test_cli_point_json_mpoint(capsys):
    from hosejax.cli import main

    code = main(
        [
            "point",
            "--model",
            "mpoint",
            "--n-segments",
            "3",
            "--u0",
            "1.0",
            "--starts",
            "512",
            "--json",
        ]
    )
    out, err = capsys.readouterr()
    assert code == 0, err
    result = json.loads(out)
    assert result["model"] == "mpoint" and result["n_segments"] == 3
    assert result["search"]["found"] == len(result["equilibria"]) == 16
    pd = dict(ref.THESIS, u0=1.0)
    for e in result["equilibria"]:
        assert len(e["x"]) == 2 and len(e["eigenvalues"]) == 4 and e["residual"] < 1e-9
        got = ref.mpoint_residual(3, "uniform", e["x"], [0, 0], [0, 0], **pd)
        assert np.max(np.abs(got)) < 1e-8


def test_cli_scan_mpoint_two_segments_matches_tube3(capsys):
    from hosejax.cli import main

    code = main(
        [
            "scan",
            "--model",
            "mpoint",
            "--n-segments",
            "2",
            "--axis",
            "u0",
            "--from",
            "0.01",
            "--to",
            "1",
            "--num",
            "101",
            "--json",
        ]
    )
    out, err = capsys.readouterr()
    assert code == 0, err
    events = json.loads(out)["events"]
    folds = [e["value"] for e in events if e["type"] == "fold"]
    changes = [e["value"] for e in events if e["type"] == "stability_change"]
    np.testing.assert_allclose(folds, [0.3008947074], atol=1e-8)
    assert changes and np.allclose(changes, 0.1213828827, atol=1e-8)


def test_sweep_mpoint_hdf5_layout(tmp_path):
    import h5py

    from hosejax.sweep.config import load_config
    from hosejax.sweep.runner import run_sweep

    path = tmp_path / "m.yaml"
    path.write_text(
        "model: mpoint\nn_segments: 3\ngrid:\n  u0: {values: [0.05, 0.5, 1.0]}\n"
        "compute: [equilibria, stability]\nsearch: {starts: 256, max_roots: 40}\n"
        f"output: {tmp_path / 'm.h5'}\n"
    )
    run_sweep(load_config(path))
    with h5py.File(tmp_path / "m.h5") as f:
        x = f["x_eq"][...]
        count = f["n_equilibria"][...]
        assert x.shape == (3, 16, 2)  # branch shrunk from 40 to the most found (16 at u0 = 1)
        assert count.tolist() == [int(np.isfinite(x[i, :, 0]).sum()) for i in range(3)]
        assert count[-1] == 16 and np.all(np.isnan(x[0, count[0] :]))
        assert f["eig_re"].shape == (3, 16, 4)
        assert np.all(f["n_converged"][...] >= count)
        r = f["eq_residual"][...]
        assert np.all(r[np.isfinite(r)] < 1e-9)
        # the n = 2 cascade: the first dof of every equilibrium is an equilibrium of tube3
        real = np.asarray(tube3.equilibria(dataclasses.replace(Tube3Params(), u0=1.0)).x)
        for x1 in x[2, : count[2], 0]:
            assert np.min(np.abs(real - x1)) < 1e-8
    import xarray as xr

    ds = xr.open_dataset(tmp_path / "m.h5", engine="h5netcdf")
    try:
        assert ds["x_eq"].dims == ("u0", "branch", "dof")
        assert ds["eig_im"].dims == ("u0", "branch", "mode")
        assert ds.sizes["dof"] == 2 and ds.attrs["model"] == "mpoint"
    finally:
        ds.close()


def test_bad_model_settings_are_clear():
    with pytest.raises(ValueError, match="n_segments must be a whole number >= 2"):
        mpoint.MPoint(1)
    with pytest.raises(ValueError, match="mu_closure must be one of uniform, momentum"):
        mpoint.MPoint(3, "pressure")
    assert tuple(mpoint.CLOSURES) == CLOSURES


BASE = "model: mpoint\ngrid:\n  u0: {start: 0.1, stop: 1, num: 3}\n"


@pytest.mark.parametrize(
    "extra,needle",
    [
        ("", "model mpoint needs n_segments"),
        ("n_segments: 1\n", "n_segments: expected a whole number >= 2"),
        ("n_segments: 3\nmu_closure: pressure\n", "mu_closure: expected 'uniform' or 'momentum'"),
        ("n_segments: 3\nsearch: {method: sobol}\n", "search.method: expected 'halton' or 'grid'"),
        ("n_segments: 3\nsearch: {starts: 0}\n", "search.starts"),
        ("n_segments: 3\nsearch: {tolerance: 1}\n", "search.tolerance"),
        ("n_segments: 3\nstudy: refinement\n", "needs a list of segment counts"),
        ("n_segments: [3, 2]\nstudy: refinement\n", "must be increasing"),
        ("n_segments: [2, 3]\nstudy: refinement\nscalings: [fixed_mass]\n", "scalings"),
        ("n_segments: 3\nscalings: [fixed_h]\n", "scalings belong to study: refinement"),
    ],
)
def test_mpoint_config_mistakes_name_the_key(extra, needle):
    from hosejax.sweep.config import ConfigError, parse_config

    with pytest.raises(ConfigError, match=needle):
        parse_config(BASE + extra, source="m.yaml")


def test_mpoint_keys_on_tube3_are_an_error():
    from hosejax.sweep.config import ConfigError, parse_config

    with pytest.raises(ConfigError, match="n_segments is a setting of model mpoint, not tube3"):
        parse_config(BASE.replace("mpoint", "tube3") + "n_segments: 3\n", source="t.yaml")


def test_two_segment_trajectories_are_the_tube3_trajectories():
    """The same diffrax solve of the same equation: the m-point system at n = 2 against (3.38)."""
    from hosejax.integrate import trajectories

    settings = trajectories.Settings(
        t0=0.0, t1=3.0, saveat=tuple(np.linspace(0, 3, 13)), rtol=1e-10, atol=1e-10
    )
    p = dataclasses.replace(Tube3Params(), u0=0.5)
    search = Search(starts=16, max_roots=8)
    system = mpoint.system(mpoint.MPoint(2), jnp.asarray(search.start_points(1)), search)
    for x0, v0 in ((0.5, 2.0), (-1.0, 5.0)):
        a = jax.jit(lambda x0, v0: trajectories.solve_system(system, x0, v0, p, settings))(
            jnp.array([x0]), jnp.array([v0])
        )
        b = jax.jit(lambda x0, v0: tube3_trajectories.solve(x0, v0, p, settings))(x0, v0)
        assert int(a["status"]) == int(b["status"]) == 0
        np.testing.assert_allclose(
            np.asarray(a["x"])[:, 0], np.asarray(b["x"]), rtol=1e-7, atol=1e-8
        )


def test_a_collapsing_segment_is_a_singular_status():
    """A segment whose length h(1 + x_i) reaches 0 carries no mass: M(x) is singular there (status 2)."""
    model = mpoint.MPoint(3)
    p = Tube3Params()
    assert abs(float(mpoint.singular_indicator(model, jnp.array([0.0, -1.0]), p))) < 1e-12
    assert abs(float(mpoint.singular_indicator(model, jnp.zeros(2), p)) - 1.0) < 1e-12


@pytest.mark.parametrize("closure", CLOSURES)
def test_linearization_is_the_jacobian_of_the_vector_field_at_equilibria(closure):
    p = dataclasses.replace(Tube3Params(), u0=0.8)
    model, a = _analyze(4, closure, p, starts=64)
    full_jacobian = jax.jit(jax.jacfwd(lambda y: mpoint.vector_field(model, 0.0, y, p)))
    fast_jacobian = jax.jit(lambda x: mpoint.linearization(model, x, p))
    for xe in a["x"][np.isfinite(a["x"][:, 0])][:5]:
        full = full_jacobian(jnp.concatenate([jnp.asarray(xe), jnp.zeros(3)]))
        fast = fast_jacobian(jnp.asarray(xe))
        np.testing.assert_allclose(fast, full, rtol=1e-8, atol=1e-8 * float(jnp.max(jnp.abs(full))))


@pytest.mark.parametrize("closure", CLOSURES)
def test_steady_residual_is_the_residual_at_rest(closure, rng):
    model = mpoint.MPoint(5, closure)
    for _ in range(5):
        p = params(ref.random_params(rng))
        x = rng.uniform(-0.8, 0.8, 4)
        full = np.asarray(mpoint.residual(model, x, np.zeros(4), np.zeros(4), p))
        fast = np.asarray(mpoint.steady_residual(model, x, p))
        np.testing.assert_allclose(fast, full, rtol=1e-12, atol=1e-12 * np.max(np.abs(full)))


@pytest.mark.parametrize("closure", CLOSURES)
@pytest.mark.parametrize("n", [2, 3, 5, 16])
def test_coloured_steady_jacobian_is_the_autodiff_jacobian(n, closure, rng):
    """Three JVPs and the sparsity of (4.9) at rest give the same matrix as d JVPs (`jax.jacfwd`)."""
    model = mpoint.MPoint(n, closure)
    fast = jax.jit(lambda x, p: mpoint.steady_jacobian(model, x, p))
    full = jax.jit(jax.jacfwd(lambda x, p: mpoint.steady_residual(model, x, p)))
    for _ in range(3):
        p = params(ref.random_params(rng))
        x = rng.uniform(-1.5, 1.5, n - 1)
        a, b = np.asarray(fast(x, p)), np.asarray(full(x, p))
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-13 * np.max(np.abs(b)))


@pytest.mark.parametrize("closure", CLOSURES)
def test_analyze_batch_is_vmap_analyze(closure):
    """The Newton queue (converged starts stop) finds the equilibria that every start running all
    max_iterations finds, with the same eigenvalues, and numpy agrees on those eigenvalues."""
    model = mpoint.MPoint(4, closure)
    search = Search(starts=64, max_roots=24)
    starts = jnp.asarray(search.start_points(model.dof))
    pts = dataclasses.replace(
        Tube3Params(), u0=np.array([0.2, 0.5, 0.8, 1.0]), xi=np.array([1.0, 2.5, 0.7, 4.0])
    ).broadcast()
    batch = jax.jit(lambda q: mpoint.analyze_batch(model, q, starts, search, lanes=48))(pts)
    each = jax.jit(jax.vmap(lambda q: mpoint.analyze(model, q, starts, search)))(pts)
    batch, each = (jax.tree.map(np.asarray, a) for a in (batch, each))
    np.testing.assert_array_equal(batch["count"], each["count"])
    np.testing.assert_array_equal(batch["converged"], each["converged"])
    field_jac = jax.jit(jax.jacfwd(lambda y, p: mpoint.vector_field(model, 0.0, y, p)))
    for i in range(4):
        have = np.isfinite(each["x"][i][:, 0])
        np.testing.assert_array_equal(np.isfinite(batch["x"][i][:, 0]), have)
        p = jax.tree.map(lambda a, i=i: a[i], pts)
        for j in np.nonzero(have)[0]:
            k = np.argmin(np.max(np.abs(batch["x"][i][have] - each["x"][i][j]), axis=1))
            np.testing.assert_allclose(batch["x"][i][have][k], each["x"][i][j], atol=1e-9)
            ev = batch["eig_re"][i][have][k] + 1j * batch["eig_im"][i][have][k]
            y = np.concatenate([batch["x"][i][have][k], np.zeros(model.dof)])
            expected = np.linalg.eigvals(np.asarray(field_jac(y, p)))
            gap = np.max(np.min(np.abs(expected[:, None] - ev[None, :]), axis=1))
            assert gap <= 1e-8 * max(1.0, np.max(np.abs(expected)))
            assert batch["stable"][i][have][k] == each["stable"][i][j]
            assert batch["residual"][i][have][k] <= search.ftol


@pytest.mark.parametrize("closure", CLOSURES)
def test_velocity_block_vanishes_only_without_flow(closure):
    """At x' = 0 the first-order Jacobian is [[0, I], [A, B]] with B = -M^-1 C. Without flow (u0 = 0)
    the Lagrangian (2.46) is even in the velocities (u_i and gamma_i are both linear in x', so the fluid
    term is quadratic in them), so C = 0 and the eigenvalues are the pairs +-sqrt(eig(A)); with flow
    the cross term rho F gamma u (kappa/h) and the closure's u(F') give C != 0, so the m-point
    eigenvalues need the full 2(n-1) x 2(n-1) problem."""
    model = mpoint.MPoint(5, closure)
    for u0 in (0.0, 0.5):
        p = dataclasses.replace(Tube3Params(), u0=u0)
        _, a = _analyze(5, closure, p, starts=64)
        roots = a["x"][np.isfinite(a["x"][:, 0])]
        assert len(roots) >= 2
        d = model.dof
        for xe in roots[:4]:
            L = np.asarray(mpoint.linearization(model, jnp.asarray(xe), p))
            B = L[d:, d:]
            if u0 == 0.0:
                assert np.max(np.abs(B)) == 0.0
                lam = np.sqrt(np.linalg.eigvals(L[d:, :d]).astype(complex))
                full = np.linalg.eigvals(L)
                pairs = np.concatenate([lam, -lam])
                gap = np.max(np.min(np.abs(full[:, None] - pairs[None, :]), axis=1))
                assert gap <= 1e-9 * max(1.0, np.max(np.abs(full)))
            else:
                assert np.max(np.abs(B)) > 1e-2 * np.max(np.abs(L[d:, :d]))
