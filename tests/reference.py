"""Independent references for the tests: a symbolic derivation of the 3-point tube from first principles.

Nothing here imports hosejax. The equation of motion is derived with sympy from

* the discrete Lagrangian (2.46) restricted to 1-D without rotation (omega = 0, lambda = Id, so
  <J lambda, lambda> is a constant that drops out), with the kinematics (3.8)-(3.12),
* the area law (3.13) F_i = F_a - beta/2 |kappa_i - h|^2 (F_a is the parameter F1),
* the fluid-volume law (3.15), solved for u_1,
* the linear-momentum point equation (3.19) for i = 1,

then divided by rho F1 h with tau = t/T, which is how (3.38) is obtained in §3.2.2.
"""

from __future__ import annotations

import functools

import numpy as np
import sympy as sp

PARAMS = ("h", "T", "mu0", "rho", "F1", "alpha", "beta", "xi", "u0")
THESIS = dict(h=0.1, T=1.0, mu0=1.0, rho=11.0, F1=2.0, alpha=1.0, beta=3.0, xi=1.0, u0=0.5)


@functools.cache
def derivation():
    t = sp.Symbol("t")
    h, T, mu0, rho, Fa, alpha, beta, xi, u0 = sp.symbols("h T mu0 rho F1 alpha beta xi u0")
    x = sp.Function("x")(t)
    gam0, gam1, kap0, kap1, uu0, uu1 = sp.symbols("gamma0 gamma1 kappa0 kappa1 u_0 u_1")

    def area(kap):  # (3.13)
        return Fa - beta / 2 * (kap - h) ** 2

    def lagrangian_density(gam, kap, u):  # the bracket of (2.46), chi = 1, no rotation
        return sp.Rational(1, 2) * (
            alpha * gam**2 + rho * area(kap) * (gam + kap * u / h) ** 2 - xi * (kap / h - 1) ** 2
        )

    # (2.46): sum_i L_i |kappa_i / h|, kappa_i > 0
    ell = (
        lagrangian_density(gam0, kap0, uu0) * kap0 / h
        + lagrangian_density(gam1, kap1, uu1) * kap1 / h
    )
    kinematics = {gam0: 0, gam1: h * sp.diff(x, t), kap0: h + h * x, kap1: h}  # (3.9), (3.12)
    F0 = area(h + h * x)
    # (3.15): d/dt(h F0) + F1 u1 - F0 u0 = 0, solved for u1
    u1 = sp.solve(sp.diff(h * F0, t) + Fa * uu1 - F0 * u0, uu1)[0]
    closure = {uu0: u0, uu1: u1}

    def on_path(expr):
        return expr.subs(kinematics).subs(closure)

    # (3.19) with mu_1 dF1/dkappa1 and mu_0 dF0/dkappa0 from (3.13)
    law = (
        sp.diff(on_path(sp.diff(ell, gam1)), t)
        + on_path(sp.diff(ell, kap1))
        - mu0 * on_path(sp.diff(area(kap1), kap1))
        - on_path(sp.diff(ell, kap0))
        + mu0 * on_path(sp.diff(area(kap0), kap0))
    )
    X, Xp, Xpp = sp.symbols("X Xp Xpp")
    law = law.subs(sp.diff(x, t, 2), Xpp / T**2).subs(sp.diff(x, t), Xp / T).subs(x, X)
    F = sp.expand(law * T**2 / (rho * Fa * h))

    symbols = (h, T, mu0, rho, Fa, alpha, beta, xi, u0)
    steady = sp.expand(F.subs({Xp: 0, Xpp: 0}))
    quotient, remainder = sp.div(steady, X, X)
    cubic = sp.Poly(quotient, X)
    c0 = sp.diff(F, X).subs({Xp: 0, Xpp: 0})
    c1 = sp.diff(F, Xp).subs({Xp: 0, Xpp: 0})
    c2 = sp.diff(F, Xpp).subs({Xp: 0, Xpp: 0})
    return {
        "F": F,
        "symbols": symbols,
        "state": (X, Xp, Xpp),
        "steady_remainder": sp.simplify(remainder),
        "cubic": cubic,
        "c": (c2, c1, c0),
    }


