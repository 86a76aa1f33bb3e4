"""Trajectory ensembles of (3.38): against scipy's DOP853, status codes, settled branches, HDF5, resume."""

import h5py
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as ref
from scipy.integrate import solve_ivp

from hosejax.integrate import trajectories as tr
from hosejax.models.tube3 import equations as tube3
from hosejax.models.tube3 import trajectories as tube3_trajectories
from hosejax.models.tube3.params import Tube3Params
from hosejax.sweep.config import ConfigError, parse_config
from hosejax.sweep.runner import run_sweep

CASES = [
    (dict(ref.THESIS), 0.0, 3.0),
    (dict(ref.THESIS), 0.0, -12.0),
    (dict(ref.THESIS), 1.5, 0.0),
    (dict(ref.THESIS, u0=0.2, xi=2.0), -0.5, 4.0),
    (dict(ref.THESIS, u0=1.0, rho=5.0, alpha=3.0), 2.0, -1.0),
    (dict(ref.THESIS, u0=0.05), 0.3, 0.3),
]


@pytest.mark.parametrize("pv,x0,v0", CASES)
def test_trajectories_match_scipy_dop853(pv, x0, v0):
    ts = np.linspace(0.0, 2.0, 41)
    settings = tr.Settings(0.0, 2.0, tuple(ts), rtol=1e-11, atol=1e-11, max_steps=200_000)
    out = jax.jit(lambda: tube3_trajectories.solve(x0, v0, Tube3Params(**pv), settings))()
    assert int(out["status"]) == tr.OK
    sol = solve_ivp(
        ref.first_order_field(pv),
        (0.0, 2.0),
        [x0, v0],
        method="DOP853",
        rtol=1e-10,
        atol=1e-12,
        t_eval=ts,
    )
    assert sol.success
    scale = max(1.0, np.abs(sol.y[0]).max())
    np.testing.assert_allclose(out["x"], sol.y[0], atol=1e-7 * scale, rtol=0)
    np.testing.assert_allclose(
        out["xdot"], sol.y[1], atol=1e-6 * max(1.0, np.abs(sol.y[1]).max()), rtol=0
    )


def test_settled_branches_are_stable_equilibria():
    pv = dict(ref.THESIS)
    p = Tube3Params(**pv)
    settings = tr.Settings(0.0, 12.0, tuple(np.linspace(0, 12, 13)), rtol=1e-9, atol=1e-9)
    rng = np.random.default_rng(5)
    x0 = rng.uniform(-6.0, 12.0, 64)
    v0 = rng.uniform(-8.0, 8.0, 64)
    out = jax.jit(jax.vmap(lambda a, b: tube3_trajectories.solve(a, b, p, settings)))(x0, v0)
    an = tube3.analyze(p)
    settled = np.asarray(out["settled_branch"])
    status = np.asarray(out["status"])
    assert (settled >= 0).sum() > 40
    for b in np.unique(settled[settled >= 0]):
        assert int(an.stable[b]) == 1  # only stable equilibria attract generic initial conditions
        x_end = np.asarray(out["x"])[settled == b, -1]
        np.testing.assert_allclose(x_end, float(an.x[b]), atol=1e-3 * max(1, abs(float(an.x[b]))))
    # everything else either did not settle by t1 or left the basin: never a settled saddle
    assert set(np.unique(status)) <= {tr.OK, tr.DIVERGED, tr.SINGULAR}


def test_status_codes_singular_diverged_and_step_limit():
    p = Tube3Params()
    ts = tuple(np.linspace(0.0, 2.0, 21))

    def run(v0, **kw):
        settings = tr.Settings(0.0, 2.0, ts, **kw)
        return jax.tree.map(
            np.asarray, jax.jit(lambda: tube3_trajectories.solve(0.0, v0, p, settings))()
        )

    # x'0 = -25 runs past the saddle at -8.09 into the singular point x_s = -(A+1)/(beta Z) = -69.7:
    # caught by the velocity bound on the way in, or (with no such bound) by A + 1 + beta Z x -> 0
    A, bZ = 1 / 22, 3 * 0.005
    x_s = -(A + 1) / bZ
    for kw in ({}, {"diverge_xdot": 1e300, "max_steps": 400_000}):
        singular = run(-25.0, **kw)
        assert singular["status"] == tr.SINGULAR and singular["settled_branch"] == -1
        last = singular["x"][np.isfinite(singular["x"])]
        assert np.all(np.isnan(singular["x"][len(last) :]))
        assert 0 < singular["t_end"] < 2.0 and last.min() > x_s
    diverged = run(-25.0, diverge=5.0)  # |x| beyond the bound first
    assert diverged["status"] == tr.DIVERGED and np.nanmin(diverged["x"]) > -5.0 - 1.0
    away = run(30.0, diverge_xdot=20.0)  # over the speed bound moving away from x_s: diverged
    assert away["status"] == tr.DIVERGED
    limited = run(3.0, max_steps=5)
    assert limited["status"] == tr.STEP_LIMIT
    fine = run(3.0)
    assert fine["status"] == tr.OK and fine["t_end"] == 2.0


FIG31 = """\
name: t31
model: tube3
params: {{u0: 0.5}}
grid:
  xi: {{values: [1.0, 2.0]}}
compute: [equilibria, stability, trajectories]
trajectories:
  t1: 3.0
  saveat: {{num: 31}}
  x0: {{values: [0.0, 1.0]}}
  xdot0: {{start: 10.0, stop: -25.0, num: 8}}
  rtol: 1e-9
  atol: 1e-9
  chunk: 5
output: {out}
"""


