"""Bifurcation events along one axis against exact formulas, scipy root finding and invariants."""

import jax
import numpy as np
import pytest
import reference as ref
from scipy.optimize import brentq

from hosejax.models.tube3 import equations as tube3
from hosejax.models.tube3.events import scan
from hosejax.models.tube3.params import ParameterError, Tube3Params
from hosejax.numerics.polynomial import REAL

THESIS = dict(ref.THESIS)
analyze_batch = jax.jit(jax.vmap(tube3.analyze))


def _groups(p):
    Z = p["h"] ** 2 / p["F1"]
    V0 = p["u0"] * p["T"] / p["h"]
    P = p["xi"] * p["T"] ** 2 / (p["rho"] * p["h"] ** 2 * p["F1"])
    M0 = p["mu0"] * p["beta"] * p["T"] ** 2 / (p["rho"] * p["F1"])
    return Z, V0, P, 0.5 * V0**2 * p["beta"] * Z, M0


def _thesis_fold_condition(u0, sign):
    """p(x_ext) of (3.48) with x_ext from (3.47), written as printed in the thesis."""
    p = dict(THESIS, u0=u0)
    Z, V0, P, Zt, M0 = _groups(p)
    bZ = p["beta"] * Z
    root = np.sqrt(-2 * Zt * ((P - V0**2) * (3 * bZ + 10) + Zt * (3 * bZ - 22)))
    x = (-8 * Zt + sign * root) / (Zt * (3 * bZ + 10))
    return Zt * (0.75 * bZ + 2.5) * x**3 + 6 * Zt * x**2 + 1.5 * (P - V0**2 + Zt) * x + (
        P + Zt - M0 - 3 * V0**2
    ), x


@pytest.fixture(scope="module")
def u0_events():
    return scan(Tube3Params(), "u0", 0.01, 2.0)


def test_u0_scan_finds_the_thesis_events(u0_events):
    kinds = [(e.type, e.kind, e.branch) for e in u0_events]
    assert kinds == [
        ("stability_change", "real", 0),
        ("stability_change", "real", 1),
        ("fold", "saddle_node", (2, 3)),
    ]
    values = [e.value for e in u0_events]
    assert values == sorted(values)


def test_fold_matches_the_analytic_route_347_348(u0_events):
    fold = [e for e in u0_events if e.type == "fold"][0]
    assert abs(fold.value - 0.3008947074) < 1e-10  # NOTES.md
    # (3.48) with x_min from (3.47): find the sign of the square root that has a zero crossing
    for sign in (+1, -1):
        g = lambda u, s=sign: _thesis_fold_condition(u, s)[0]  # noqa: E731
        lo, hi = 0.28, 0.32
        if np.sign(g(lo)) != np.sign(g(hi)):
            u_star = brentq(g, lo, hi, xtol=1e-15, rtol=1e-15)
            assert abs(fold.value - u_star) < 1e-10
            assert abs(fold.x - _thesis_fold_condition(u_star, sign)[1]) < 1e-6
            break
    else:
        pytest.fail("(3.48) has no sign change near the fold")


def test_transcritical_threshold_of_x0_equals_the_exact_formula(u0_events):
    # x = 0 changes stability where the constant term of (3.45) vanishes:
    # P + Z~ - M0 - 3 V0^2 = 0  <=>  V0^2 (3 - beta Z / 2) = P - M0
    Z, _, P, _, M0 = _groups(THESIS)
    u_star = THESIS["h"] / THESIS["T"] * np.sqrt((P - M0) / (3 - THESIS["beta"] * Z / 2))
    assert abs(u_star - 0.1213828827) < 1e-10  # NOTES.md
    zero, crossing = [e for e in u0_events if e.type == "stability_change"]
    assert zero.branch == 0 and zero.x == 0 and zero.stable_after is False
    assert crossing.branch == 1 and abs(crossing.x) < 1e-9 and crossing.stable_after is True
    for e in (zero, crossing):
        assert abs(e.value - u_star) < 1e-12


def test_xi_threshold_at_u0_one():
    events = scan(Tube3Params(u0=1.0), "xi", 0.01, 150.0)
    Z, V0, _, Zt, M0 = _groups(dict(THESIS, u0=1.0))
    xi_star = (
        THESIS["rho"] * THESIS["h"] ** 2 * THESIS["F1"] / THESIS["T"] ** 2 * (3 * V0**2 + M0 - Zt)
    )
    assert abs(xi_star - 65.865) < 1e-10  # NOTES.md
    zero = [e for e in events if e.type == "stability_change" and e.branch == 0]
    assert len(zero) == 1 and zero[0].stable_after is True
    assert abs(zero[0].value - xi_star) < 1e-10 * xi_star


def test_alpha_changes_no_stability_in_the_thesis_range():
    # Fig 3.4: no line crosses Re r = 0 for alpha in [0.01, 100] at u0 = 1
    assert scan(Tube3Params(u0=1.0), "alpha", 0.01, 100.0) == []


def _branch_root(pv, x_near):
    roots = np.roots(ref.cubic(**pv))
    roots = roots[np.abs(roots.imag) < 1e-12].real
    return roots[np.argmin(np.abs(roots - x_near))]


