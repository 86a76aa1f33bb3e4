"""Autodiff linearization (3.50) against finite differences, symbolic derivatives and a second algorithm."""

import jax
import jax.numpy as jnp
import numpy as np
import reference as ref
import sympy as sp

from hosejax.models.tube3 import equations as tube3
from hosejax.models.tube3.params import Tube3Params
from hosejax.numerics.stability import (
    characteristic_coefficients,
    characteristic_roots,
    classify,
    jacobian_eigenvalues,
)

analyze_batch = jax.jit(jax.vmap(tube3.analyze))


def _point(pv, i):
    return {k: v[i] for k, v in pv.items()}


def test_autodiff_coefficients_match_central_finite_differences(rng):
    pv = ref.random_params(rng, 100)
    x0 = rng.uniform(-0.9, 3.0, 100)
    for i in range(100):
        p = Tube3Params(**_point(pv, i))
        c = np.asarray(characteristic_coefficients(tube3.residual, x0[i], p))
        F = lambda a, b, d, p=p: float(tube3.residual(a, b, d, p))  # noqa: E731
        eps = 1e-5
        fd = np.array(
            [
                (F(x0[i], 0, eps) - F(x0[i], 0, -eps)) / (2 * eps),
                (F(x0[i], eps, 0) - F(x0[i], -eps, 0)) / (2 * eps),
                (F(x0[i] + eps, 0, 0) - F(x0[i] - eps, 0, 0)) / (2 * eps),
            ]
        )
        scale = max(1.0, abs(F(x0[i], 0, 0)), np.abs(c).max())
        np.testing.assert_allclose(c, fd, rtol=1e-6, atol=1e-7 * scale)


def test_autodiff_coefficients_match_symbolic_derivatives(rng):
    pv = ref.random_params(rng, 300)
    x0 = rng.uniform(-5.0, 5.0, 300)
    ours = np.asarray(
        jax.vmap(lambda x, p: characteristic_coefficients(tube3.residual, x, p))(
            x0, Tube3Params(**pv)
        )
    )
    theirs = np.array([ref.char_coeffs(x0[i], **_point(pv, i)) for i in range(300)])
    np.testing.assert_allclose(ours, theirs, rtol=1e-11, atol=1e-11 * np.abs(theirs).max())


def test_thesis_hand_formulas_and_their_typos():
    # (3.53) and (3.54) are right; (3.52) misses a factor V0 on its last term (NOTES.md), and
    # (3.51) misses the term -3 V0^2 beta Z x0 F0/F1 from differentiating (3/2) V1^2.
    d = ref.derivation()
    X = d["state"][0]
    h, T, mu0, rho, F1, alpha, beta, xi, u0 = d["symbols"]
    c2, c1, c0 = d["c"]
    A, Z, V0 = alpha / (rho * F1), h**2 / F1, u0 * T / h
    P, M0 = xi * T**2 / (rho * h**2 * F1), mu0 * beta * T**2 / (rho * F1)
    Zt = V0**2 * beta * Z / 2
    printed_351 = (
        6 * Zt * X * (1 + X) ** 2
        - 3 * V0**2 * (1 + X)
        + 3 * Zt * X**2 * (1 + X)
        + P * (3 * X + 1)
        + Zt * (1 + X) ** 3
        - M0
    )
    printed_352 = (
        2 * V0 * beta * Z * X
        + 2 * V0
        - V0 * beta * Z * X**2
        - sp.Rational(3, 2) * beta**2 * Z**2 * X**3
    )
    printed_353 = A + 1 + beta * Z * X
    assert sp.simplify(c2 - printed_353) == 0
    assert (
        sp.simplify(c1 - (printed_352 + sp.Rational(3, 2) * (1 - V0) * beta**2 * Z**2 * X**3)) == 0
    )
    missing_351 = -3 * V0**2 * beta * Z * X * (1 - beta * Z * X**2 / 2)
    assert sp.simplify(c0 - (printed_351 + missing_351)) == 0
    # at x0 = 0 all three agree with the characteristic equation (3.54)
    assert sp.simplify(c0.subs(X, 0) - (P + Zt - 3 * V0**2 - M0)) == 0
    assert sp.simplify(c1.subs(X, 0) - 2 * V0) == 0


