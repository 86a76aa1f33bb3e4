"""Closed-form roots against numpy.roots (companion-matrix eigenvalues), and their edge cases."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hosejax.numerics.polynomial import (
    ABSENT,
    COMPLEX,
    REAL,
    cubic_discriminant,
    cubic_double_root,
    cubic_roots,
    quadratic_roots,
)

batched_cubic = jax.jit(jax.vmap(cubic_roots))


def _sorted_numpy_roots(coeffs):
    r = np.roots(coeffs)
    return r[np.lexsort((-r.imag, -r.real))]


def _min_root_separation(r):
    return min(abs(r[i] - r[j]) for i in range(3) for j in range(i + 1, 3))


def test_cubic_roots_match_numpy_roots(rng):
    coeffs = rng.normal(size=(4000, 4)) * 10 ** rng.uniform(-3, 3, size=(4000, 1))
    re, im, kind = map(np.asarray, batched_cubic(coeffs))
    checked = 0
    for c, r, i, k in zip(coeffs, re, im, kind, strict=True):
        ref = _sorted_numpy_roots(c)
        scale = np.max(np.abs(ref))
        if _min_root_separation(ref) < 1e-3 * scale:
            continue  # near a multiple root both methods lose digits (test below)
        checked += 1
        np.testing.assert_allclose(r + 1j * i, ref, rtol=1e-10, atol=1e-13 * scale)
        assert np.array_equal(k == REAL, np.abs(ref.imag) < 1e-9 * scale)
    assert checked > 3500


def test_ordering_and_exact_conjugate_pairs(rng):
    coeffs = rng.normal(size=(500, 4))
    re, im, kind = map(np.asarray, batched_cubic(coeffs))
    assert np.all(np.diff(re, axis=1) <= 0)  # descending real part
    pairs = kind[:, 1] == COMPLEX
    # one real root + a complex pair: the pair comes with opposite imaginary parts
    for r, i, k in zip(re, im, kind, strict=True):
        if (k == COMPLEX).any():
            j = np.flatnonzero(k == COMPLEX)
            assert len(j) == 2 and r[j[0]] == r[j[1]] and i[j[0]] == -i[j[1]] and i[j[0]] > 0
    assert pairs.any()


def test_real_roots_are_exact_for_integer_cubics():
    # (x - 1)(x - 2)(x - 3), (x + 5)(x^2 + 1), (x - 1)^3, x^3
    cases = {
        (1.0, -6.0, 11.0, -6.0): ([3, 2, 1], [0, 0, 0]),
        (1.0, 5.0, 1.0, 5.0): ([0, 0, -5], [1, -1, 0]),
        (1.0, -3.0, 3.0, -1.0): ([1, 1, 1], [0, 0, 0]),
        (2.0, 0.0, 0.0, 0.0): ([0, 0, 0], [0, 0, 0]),
    }
    for coeffs, (re_ref, im_ref) in cases.items():
        re, im, _ = cubic_roots(jnp.array(coeffs))
        np.testing.assert_allclose(re, re_ref, atol=1e-5 if coeffs[1] == -3.0 else 1e-14)
        np.testing.assert_allclose(im, im_ref, atol=1e-5 if coeffs[1] == -3.0 else 1e-14)


def test_lower_degree_cubics_report_absent_roots():
    re, im, kind = cubic_roots(jnp.array([0.0, 1.0, -3.0, 2.0]))  # (x - 1)(x - 2)
    np.testing.assert_allclose(re[:2], [2.0, 1.0], rtol=1e-15)
    assert list(kind) == [REAL, REAL, ABSENT] and np.isnan(re[2]) and np.isnan(im[2])
    re, im, kind = cubic_roots(jnp.array([0.0, 0.0, 4.0, 2.0]))  # 4x + 2
    assert float(re[0]) == -0.5 and list(kind) == [REAL, ABSENT, ABSENT]
    re, im, kind = cubic_roots(jnp.array([0.0, 1.0, 0.0, 4.0]))  # x^2 + 4
    np.testing.assert_allclose(im[:2], [2.0, -2.0], rtol=1e-15)
    assert list(kind) == [COMPLEX, COMPLEX, ABSENT]


def test_discriminant_and_double_root_formulas(rng):
    # cubic with roots d, d, s: discriminant 0 and double root d
    for _ in range(20):
        d, s, a = rng.normal(size=3)
        coeffs = a * np.poly([d, d, s])
        assert abs(float(cubic_discriminant(coeffs))) < 1e-12 * max(1, abs(a) ** 4) * 1e3
        np.testing.assert_allclose(cubic_double_root(coeffs), d, rtol=1e-9, atol=1e-12)
    # sign: positive with three distinct real roots, negative with a complex pair
    assert float(cubic_discriminant(np.poly([1.0, 2.0, 3.0]))) > 0
    assert float(cubic_discriminant(np.array([1.0, 0.0, 1.0, 1.0]))) < 0


@pytest.mark.parametrize("delta_exp", [2, 4, 6, 8])
def test_digits_near_a_double_root(delta_exp):
    # roots 1 +/- sqrt(delta) and 3: separation 2 sqrt(delta); error grows like eps / separation
    delta = 10.0**-delta_exp
    exact = np.array([3.0, 1 + np.sqrt(delta), 1 - np.sqrt(delta)])
    coeffs = np.poly(exact)
    re, _, _ = cubic_roots(jnp.array(coeffs))
    err = np.max(np.abs(np.asarray(re) - exact))
    assert err < 50 * np.finfo(float).eps / np.sqrt(delta)


def test_quadratic_roots_match_numpy_roots(rng):
    coeffs = rng.normal(size=(2000, 3))
    roots = np.asarray(jax.vmap(lambda c: quadratic_roots(*c))(coeffs))
    for c, r in zip(coeffs, roots, strict=True):
        ref = np.roots(c)
        ref = ref[np.lexsort((-ref.imag, -ref.real))]
        np.testing.assert_allclose(r, ref, rtol=1e-12, atol=1e-14)


def test_quadratic_roots_edge_cases():
    r = np.asarray(quadratic_roots(1.0, 1e9, 1.0))  # no cancellation in the small root
    np.testing.assert_allclose(r, [-1e-9, -1e9], rtol=1e-15)
    r = np.asarray(quadratic_roots(0.0, 2.0, 4.0))  # linear: the other root is lost (NaN)
    assert r[0] == -2.0 and np.isnan(r[1])
    r = np.asarray(quadratic_roots(1.0, 0.0, 0.0))
    assert np.all(r == 0)


def test_root_derivatives_match_finite_differences_of_numpy_roots(rng):
    # implicit-function-theorem JVP of the roots vs central differences of np.roots
    for _ in range(20):
        c = rng.normal(size=4)
        ref = _sorted_numpy_roots(c)
        if _min_root_separation(ref) < 0.1:
            continue
        jac_re = np.asarray(jax.jacfwd(lambda c: cubic_roots(c)[0])(jnp.array(c)))
        jac_im = np.asarray(jax.jacfwd(lambda c: cubic_roots(c)[1])(jnp.array(c)))
        eps = 1e-6
        for k in range(4):
            dc = np.zeros(4)
            dc[k] = eps
            fd = (_sorted_numpy_roots(c + dc) - _sorted_numpy_roots(c - dc)) / (2 * eps)
            np.testing.assert_allclose(jac_re[:, k], fd.real, rtol=1e-5, atol=1e-6)
            np.testing.assert_allclose(jac_im[:, k], fd.imag, rtol=1e-5, atol=1e-6)
