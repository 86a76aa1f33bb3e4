"""The lean batched Runge-Kutta 5(4) (`hosejax.integrate.batched_rk`): the order of its tableaux, agreement
with diffrax's Dopri5/Tsit5 and with scipy on (3.38), the same statuses as the diffrax path, lanes that
refill give the same numbers, and one compile for any parameter values."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as ref
from scipy.integrate import solve_ivp

from hosejax.integrate import batched_rk as brk
from hosejax.integrate import trajectories as tr
from hosejax.models.tube3 import equations as tube3
from hosejax.models.tube3 import trajectories as tube3_trajectories
from hosejax.models.tube3.params import Tube3Params


def _oscillator(t, y, w):
    """y'' = -w^2 y as a first-order system: exact solution cos(w t), -w sin(w t) from (1, 0)."""
    return jnp.stack([y[1], -(w**2) * y[0]])


@pytest.mark.parametrize("tab", [brk.DOPRI5, brk.TSIT5], ids=lambda t: t.name)
def test_fixed_step_order_five_on_a_linear_ode(tab):
    w, t1 = 2.0, 3.0
    exact = np.array([np.cos(w * t1), -w * np.sin(w * t1)])
    solve = jax.jit(
        lambda n: brk.fixed_step_solve(_oscillator, tab, 0.0, t1, n, jnp.array([1.0, 0.0]), w),
        static_argnums=0,
    )
    errs = [np.max(np.abs(np.asarray(solve(n)) - exact)) for n in (64, 128, 256)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    # order 5, approached from above (Tsit5's leading error term takes longer to dominate)
    assert np.all(orders > 4.7) and 4.7 < orders[-1] < 5.3, orders


def test_tableaux_are_consistent():
    # row sums of a equal the nodes c; b and b-hat each sum to 1 (so the error weights sum to 0)
    for tab in (brk.DOPRI5, brk.TSIT5):
        for row, c in zip(tab.a, tab.c, strict=True):
            assert sum(row) == pytest.approx(c, abs=1e-14)
        assert sum(tab.b) == pytest.approx(1.0, abs=1e-14)
        assert sum(tab.b_err) == pytest.approx(0.0, abs=1e-14)
        assert tab.a[-1] == tab.b[:-1]  # first same as last


def test_groups_field_is_the_vector_field_of_338():
    rng = np.random.default_rng(2)
    p = Tube3Params(u0=0.7, xi=2.5, rho=8.0)
    g = tube3_trajectories.groups(p)
    for x, v in rng.uniform(-5, 5, (20, 2)):
        y = jnp.array([x, v])
        a = np.asarray(tube3.vector_field(0.0, y, p))
        b = np.asarray(tube3_trajectories.groups_field(0.0, y, g))
        np.testing.assert_allclose(b, a, rtol=1e-13, atol=1e-13)
        s = float(tube3_trajectories.TUBE3.singular(y[:1], p))
        assert float(tube3_trajectories.groups_singular(y[:1], g)) == pytest.approx(s, rel=1e-14)


# initial conditions on both sides of the saddle: most run to t1, x'0 = -25 runs into the singular point
X0 = np.array([0.0, 0.0, 1.5, -0.5, 2.0, 0.3, 0.0, 4.0])
V0 = np.array([3.0, -12.0, 0.0, 4.0, -1.0, 0.3, -25.0, 2.0])
U0 = np.array([0.5, 0.5, 0.5, 0.2, 1.0, 0.05, 0.5, 0.8])


def _ensemble(settings):
    def one(u, x, v):
        return tube3_trajectories.solve(x, v, dataclasses.replace(Tube3Params(), u0=u), settings)

    return jax.tree.map(np.asarray, jax.jit(jax.vmap(one))(U0, X0, V0))


@pytest.mark.parametrize("solver", ["Dopri5", "Tsit5"])
def test_agrees_with_diffrax_step_for_step(solver):
    ts = tuple(np.linspace(0.0, 2.0, 21))
    settings = tr.Settings(0.0, 2.0, ts, rtol=1e-8, atol=1e-8, solver=solver)
    assert settings.uses_lean
    lean = _ensemble(settings)
    ref_ = _ensemble(dataclasses.replace(settings, lean=False))
    np.testing.assert_array_equal(lean["status"], ref_["status"])
    assert tr.SINGULAR in lean["status"] and tr.OK in lean["status"]
    np.testing.assert_array_equal(np.isnan(lean["x"]), np.isnan(ref_["x"]))
    np.testing.assert_array_equal(lean["settled_branch"], ref_["settled_branch"])
    # the same steps, so the same numbers up to rounding (far below the tolerance)
    scale = np.maximum(1.0, np.nanmax(np.abs(ref_["x"]), axis=1, keepdims=True))
    np.testing.assert_allclose(lean["x"], ref_["x"], atol=1e-3 * settings.atol, rtol=0)
    assert np.nanmax(np.abs(lean["x"] - ref_["x"]) / scale) < 1e-3 * settings.rtol
    np.testing.assert_allclose(lean["t_end"], ref_["t_end"], rtol=1e-9)  # blow-ups amplify rounding


@pytest.mark.parametrize("solver", ["Dopri5", "Tsit5"])
def test_agrees_with_scipy_dop853(solver):
    ts = np.linspace(0.0, 2.0, 41)
    rtol = 1e-9
    settings = tr.Settings(0.0, 2.0, tuple(ts), rtol=rtol, atol=rtol, solver=solver)
    out = _ensemble(settings)
    for i in np.flatnonzero(out["status"] == tr.OK)[:4]:
        pv = dict(ref.THESIS, u0=float(U0[i]))
        sol = solve_ivp(
            ref.first_order_field(pv),
            (0.0, 2.0),
            [X0[i], V0[i]],
            method="DOP853",
            rtol=1e-12,
            atol=1e-12,
            t_eval=ts,
        )
        scale = max(1.0, np.abs(sol.y[0]).max())
        # a global error of a few hundred local tolerances over 2 time units
        np.testing.assert_allclose(out["x"][i], sol.y[0], atol=1e3 * rtol * scale, rtol=0)


def test_statuses_match_the_diffrax_path():
    p = Tube3Params()
    ts = tuple(np.linspace(0.0, 2.0, 21))
    cases = [
        (-25.0, {}),  # into the singular point, caught by the speed bound on the way in
        (-25.0, {"diverge_xdot": 1e300, "max_steps": 400_000}),  # caught by A + 1 + beta Z x -> 0
        (-25.0, {"diverge": 5.0}),  # |x| over the bound first: diverged
        (30.0, {"diverge_xdot": 20.0}),  # over the speed bound moving away from x_s: diverged
        (3.0, {"max_steps": 5}),  # step limit
        (3.0, {}),  # ok
    ]
    expected = [tr.SINGULAR, tr.SINGULAR, tr.DIVERGED, tr.DIVERGED, tr.STEP_LIMIT, tr.OK]
    for (v0, kw), want in zip(cases, expected, strict=True):
        outs = []
        for lean in (True, False):
            settings = tr.Settings(0.0, 2.0, ts, solver="Dopri5", lean=lean, **kw)
            outs.append(
                jax.tree.map(
                    np.asarray,
                    jax.jit(lambda s=settings, v0=v0: tube3_trajectories.solve(0.0, v0, p, s))(),
                )
            )
        lean_out, diffrax_out = outs
        assert lean_out["status"] == diffrax_out["status"] == want, (v0, kw)
        np.testing.assert_array_equal(np.isnan(lean_out["x"]), np.isnan(diffrax_out["x"]))
        assert lean_out["t_end"] == pytest.approx(float(diffrax_out["t_end"]), rel=1e-9)


def _batch_inputs(n, seed=3):
    rng = np.random.default_rng(seed)
    p = dataclasses.replace(
        Tube3Params(),
        u0=jnp.asarray(rng.uniform(0.3, 1.0, n)),
        xi=jnp.asarray(rng.uniform(0.5, 5, n)),
    ).broadcast()
    y0 = jnp.stack([rng.uniform(-1.5, 9.0, n), rng.uniform(-4.0, 4.0, n)], axis=1)
    return y0, jax.vmap(tube3_trajectories.groups)(p)


def _stop(settings):
    singular, diverged = tr._stop_conditions(
        tube3_trajectories.TUBE3, settings, tube3_trajectories.groups_singular
    )
    return lambda t, y, a: jnp.where(singular(y, a), 0, jnp.where(diverged(y), 1, -1))


def test_refilled_lanes_give_the_same_numbers():
    settings = tr.Settings(0.0, 5.0, tuple(np.linspace(0.0, 5.0, 26)), rtol=1e-6, atol=1e-6)
    y0, g = _batch_inputs(40)
    active = jnp.arange(40) % 7 != 3
    outs = {}
    for lanes in (40, 6):
        opts = brk.Options(0.0, 5.0, settings.saveat, 1e-6, 1e-6, lanes=lanes)
        outs[lanes] = jax.tree.map(
            np.asarray,
            jax.jit(
                lambda y, a, o=opts: brk.solve_batch(
                    tube3_trajectories.groups_field, _stop(settings), y, a, o, active
                )
            )(y0, g),
        )
    full, few = outs[40], outs[6]
    for k in ("ys", "t_end", "y_end", "result", "event", "n_steps"):
        np.testing.assert_array_equal(
            few[k], full[k], err_msg=k
        )  # each lane's arithmetic is its own
    assert few["iterations"] > full["iterations"]  # 6 lanes took turns
    off = ~np.asarray(active)
    assert np.all(full["result"][off] == -1) and np.all(np.isnan(full["ys"][off]))
    assert np.all(full["result"][~off] >= 0)
    assert {brk.OK, brk.EVENT} <= set(full["result"][~off].tolist())
    # every trajectory's steps: as many iterations as the longest one when each has its own lane
    assert full["iterations"] == full["n_steps"].max()


def test_one_compile_for_any_parameter_values():
    settings = tr.Settings(0.0, 1.0, tuple(np.linspace(0.0, 1.0, 6)), rtol=1e-6, atol=1e-6)

    @jax.jit
    def kernel(u0, x0, v0):
        return jax.vmap(
            lambda u, x, v: tube3_trajectories.solve(
                x, v, dataclasses.replace(Tube3Params(), u0=u), settings
            )
        )(u0, x0, v0)

    for seed in range(3):
        rng = np.random.default_rng(seed)
        u0, x0, v0 = (jnp.asarray(rng.uniform(a, b, 5)) for a, b in ((0.2, 1), (-1, 2), (-2, 2)))
        out = kernel(u0, x0, v0)
        assert np.all(np.asarray(out["status"]) == tr.OK)
    assert kernel._cache_size() == 1


def test_nested_vmap_and_single_solves_agree():
    # the batching rule sees the inner batch; an outer vmap batches that again
    settings = tr.Settings(0.0, 1.0, tuple(np.linspace(0.0, 1.0, 5)), rtol=1e-6, atol=1e-6)
    u0, x0 = jnp.array([0.3, 0.6, 0.9]), jnp.array([0.0, 1.0])

    def one(u, x):
        return tube3_trajectories.solve(x, 0.5, dataclasses.replace(Tube3Params(), u0=u), settings)

    nested = jax.jit(jax.vmap(lambda u: jax.vmap(lambda x: one(u, x))(x0)))(u0)
    single = jax.jit(one)
    for i, u in enumerate(u0):
        for j, x in enumerate(x0):
            np.testing.assert_allclose(nested["x"][i, j], single(u, x)["x"], rtol=1e-12, atol=1e-12)
            assert nested["status"][i, j] == single(u, x)["status"]