@functools.cache
def residual_function():
    d = derivation()
    return sp.lambdify((*d["state"], *d["symbols"]), d["F"], "numpy")


@functools.cache
def cubic_coefficient_functions():
    d = derivation()
    X = d["state"][0]
    coeffs = [d["cubic"].coeff_monomial(X**k) for k in (3, 2, 1, 0)]
    return [sp.lambdify(d["symbols"], c, "numpy") for c in coeffs]


@functools.cache
def characteristic_coefficient_functions():
    d = derivation()
    X = d["state"][0]
    return [sp.lambdify((X, *d["symbols"]), c, "numpy") for c in d["c"]]


def residual(x, xp, xpp, **p):
    return residual_function()(x, xp, xpp, *(p[k] for k in PARAMS))


def first_order_field(pv):
    """(3.38) as a first-order field f(t, [x, x']) for scipy, from the symbolic residual: it is affine
    in x'', so x'' = -F(x, x', 0) / (F(x, x', 1) - F(x, x', 0))."""

    def f(t, y):
        x, v = y
        c0 = residual(x, v, 0.0, **pv)
        c1 = residual(x, v, 1.0, **pv)
        return [v, -c0 / (c1 - c0)]

    return f


def cubic(**p):
    """The coefficients (a3, a2, a1, a0) of F(x, 0, 0) / x from the symbolic derivation."""
    return np.array([float(f(*(p[k] for k in PARAMS))) for f in cubic_coefficient_functions()])


def char_coeffs(x0, **p):
    """(c2, c1, c0) of (3.50) from symbolic differentiation of the derived F."""
    return np.array(
        [float(f(x0, *(p[k] for k in PARAMS))) for f in characteristic_coefficient_functions()]
    )


def random_params(rng, n=None):
    """Random valid parameter sets spanning decades (for property tests)."""
    size = n

    def logu(lo, hi):
        return 10 ** rng.uniform(np.log10(lo), np.log10(hi), size)

    return dict(
        h=logu(0.02, 0.5),
        T=logu(0.3, 3.0),
        mu0=rng.uniform(-3, 3, size),
        rho=logu(1.0, 50.0),
        F1=logu(0.3, 5.0),
        alpha=logu(0.01, 10.0),
        beta=logu(0.3, 30.0),
        xi=logu(0.05, 20.0),
        u0=rng.uniform(0.05, 2.0, size),
    )


# ---- the m-point tube (§4) -------------------------------------------------------------------------