def test_characteristic_roots_equal_jacobian_eigenvalues(rng):
    # a second algorithm: eigenvalues of the Jacobian of the first-order field (autodiff + LAPACK)
    pv = ref.random_params(rng, 300)
    p = Tube3Params(**pv)
    an = jax.tree.map(np.asarray, analyze_batch(p))
    y0 = np.stack([np.nan_to_num(an.x), np.zeros_like(an.x)], axis=-1)
    jac = jax.jit(
        jax.vmap(
            jax.vmap(jax.jacfwd(lambda y, p: tube3.vector_field(0.0, y, p)), in_axes=(0, None))
        )
    )
    jacobians = np.asarray(jac(y0, p))
    for i in range(300):
        for b in range(4):
            if an.stable[i, b] < 0:
                continue
            ev = np.linalg.eigvals(jacobians[i, b])
            ev = ev[np.lexsort((-ev.imag, -ev.real))]
            got = an.eig_re[i, b] + 1j * an.eig_im[i, b]
            np.testing.assert_allclose(got, ev, rtol=1e-8, atol=1e-9 * np.abs(ev).max())
    # the library helper gives the same at one point
    ev = np.asarray(
        jacobian_eigenvalues(
            tube3.vector_field, jnp.array([an.x[0, 0], 0.0]), Tube3Params(**_point(pv, 0))
        )
    )
    np.testing.assert_allclose(
        np.sort_complex(ev), np.sort_complex(an.eig_re[0, 0] + 1j * an.eig_im[0, 0]), rtol=1e-8
    )


def test_stable_flag_is_routh_hurwitz_and_roots_solve_the_quadratic(rng):
    pv = ref.random_params(rng, 2000)
    an = jax.tree.map(np.asarray, analyze_batch(Tube3Params(**pv)))
    real = an.stable >= 0
    c = an.coeffs[real]
    rh = ((c > 0).all(axis=1) | (c < 0).all(axis=1)).astype(np.int8)
    np.testing.assert_array_equal(an.stable[real], rh)
    assert (rh == 1).any() and (rh == 0).any()
    r = an.eig_re[real] + 1j * an.eig_im[real]
    for k in range(2):
        resid = c[:, 0] * r[:, k] ** 2 + c[:, 1] * r[:, k] + c[:, 2]
        scale = np.abs(c[:, 0] * r[:, k] ** 2) + np.abs(c[:, 1] * r[:, k]) + np.abs(c[:, 2])
        assert np.all(np.abs(resid) <= 1e-13 * scale)
    # complex branches carry no stability
    assert np.all(an.stable[~real] == -1) and np.all(np.isnan(an.eig_re[~real]))


def test_thesis_stability_at_u0_half():
    # NOTES.md: 8.0068 and -2.3093 are stable foci, 0 and -8.0868 are saddles
    an = tube3.analyze(Tube3Params())
    types = {
        round(float(x), 4): classify(an.eig_re[b] + 1j * an.eig_im[b]) for b, x in enumerate(an.x)
    }
    assert types == {
        8.0068: "stable focus",
        -2.3093: "stable focus",
        0.0: "saddle",
        -8.0868: "saddle",
    }
    # x0 = 0: (3.54), (A + 1) r^2 + 2 V0 r + (P + Z~ - 3 V0^2 - M0) = 0
    A, V0, P, M0 = 1 / 22, 5.0, 1 / 0.22, 3 / 22
    Zt = 0.5 * V0**2 * 3 * 0.005
    expected = np.sort(np.roots([A + 1, 2 * V0, P + Zt - 3 * V0**2 - M0]))[::-1]
    np.testing.assert_allclose(an.eig_re[0], expected, rtol=1e-13)


def test_quadratic_root_helper_on_the_coefficients():
    r = np.asarray(characteristic_roots(jnp.array([1.0, 3.0, 2.0])))
    np.testing.assert_allclose(r, [-1.0, -2.0], rtol=1e-15)
