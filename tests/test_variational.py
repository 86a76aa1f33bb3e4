"""§1 variational integrators and the thesis's schemes against exact formulas (not re-runs).

Oracles (ω² = k/m): (1.23) has the exact discrete solution x_n = x_1 sin(nϑ)/sin ϑ with
ϑ = 2 arcsin(ωh/2) when x_0 = 0, is stable iff 0 < ωh < 2 and conserves E_d exactly; forward Euler
multiplies the energy by exactly 1 + ω²h², RK4 by exactly 1 - (ωh)⁶/72 + (ωh)⁸/576; explicit Euler on
(1.39) multiplies ℓ = Y1·Y4 - Y2·Y3 by exactly 1 + h²(Y3² + Y4²).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hosejax.integrate import rules, variational
from hosejax.models.tube3.params import ParameterError
from hosejax.models.vi import circle, discrete, oscillator, schemes

OSC = oscillator.OscillatorParams()  # m = k = 1


def pendulum(q, qdot, args):
    """L = θ̇²/2 + w2 cos θ (w2 = g/ℓ, default 1): a nonlinear test system."""
    w2 = 1.0 if args is None else args
    return 0.5 * qdot**2 + w2 * jnp.cos(q)


# --- (1.23) and the oscillator -------------------------------------------------------------------


def test_scheme_1_23_is_the_exact_discrete_oscillation():
    h, n = 0.5, 1000
    x1 = schemes.euler_start(0.0, 1.0, h)
    assert x1 == 0.5  # the thesis's start: x_0 = 0, v_0 = 1
    x = np.asarray(schemes.oscillator_vi(0.0, x1, h, n, OSC))
    theta = 2 * np.arcsin(h / 2)
    assert abs(theta - 0.5053605103) < 1e-10
    assert abs(x1 / np.sin(theta) - 4 / np.sqrt(15)) < 1e-15
    exact = x1 * np.sin(np.arange(n + 1) * theta) / np.sin(theta)
    assert np.max(np.abs(x - exact)) < 1e-12
    kept = schemes.oscillator_vi(0.0, x1, h, n, OSC, save_every=10)
    np.testing.assert_array_equal(kept, x[::10])


def test_scheme_1_23_is_stable_iff_omega_h_below_2():
    n = 2000
    run = jax.jit(jax.vmap(lambda h: schemes.oscillator_vi(0.0, 0.5 * h, h, n, OSC)))
    stable_h = np.array([0.05, 0.5, 1.0, 1.9, 1.999])
    x = np.asarray(run(stable_h))
    # exact amplitude for x_0 = 0: x_1 / sin ϑ
    amp = 0.5 * stable_h / np.sin(2 * np.arcsin(stable_h / 2))
    assert np.all(np.max(np.abs(x), axis=1) <= amp * (1 + 1e-9))
    theta = 2 * np.arcsin(stable_h / 2)[:, None]
    exact = 0.5 * stable_h[:, None] * np.sin(np.arange(n + 1) * theta) / np.sin(theta)
    assert np.max(np.abs(x - exact) / amp[:, None]) < 1e-9
    # ωh = 2: the double root -1, exact linear growth x_n = (-1)^(n+1) n x_1
    x2 = np.asarray(run(np.array([2.0])))[0]
    k = np.arange(n + 1)
    np.testing.assert_array_equal(x2, (-1.0) ** (k + 1) * k * 1.0)
    # ωh > 2: |x_n| grows like ρ^n, ρ the root of r² - c r + 1 of largest modulus, c = 2 - ω²h²
    for h in (2.01, 2.5, 3.0):
        c = 2 - h * h
        rho = (abs(c) + np.sqrt(c * c - 4)) / 2
        xs = np.asarray(schemes.oscillator_vi(0.0, 0.5 * h, h, 100, OSC))
        rate = np.log(abs(xs[100]) / abs(xs[99]))
        assert abs(rate - np.log(rho)) < 1e-8


def test_discrete_energy_is_exactly_conserved_by_1_23():
    p = oscillator.OscillatorParams(m=2.0, k=3.0)
    h = 0.3
    x = np.asarray(schemes.oscillator_vi(0.3, 0.41, h, 100_000, p))
    e = np.asarray(schemes.discrete_energy(x[:-1], x[1:], h, p))
    assert np.max(np.abs(e / e[0] - 1)) < 1e-13


def test_forward_euler_multiplies_energy_by_1_plus_omega2_h2():
    p = oscillator.OscillatorParams(m=2.0, k=0.5)
    h = 0.3
    w2h2 = 0.5 / 2.0 * h * h
    y = np.asarray(schemes.explicit_euler(oscillator.field, jnp.array([0.3, -0.7]), h, 300, p))
    e = schemes.oscillator_energy(y[:, 0], y[:, 1], p)
    np.testing.assert_allclose(e[1:] / e[:-1], 1 + w2h2, rtol=1e-13)


def test_rk4_multiplies_energy_by_its_exact_factor():
    p = oscillator.OscillatorParams(m=2.0, k=0.5)
    h = 1.1
    wh = np.sqrt(0.5 / 2.0) * h
    y = np.asarray(schemes.rk4(oscillator.field, jnp.array([0.3, -0.7]), h, 300, p))
    e = schemes.oscillator_energy(y[:, 0], y[:, 1], p)
    np.testing.assert_allclose(e[1:] / e[:-1], 1 - wh**6 / 72 + wh**8 / 576, rtol=1e-13)


# --- the particle on the circle --------------------------------------------------------------------


def test_circle_fields_match_1_37_to_1_39_and_the_pendulum(rng):
    theta = rng.uniform(-np.pi, np.pi, 50)
    w = rng.normal(0, 2, 50)
    # on the circle with a tangent velocity
    Y = np.stack([np.cos(theta), np.sin(theta), -w * np.sin(theta), w * np.cos(theta)], axis=1)
    m, k = 1.7, 0.6
    lam = 0.5 * (m * w**2 - k)  # (1.38)
    f137 = np.stack(
        [Y[:, 2], Y[:, 3], -(2 * lam + k) * Y[:, 0] / m, -(2 * lam + k) * Y[:, 1] / m], 1
    )
    p0 = circle.CircleParams(m=m, k=k, L=0.0)
    np.testing.assert_allclose(schemes.circle_field(Y), f137, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(circle.field(Y, p0), f137, rtol=1e-13, atol=1e-13)
    # any L: the acceleration keeps the constraint (q·a = -|v|², from (1.31)) and its tangential part
    # is the pendulum (1.75), m θ'' = -kL sin θ
    pL = circle.CircleParams(m=m, k=k, L=1.3)
    a = np.asarray(circle.field(Y, pL))[:, 2:]
    np.testing.assert_allclose(np.sum(Y[:, :2] * a, 1), -(w**2), rtol=1e-12, atol=1e-12)
    tangent = np.stack([-np.sin(theta), np.cos(theta)], 1)
    np.testing.assert_allclose(
        m * np.sum(tangent * a, 1), -k * 1.3 * np.sin(theta), rtol=1e-12, atol=1e-12
    )
    np.testing.assert_allclose(
        circle.potential(Y[:, :2], pL), circle.polar_potential(theta, pL), rtol=1e-13
    )


def test_explicit_euler_on_1_39_inflates_angular_momentum_exactly():
    h = 0.5
    y = schemes.explicit_euler(schemes.circle_field, jnp.array([1.0, 0, 0, 1]), h, 20)
    ell = np.asarray(schemes.angular_momentum(y))
    v2 = np.asarray(y[:, 2] ** 2 + y[:, 3] ** 2)
    np.testing.assert_allclose(ell[1:12] / ell[:11], 1 + h * h * v2[:11], rtol=1e-13)
    r = np.asarray(jnp.hypot(y[:, 0], y[:, 1]))
    assert np.argmax(r > 2) == 6  # clearly off the circle after 6 steps
    assert r[13] > 1e299 and not np.isfinite(r[14])  # and gone (overflow) within 14


def _polar_reference(theta0, theta1, n, a):
    """(1.72) in plain Python floats, a = h²kL/m."""
    import math

    t = [theta0, theta1]
    for _ in range(n - 1):
        t.append(t[-1] + math.asin(math.sin(t[-1] - t[-2]) - a * math.sin(t[-1])))
    return np.array(t)


def test_general_stepper_with_thesis_circle_is_the_polar_scheme():
    p = circle.CircleParams(L=1.0)
    h, n = 0.5, 20_000
    th0, th1 = 0.0, 0.1
    polar = schemes.polar_vi(th0, th1, h, n, p)
    assert np.all(np.asarray(polar.status) == 0)
    np.testing.assert_allclose(
        polar.theta[:200], _polar_reference(th0, th1, 199, h * h), atol=1e-14
    )
    traj = variational.integrate_pair(
        discrete.thesis_circle(p),
        circle.polar_to_xy(th0),
        circle.polar_to_xy(th1),
        h,
        n,
        constraint=circle.constraint,
    )
    q = np.asarray(traj.q)
    assert np.max(np.abs(q - np.asarray(circle.polar_to_xy(polar.theta)))) < 1e-10
    assert np.max(np.abs(np.asarray(circle.constraint(q)))) <= 1e-12
    assert np.all(np.asarray(traj.status) == variational.CONVERGED)
    # the multiplier is (1.51)'s, rescaled: λ_thesis = -λ/h
    gradU = np.stack([q[:, 0] - 1.0, q[:, 1]], 1)
    dots = np.sum(q[2:] * q[1:-1], 1) + np.sum(q[:-2] * q[1:-1], 1)
    two_lam = -(dots - 2) / h**2 - np.sum(gradU[1:-1] * q[1:-1], 1)
    np.testing.assert_allclose(-np.asarray(traj.multipliers)[1:, 0] / h, two_lam / 2, atol=1e-12)


def test_constrained_starts_stay_on_the_circle():
    p = circle.CircleParams(L=1.0)
    h, w = 0.5, 0.3
    ld = discrete.thesis_circle(p)
    s = variational.start_step(ld, jnp.array([1.0, 0.0]), jnp.array([0.0, w]), h,
                               constraint=circle.constraint)  # fmt: skip
    # projection along the normal at q_0 = (1, 0): q_1 = (sqrt(1 - h²w²), h w)
    np.testing.assert_allclose(s.q1, [np.sqrt(1 - (h * w) ** 2), h * w], rtol=1e-15)
    assert s.status == 0
    leg = variational.start_step(ld, jnp.array([1.0, 0.0]), jnp.array([0.0, w]), h,
                                 constraint=circle.constraint, method="legendre")  # fmt: skip
    assert abs(float(circle.constraint(leg.q1)[0])) < 1e-15 and leg.status == 0


def test_general_stepper_with_thesis_oscillator_is_1_23():
    n, h = 20_000, 0.5
    traj = variational.integrate(discrete.thesis_oscillator(OSC), 0.0, 1.0, h, n)
    assert float(traj.q[1]) == 0.5 and traj.multipliers is None
    ref = schemes.oscillator_vi(0.0, 0.5, h, n, OSC)
    assert np.max(np.abs(np.asarray(traj.q) - np.asarray(ref))) < 1e-10
    assert np.all(np.asarray(traj.status) == 0) and np.max(traj.residual) < 1e-13
    kept = variational.integrate(discrete.thesis_oscillator(OSC), 0.0, 1.0, h, n, save_every=100)
    np.testing.assert_allclose(kept.q, np.asarray(traj.q)[::100], rtol=0, atol=1e-15)
    assert kept.status.shape == (200,) and int(kept.iterations.max()) == int(traj.iterations.max())


# --- order, long-time energy ---------------------------------------------------------------------


def _fitted_order(make_ld, q0, v0, exact_at_5, start="legendre"):
    ns = np.array([50, 100, 200, 400])
    hs = 5.0 / ns

    def one(h):
        return variational.integrate(make_ld, q0, v0, h, 400, start=start).q

    q = np.asarray(jax.vmap(one)(jnp.asarray(hs)))
    err = np.abs(q[np.arange(4), ns] - exact_at_5)
    return np.polyfit(np.log(hs), np.log(err), 1)[0]


@pytest.mark.parametrize("rule", [rules.midpoint, rules.trapezoid])
def test_midpoint_and_trapezoid_are_second_order(rule):
    x_exact, _ = oscillator.exact(5.0, 1.0, 0.5, OSC)
    osc = rule(lambda q, qd, a: oscillator.lagrangian(q, qd, OSC))
    assert abs(_fitted_order(osc, 1.0, 0.5, float(x_exact)) - 2) < 0.1
    sol = solve_ivp(
        lambda t, y: [y[1], -np.sin(y[0])], (0, 5), [1.0, 0.5], "DOP853", rtol=1e-12, atol=1e-12
    )
    assert abs(_fitted_order(rule(pendulum), 1.0, 0.5, sol.y[0, -1]) - 2) < 0.1


def test_thesis_lagrangian_is_first_order_but_its_recursion_second_order():
    # (1.21) is the left-rectangle rule: its starts x_1 = x_0 + h v_0 (euler) and
    # x_1 = x_0 + h v_0 - h²ω²x_0 (its Legendre transform) both have O(h²) local errors, so the
    # trajectory is first order (for x_0 != 0) ...
    x_exact, _ = oscillator.exact(5.0, 1.0, 0.5, OSC)
    ld = discrete.thesis_oscillator(OSC)
    assert abs(_fitted_order(ld, 1.0, 0.5, float(x_exact), start="euler") - 1) < 0.1
    assert abs(_fitted_order(ld, 1.0, 0.5, float(x_exact), start="legendre") - 1) < 0.1
    # ... but its recursion (1.23) is the trapezoid rule's (Störmer-Verlet): second order from a
    # second-order start, x_1 = x_0 + h v_0 - h²ω²x_0/2
    ns = np.array([50, 100, 200, 400])
    hs = 5.0 / ns
    q = np.asarray(
        jax.vmap(lambda h: schemes.oscillator_vi(1.0, 1.0 + 0.5 * h - 0.5 * h * h, h, 400, OSC))(
            jnp.asarray(hs)
        )
    )
    err = np.abs(q[np.arange(4), ns] - float(x_exact))
    assert abs(np.polyfit(np.log(hs), np.log(err), 1)[0] - 2) < 0.1


def test_energy_error_stays_bounded_over_a_million_steps():
    n, h = 1_000_000, 0.2
    traj = variational.integrate(rules.trapezoid(pendulum), 1.0, 0.5, h, n)
    assert np.all(np.asarray(traj.status) == 0)
    q = np.asarray(traj.q)
    # discrete momentum of the trapezoid rule, p_k = D2 L_d(q_{k-1}, q_k) = (q_k - q_{k-1})/h - h/2 sin q_k
    p = (q[1:] - q[:-1]) / h - 0.5 * h * np.sin(q[1:])
    e = 0.5 * p**2 - np.cos(q[1:])
    err = np.abs(e - (0.5 * 0.5**2 - np.cos(1.0)))
    tenth = len(err) // 10
    first, last = err[:tenth].max(), err[-tenth:].max()
    assert last <= 1.5 * first and first < 0.1  # O(h²)
    # the polar scheme of Fig 1.6 (L = 1, h = 0.5): energy and its rolling mean do not drift
    pc = circle.CircleParams(L=1.0)
    th = schemes.polar_vi(0.0, 0.3, 0.5, n, pc).theta
    ep = np.asarray(schemes.polar_energy(th[:-1], th[1:], 0.5, pc))
    dev = np.abs(ep - ep[0])
    assert dev[-tenth:].max() <= 1.5 * dev[:tenth].max()
    rm = np.asarray(schemes.rolling_mean(jnp.asarray(ep), 100))
    assert rm.shape == (n - 99,)
    assert np.ptp(rm[-tenth:]) <= 1.5 * np.ptp(rm[:tenth])


def test_rolling_mean_is_the_valid_window_mean(rng):
    e = rng.normal(size=1000)
    for w in (1, 7, 100):
        out = np.asarray(schemes.rolling_mean(jnp.asarray(e), w))
        ref = np.convolve(e, np.ones(w) / w, "valid")
        np.testing.assert_allclose(out, ref, rtol=1e-13, atol=1e-15)
    with pytest.raises(ValueError):
        schemes.rolling_mean(jnp.ones(5), 6)


# --- status codes --------------------------------------------------------------------------------


def test_polar_scheme_flags_undefined_and_folded_steps():
    pc = circle.CircleParams(L=1.0)
    bad = schemes.polar_vi(0.0, 0.5, 10.0, 6, pc)  # argument ~ sin(0.5) - 100 sin(0.5)
    np.testing.assert_array_equal(bad.status, [0, 1, 1, 1, 1, 1])
    assert np.all(np.isnan(bad.theta[2:])) and np.all(np.isfinite(bad.theta[:2]))
    free = circle.CircleParams(L=0.0)
    # a given step of 2 rad (> π/2): the next step can only come back folded, to π - 2
    fold = schemes.polar_vi(0.0, 2.0, 0.5, 6, free)
    np.testing.assert_array_equal(fold.status, [0, 2, 0, 0, 0, 0])
    np.testing.assert_allclose(fold.theta[2], np.pi, rtol=1e-15)
    # steps of exactly π/2 (|argument| = 1)
    edge = schemes.polar_vi(0.0, np.pi / 2, 0.5, 6, free)
    np.testing.assert_array_equal(edge.status, [0, 2, 2, 2, 2, 2])
    # kept every 3rd step: the worst status of each block
    np.testing.assert_array_equal(
        schemes.polar_vi(0.0, 2.0, 0.5, 6, free, save_every=3).status, [2, 0]
    )
    np.testing.assert_array_equal(
        schemes.polar_vi(0.0, 0.5, 10.0, 6, pc, save_every=2).status, [1, 1, 1]
    )
    # L = 0 is (1.73): uniform rotation
    np.testing.assert_allclose(schemes.polar_vi(0.0, 0.4, 0.5, 10, free).theta, 0.4 * np.arange(11))


def test_general_stepper_reports_failures_as_status():
    pc = circle.CircleParams(L=1.0)
    args = (discrete.thesis_circle(pc), jnp.array([1.0, 0.0]), jnp.array([0.0, 0.4]), 0.5, 20)
    ok = variational.integrate(*args, constraint=circle.constraint)
    assert np.all(np.asarray(ok.status) == variational.CONVERGED)
    few = variational.integrate(*args, constraint=circle.constraint, max_iterations=1)
    assert np.all(np.asarray(few.status) == variational.MAX_ITERATIONS)
    assert np.all(np.asarray(few.iterations) == 1)
    nan = variational.integrate(
        discrete.thesis_circle(pc), jnp.array([np.nan, 0.0]), jnp.array([0.0, 0.4]), 0.5, 5,
        constraint=circle.constraint,
    )  # fmt: skip
    assert np.all(np.asarray(nan.status) == variational.NONFINITE)
    assert nan.status.dtype == jnp.int8


# --- pytrees, vmap, jit ----------------------------------------------------------------------------


def test_vmap_over_initial_conditions_and_args_equals_single_calls(rng):
    ld = rules.midpoint(pendulum)
    q0 = rng.uniform(-2, 2, 5)
    v0 = rng.normal(0, 1, 5)
    w2 = rng.uniform(0.5, 2, 5)

    def run(q, v, a):
        return variational.integrate(ld, q, v, 0.1, 200, a, start="legendre")

    batch = jax.vmap(run)(jnp.asarray(q0), jnp.asarray(v0), jnp.asarray(w2))
    for i in range(5):
        single = run(float(q0[i]), float(v0[i]), float(w2[i]))
        np.testing.assert_allclose(batch.q[i], single.q, rtol=1e-13, atol=1e-13)
        np.testing.assert_array_equal(batch.status[i], single.status)


def test_pytree_positions():
    ld = rules.midpoint(
        lambda q, qd, a: (
            oscillator.lagrangian(q["a"], qd["a"], OSC)
            + oscillator.lagrangian(q["b"], qd["b"], oscillator.OscillatorParams(k=4.0))
        )
    )
    q0 = {"a": 0.3, "b": jnp.array([0.1, -0.2])}
    v0 = {"a": 0.0, "b": jnp.array([1.0, 0.5])}
    traj = variational.integrate(ld, q0, v0, 0.05, 100, start="legendre")
    assert traj.q["a"].shape == (101,) and traj.q["b"].shape == (101, 2)
    single = variational.integrate(
        rules.midpoint(lambda q, qd, a: oscillator.lagrangian(q, qd, OSC)),
        0.3, 0.0, 0.05, 100, start="legendre",
    )  # fmt: skip
    np.testing.assert_allclose(traj.q["a"], single.q, rtol=1e-13, atol=1e-15)
    stiff = rules.midpoint(
        lambda q, qd, a: oscillator.lagrangian(q, qd, oscillator.OscillatorParams(k=4.0))
    )
    for i in range(2):
        one = variational.integrate(stiff, q0["b"][i], v0["b"][i], 0.05, 100, start="legendre")
        np.testing.assert_allclose(traj.q["b"][:, i], one.q, rtol=1e-13, atol=1e-15)


def test_new_parameter_values_do_not_recompile():
    traces = []

    class Counting(eqx.Module):
        p: oscillator.OscillatorParams

        def __call__(self, q0, q1, h, args):
            traces.append(1)
            return h * oscillator.lagrangian(q0, (q1 - q0) / h, self.p)

    variational.integrate(Counting(OSC), 0.0, 1.0, 0.5, 50)
    n = len(traces)
    for m, k, h in [(2.0, 3.0, 0.1), (0.5, 1.0, 0.7), (1.0, 9.0, 0.01)]:
        variational.integrate(Counting(oscillator.OscillatorParams(m=m, k=k)), 0.3, 1.0, h, 50)
    assert len(traces) == n

    polar_traces = []

    def force(theta, p):
        polar_traces.append(1)
        return circle.polar_force(theta, p)

    schemes.polar_vi(0.0, 0.1, 0.5, 30, circle.CircleParams(L=1.0), force=force)
    n = len(polar_traces)
    for L, h in [(2.0, 0.1), (0.3, 0.2), (-1.0, 1.5)]:
        schemes.polar_vi(0.3, 0.1, h, 30, circle.CircleParams(L=L, m=2.0), force=force)
    assert len(polar_traces) == n

    @jax.jit
    @eqx.debug.assert_max_traces(max_traces=1)
    def osc(p, h):
        return schemes.oscillator_vi(0.0, h, h, 30, p), schemes.rk4(oscillator.field,
                                                                     jnp.array([0.0, 1.0]), h, 30, p)  # fmt: skip

    for m in (1.0, 2.0, 3.0):
        osc(oscillator.OscillatorParams(m=m), 0.1 * m)


def test_parameters_are_validated_at_construction():
    for bad in ({"m": 0.0}, {"m": -1.0}, {"k": np.nan}, {"k": -2.0}, {"m": "heavy"}):
        with pytest.raises(ParameterError):
            oscillator.OscillatorParams(**bad)
    for bad in ({"m": 0.0}, {"k": -1.0}, {"L": np.inf}):
        with pytest.raises(ParameterError):
            circle.CircleParams(**bad)
    circle.CircleParams(k=0.0, L=-3.0)  # a free particle, any centre
    # tracers are not checked: vmap over parameters works
    ks = jnp.array([1.0, 4.0])
    w = jax.vmap(lambda k: oscillator.omega(oscillator.OscillatorParams(k=k)))(ks)
    np.testing.assert_allclose(w, [1.0, 2.0])
    with pytest.raises(ValueError):
        variational.integrate(discrete.thesis_oscillator(OSC), 0.0, 1.0, 0.5, 10, save_every=3)
    with pytest.raises(ValueError):
        variational.integrate(rules.midpoint(pendulum), 0.0, 1.0, 0.5, 10, start="nope")