def test_hopf_point_matches_scipy_on_the_symbolic_c1():
    base = dict(THESIS, beta=30.0, h=0.3)
    events = scan(Tube3Params(**base), "u0", 0.01, 3.0)
    hopf = [e for e in events if e.kind == "hopf"]
    assert len(hopf) == 1
    e = hopf[0]

    def c1(u0):  # dF/dx' at the followed equilibrium, from sympy; roots from numpy
        pv = dict(base, u0=u0)
        return ref.char_coeffs(_branch_root(pv, e.x), **pv)[1]

    u_star = brentq(c1, e.value - 1e-3, e.value + 1e-3, xtol=1e-15)
    assert abs(e.value - u_star) < 1e-10
    c2, _, c0 = ref.char_coeffs(e.x, **dict(base, u0=u_star))
    assert c0 * c2 > 0  # a complex pair on the imaginary axis, not a zero root


def test_singular_point_matches_the_closed_form():
    # the coefficient A + 1 + beta Z x0 of x'' vanishes on a branch: alpha = -(1 + beta Z x0) rho F1
    base = dict(THESIS, beta=100.0, h=0.3, u0=2.0)
    events = scan(Tube3Params(**base), "alpha", 0.01, 100.0)
    sing = [e for e in events if e.kind == "singular"]
    assert len(sing) == 1
    Z = base["h"] ** 2 / base["F1"]
    x0 = _branch_root(base, sing[0].x)  # alpha does not move equilibria
    alpha_star = -(1 + base["beta"] * Z * x0) * base["rho"] * base["F1"]
    assert abs(sing[0].value - alpha_star) < 1e-10 * alpha_star


def test_events_do_not_depend_on_the_sampling():
    p = Tube3Params(beta=100.0, h=0.3)
    coarse = scan(p, "mu0", -20.0, 20.0, num=301)
    fine = scan(p, "mu0", -20.0, 20.0, num=4001)
    assert [(e.type, e.kind, e.branch) for e in coarse] == [
        (e.type, e.kind, e.branch) for e in fine
    ]
    for a, b in zip(coarse, fine, strict=True):
        assert abs(a.value - b.value) < 1e-10 * max(1.0, abs(a.value))


def test_a_fold_is_not_also_a_stability_change(u0_events):
    fold = [e for e in u0_events if e.type == "fold"][0]
    assert not [e for e in u0_events if e.type != "fold" and abs(e.value - fold.value) < 1e-6]


def _stability_pattern(base, axis, values):
    pts = {k: np.full(len(values), v) for k, v in base.items()}
    pts[axis] = values
    an = jax.tree.map(np.asarray, analyze_batch(Tube3Params(**pts)))
    return an


def _branch_flag(an, i, event):
    """Stability flag at sample i of the branch an event is about (followed by its x)."""
    if event.branch == 0:
        return an.stable[i, 0]
    real = an.kind[i, 1:] == REAL
    b = 1 + np.argmin(np.where(real, np.abs(an.x[i, 1:] - event.x), np.inf))
    return an.stable[i, b]


@pytest.mark.parametrize("seed", range(6))
def test_every_event_is_a_real_change_and_every_change_has_an_event(seed):
    # invariant check on random parameters: just below/above each event the branch's stability or the
    # number of real equilibria differs; between events, neither changes on a fine grid.
    rng = np.random.default_rng(seed)
    base = {k: float(v) for k, v in ref.random_params(rng).items()}
    axis = ["u0", "xi", "mu0", "beta"][seed % 4]
    lo, hi = {"u0": (0.01, 3.0), "xi": (0.01, 30.0), "mu0": (-10.0, 10.0), "beta": (0.1, 60.0)}[
        axis
    ]
    events = scan(Tube3Params(**base), axis, lo, hi, num=3001)
    for e in events:
        d = 1e-7 * max(1.0, abs(e.value))
        an = _stability_pattern(base, axis, np.array([e.value - d, e.value + d]))
        nreal = (an.kind[:, 1:] == REAL).sum(axis=1)
        if e.type == "fold":
            assert nreal[0] != nreal[1]
            continue

        flags = [_branch_flag(an, i, e) for i in (0, 1)]
        assert flags[0] != flags[1] and flags[1] == int(e.stable_after)
    # between events nothing changes: the sorted pattern of (x, stable) counts stays put
    grid = np.linspace(lo, hi, 20001)
    an = _stability_pattern(base, axis, grid)
    signature = [
        (int((an.kind[i, 1:] == REAL).sum()), int((an.stable[i] == 1).sum()))
        for i in range(len(grid))
    ]
    changes = [grid[i] for i in range(len(grid) - 1) if signature[i] != signature[i + 1]]
    event_values = np.array([e.value for e in events])
    for c in changes:
        assert event_values.size and np.min(np.abs(event_values - c)) <= 2 * (grid[1] - grid[0])


@pytest.mark.parametrize(
    "args,match",
    [
        (("gamma", 0.0, 1.0), "not a parameter"),
        (("u0", 1.0, 0.5), "from < to"),
        (("u0", 0.0, float("nan")), "finite"),
        (("h", -1.0, 1.0), "valid range of h"),
    ],
)
def test_bad_scans_raise_clear_errors(args, match):
    with pytest.raises(ParameterError, match=match):
        scan(Tube3Params(), *args)
    with pytest.raises(ParameterError, match="integer >= 2"):
        scan(Tube3Params(), "u0", 0.0, 1.0, num=1)