@functools.cache
def mpoint_derivation(n: int, closure: str = "uniform"):
    """(4.9) for the n-segment tube, symbolically, from the positions (4.1), the area law (4.4), the
    recursive volume law (4.7) and, for `closure="momentum"`, the fluid momentum law (2.50) solved
    recursively for mu_i from mu_0 = mu0. Returns a lambdified R(X (n-1), Xp, Xpp, *PARAMS) scaled as
    (3.38) (tau = t/T, divided by rho F1 h), one entry per point i = 1..n-1."""
    t = sp.Symbol("t")
    h, T, mu0, rho, Fa, alpha, beta, xi, u0 = sp.symbols("h T mu0 rho F1 alpha beta xi u0")
    xs = [sp.Function(f"x{i}")(t) for i in range(1, n)]
    # (4.1): r_0 = 0, r_i = i h + h (x_1 + ... + x_i), r_n = n h + h (x_1 + ... + x_{n-1})
    r = [sp.Integer(0)] + [i * h + h * sum(xs[:i]) for i in range(1, n)] + [n * h + h * sum(xs)]
    gam = sp.symbols(f"g0:{n}")
    kap = sp.symbols(f"k0:{n}")
    us = sp.symbols(f"u0:{n}")

    def area(k):  # (3.13)/(4.4)
        return Fa - beta / 2 * (k - h) ** 2

    # (2.46)/(4.5), 1-D, no rotation, kappa_i/h > 0
    ell = sum(
        sp.Rational(1, 2)
        * (alpha * g**2 + rho * area(k) * (g + k * u / h) ** 2 - xi * (k / h - 1) ** 2)
        * k
        / h
        for g, k, u in zip(gam, kap, us, strict=False)
    )
    path = {gam[i]: sp.diff(r[i], t) for i in range(n)}  # (4.3): gamma_i = dr_i/dt
    path.update({kap[i]: r[i + 1] - r[i] for i in range(n)})  # (4.2)
    # (4.7): u_i = u_{i-1} F_{i-1}/F_i - h dF_{i-1}/dt / F_i, with u_0 the inflow
    u_path = [u0]
    for i in range(1, n):
        F_prev, F_i = area(path[kap[i - 1]]), area(path[kap[i]])
        u_path.append((u_path[-1] * F_prev - h * sp.diff(F_prev, t)) / F_i)
    path.update({us[i]: u_path[i] for i in range(n)})

    def on_path(expr):
        return expr.subs(path)

    F_on = [area(path[kap[i]]) for i in range(n)]
    if closure == "uniform":
        mu = [mu0] * n
    else:  # (2.50): d/dt(Pi_i/F_i) + ((u_i/F_i) Pi_i - (u_{i-1}/F_{i-1}) Pi_{i-1} + mu_i - mu_{i-1})/h = 0
        Pi = [on_path(sp.diff(ell, us[i])) for i in range(n)]
        mu = [mu0]
        for i in range(1, n):
            mu.append(
                mu[-1]
                - h * sp.diff(Pi[i] / F_on[i], t)
                - u_path[i] / F_on[i] * Pi[i]
                + u_path[i - 1] / F_on[i - 1] * Pi[i - 1]
            )

    def E(i):
        return on_path(sp.diff(ell, kap[i])) - mu[i] * on_path(sp.diff(area(kap[i]), kap[i]))

    laws = [sp.diff(on_path(sp.diff(ell, gam[i])), t) + E(i) - E(i - 1) for i in range(1, n)]
    X = sp.symbols(f"X1:{n}")
    Xp = sp.symbols(f"Xp1:{n}")
    Xpp = sp.symbols(f"Xpp1:{n}")
    subs2 = {sp.diff(xs[i], t, 2): Xpp[i] / T**2 for i in range(n - 1)}
    subs1 = {sp.diff(xs[i], t): Xp[i] / T for i in range(n - 1)}
    subs0 = {xs[i]: X[i] for i in range(n - 1)}
    scaled = [law.subs(subs2).subs(subs1).subs(subs0) * T**2 / (rho * Fa * h) for law in laws]
    symbols = (h, T, mu0, rho, Fa, alpha, beta, xi, u0)
    fn = sp.lambdify((X, Xp, Xpp, *symbols), scaled, "numpy")
    return fn, scaled, (X, Xp, Xpp), symbols


def mpoint_static_roots(n, closure, fixed, **p):
    """Real roots in x_n-1... of the last static point equation as a polynomial: with x_1..x_{n-2} = fixed,
    the numerator of R_{n-1}(x, 0, 0) as a polynomial in x_{n-1} (numpy.roots), minus its poles."""
    _, scaled, (X, Xp, Xpp), symbols = mpoint_derivation(n, closure)
    values = dict(zip(symbols, (p[k] for k in PARAMS), strict=False))
    law = (
        scaled[-1]
        .subs({s: 0 for s in (*Xp, *Xpp)})
        .subs(dict(zip(X[:-1], fixed, strict=False)))
        .subs(values)
    )
    num, den = sp.fraction(sp.together(sp.nsimplify(law, rational=True)))
    roots = np.roots([float(c) for c in sp.Poly(sp.expand(num), X[-1]).all_coeffs()])
    real = roots[np.abs(roots.imag) < 1e-9 * np.maximum(1, np.abs(roots))].real
    den_fn = sp.lambdify(X[-1], den)
    return np.sort([r for r in real if abs(float(den_fn(r))) > 1e-9])


def mpoint_residual(n, closure, x, xp, xpp, **p):
    fn = mpoint_derivation(n, closure)[0]
    return np.array(fn(list(x), list(xp), list(xpp), *(p[k] for k in PARAMS)), dtype=float)