def test_hdf5_layout_and_values_match_direct_calls(tmp_path):
    import xarray as xr

    cfg = parse_config(FIG31.format(out=tmp_path / "t.h5"))
    summary = run_sweep(cfg)
    assert summary.status == "complete" and summary.computed_tasks >= 4
    ds = xr.open_dataset(tmp_path / "t.h5", engine="h5netcdf")
    try:
        assert ds["traj_x"].dims == ("xi", "ic", "time")
        assert ds["traj_status"].dims == ("xi", "ic") and ds["traj_status"].dtype == np.int8
        assert ds.sizes["ic"] == 16 and ds.sizes["time"] == 31
        np.testing.assert_array_equal(ds["x0"].values, np.repeat([0.0, 1.0], 8))
        np.testing.assert_allclose(ds["xdot0"].values[:8], np.linspace(10, -25, 8))
        settings = tr.Settings.from_spec(cfg.trajectories)
        picks = [(j, i) for j in (0, 1) for i in (0, 5, 11, 15)]
        xi = jnp.array([[1.0, 2.0][j] for j, _ in picks])
        x0 = jnp.array([ds["x0"].values[i] for _, i in picks])
        v0 = jnp.array([ds["xdot0"].values[i] for _, i in picks])
        direct = jax.jit(
            jax.vmap(
                lambda a, b, c: tube3_trajectories.solve(b, c, Tube3Params(u0=0.5, xi=a), settings)
            )
        )(xi, x0, v0)
        for n, (j, i) in enumerate(picks):
            np.testing.assert_allclose(
                ds["traj_x"].values[j, i], direct["x"][n], rtol=1e-9, atol=1e-9, equal_nan=True
            )
            assert int(ds["traj_status"].values[j, i]) == int(direct["status"][n])
            assert int(ds["traj_settled_branch"].values[j, i]) == int(direct["settled_branch"][n])
    finally:
        ds.close()


def test_resume_recomputes_exactly_the_missing_trajectory_chunks(tmp_path):
    cfg = parse_config(FIG31.format(out=tmp_path / "t.h5"))
    run_sweep(cfg)
    with h5py.File(tmp_path / "t.h5", "r") as f:
        before = {k: f[k][...] for k in f if isinstance(f[k], h5py.Dataset)}
        done = f["_hosejax"]["task_done"][...]
    # pretend the run died: forget two trajectory chunks and scribble over their data
    with h5py.File(tmp_path / "t.h5", "r+") as f:
        book = f["_hosejax"]["task_done"]
        lost = [len(done) - 1, len(done) - 3]
        for k in lost:
            book[k] = 0
        f["traj_x"][...] = -1.0
        f.attrs["status"] = "incomplete"
    summary = run_sweep(cfg, resume=True)
    assert summary.computed_tasks == len(lost)
    with h5py.File(tmp_path / "t.h5", "r") as f:
        after_x = f["traj_x"][...]
    # the chunks that were recomputed are back, value for value; the rest keep what was written
    assert np.isin(-1.0, after_x)  # kept chunks were not recomputed
    per_task = cfg.trajectories.chunk
    flat_before = before["traj_x"].reshape(-1, before["traj_x"].shape[-1])
    flat_after = after_x.reshape(-1, after_x.shape[-1])
    n_groups_before = len(done) - len(range(0, 32, per_task))
    for k in lost:
        j = k - n_groups_before
        rows = slice(j * per_task, min(32, (j + 1) * per_task))
        np.testing.assert_array_equal(flat_after[rows], flat_before[rows])


@pytest.mark.parametrize(
    "change,needle",
    [
        ("  t1: 3.0", "missing key 't1'"),
        ("  rtol: 1e-9", "  rtol: -1"),
        ("  rtol: 1e-9", "  solver: Magic9"),
        ("  rtol: 1e-9", "  solver: Euler"),
        ("  rtol: 1e-9", "  tolerance: 1"),
    ],
)
def test_bad_trajectory_blocks(tmp_path, change, needle):
    text = FIG31.format(out=tmp_path / "t.h5")
    if needle.startswith("missing"):
        text = text.replace(change + "\n", "")
        match = needle
    else:
        text = text.replace(change, needle)
        match = {
            "  rtol: -1": "trajectories.rtol: expected a number > 0",
            "  solver: Magic9": "trajectories.solver: unknown solver 'Magic9'",
            "  solver: Euler": "Euler has no error estimate: give a fixed step dt0",
            "  tolerance: 1": "trajectories.tolerance: unknown key",
        }[needle]
    with pytest.raises(ConfigError, match=match):
        parse_config(text)
    with pytest.raises(ConfigError, match="needs trajectories in compute"):
        parse_config(
            FIG31.format(out="x.h5").replace(
                "[equilibria, stability, trajectories]", "[equilibria]"
            )
        )


def test_fixed_step_solver_converges_at_its_order(tmp_path):
    # a config may name a fixed-step solver with dt0; explicit Euler is first order
    text = FIG31.format(out=tmp_path / "f.h5").replace(
        "  rtol: 1e-9", "  solver: Euler\n  dt0: 0.001"
    )
    assert run_sweep(parse_config(text)).status == "complete"
    p = Tube3Params()
    exact = jax.jit(
        lambda: tube3_trajectories.solve(
            0.0, 3.0, p, tr.Settings(0.0, 1.0, (1.0,), rtol=1e-12, atol=1e-12)
        )
    )()
    errors = []
    for dt in (2e-3, 1e-3):
        settings = tr.Settings(
            0.0, 1.0, (1.0,), solver="Euler", dt0=dt, adaptive=False, max_steps=10_000
        )
        out = jax.jit(lambda s=settings: tube3_trajectories.solve(0.0, 3.0, p, s))()
        errors.append(abs(float(out["x"][-1]) - float(exact["x"][-1])))
    slope = np.log(errors[0] / errors[1]) / np.log(2.0)
    assert 0.9 < slope < 1.1
