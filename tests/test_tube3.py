"""The 3-point model (3.38)-(3.45) against the symbolic derivation in tests/reference.py."""

import jax
import jax.numpy as jnp
import mpmath
import numpy as np
import pytest
import reference as ref

from hosejax.models.tube3 import equations as tube3
from hosejax.models.tube3.params import Tube3Params
from hosejax.numerics.polynomial import ABSENT, COMPLEX, REAL

residual_batch = jax.jit(jax.vmap(tube3.residual))
analyze_batch = jax.jit(jax.vmap(tube3.analyze))


def _random_states(rng, n):
    return rng.uniform(-0.9, 3.0, n), rng.normal(0, 2, n), rng.normal(0, 5, n)


def test_residual_matches_the_symbolic_derivation(rng):
    n = 500
    pv = ref.random_params(rng, n)
    x, xp, xpp = _random_states(rng, n)
    ours = np.asarray(residual_batch(x, xp, xpp, Tube3Params(**pv)))
    theirs = np.array(
        [
            ref.residual(*s, **{k: v[i] for k, v in pv.items()})
            for i, s in enumerate(zip(x, xp, xpp, strict=True))
        ]
    )
    # scale: the largest term of (3.38) is what rounding is relative to
    scale = np.array(
        [
            ref.residual(abs(a), abs(b), abs(c), **{k: abs(v[i]) for k, v in pv.items()})
            for i, (a, b, c) in enumerate(zip(x, xp, xpp, strict=True))
        ]
    )
    np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=0)
    assert np.all(np.abs(ours - theirs) <= 1e-12 * np.maximum(np.abs(scale), np.abs(theirs)))


def test_residual_is_affine_in_xpp_and_the_vector_field_solves_it(rng):
    pv = ref.random_params(rng, 200)
    p = Tube3Params(**pv)
    x, xp, xpp = _random_states(rng, 200)
    f0 = residual_batch(x, xp, np.zeros_like(x), p)
    f1 = residual_batch(x, xp, xpp, p)
    coef = jax.vmap(tube3.xpp_coefficient)(x, p)
    np.testing.assert_allclose(f1, f0 + coef * xpp, rtol=1e-12, atol=1e-10)
    # coefficient of x'' from the symbolic derivation, dF/dx'' (independent of x', x'')
    sym = np.array(
        [ref.char_coeffs(a, **{k: v[i] for k, v in pv.items()})[0] for i, a in enumerate(x)]
    )
    np.testing.assert_allclose(coef, sym, rtol=1e-14)
    y = jnp.stack([x, xp], axis=1)
    dy = jax.vmap(tube3.vector_field, in_axes=(None, 0, 0))(0.0, y, p)
    np.testing.assert_allclose(dy[:, 0], xp)
    back = residual_batch(x, xp, dy[:, 1], p)
    np.testing.assert_allclose(back, 0.0, atol=1e-10 * float(np.max(np.abs(f0))))


def test_steady_state_is_x_times_the_cubic_345():
    # the symbolic F(x, 0, 0) is divisible by x (x = 0 is always an equilibrium)
    assert ref.derivation()["steady_remainder"] == 0


def test_cubic_coefficients_match_the_symbolic_steady_state(rng):
    pv = ref.random_params(rng, 200)
    ours = np.asarray(jax.vmap(tube3.cubic_coefficients)(Tube3Params(**pv)))
    theirs = np.array([ref.cubic(**{k: v[i] for k, v in pv.items()}) for i in range(200)])
    np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=1e-12 * np.abs(theirs).max())


def test_equilibria_match_numpy_roots_of_the_symbolic_cubic(rng):
    n = 3000
    pv = ref.random_params(rng, n)
    an = jax.tree.map(np.asarray, analyze_batch(Tube3Params(**pv)))
    assert np.all(an.x[:, 0] == 0) and np.all(an.kind[:, 0] == REAL)
    checked = 0
    for i in range(n):
        roots = np.roots(ref.cubic(**{k: v[i] for k, v in pv.items()}))
        roots = roots[np.lexsort((-roots.imag, -roots.real))]
        sep = min(abs(roots[a] - roots[b]) for a in range(3) for b in range(a + 1, 3))
        if sep < 1e-3 * np.max(np.abs(roots)):
            continue  # near a double root (a fold): see test_accuracy_near_the_fold
        checked += 1
        got = an.x[i, 1:] + 1j * an.x_imag[i, 1:]
        np.testing.assert_allclose(got, roots, rtol=1e-10)
        np.testing.assert_array_equal(an.kind[i, 1:] == COMPLEX, np.abs(roots.imag) > 0)
    assert checked > 0.9 * n
    # every real equilibrium solves the steady-state cubic to rounding (backward error)
    for i in range(n):
        c = ref.cubic(**{k: v[i] for k, v in pv.items()})
        for b in range(1, 4):
            if an.kind[i, b] == REAL:
                terms = c * an.x[i, b] ** np.arange(3, -1, -1)
                assert abs(terms.sum()) <= 1e-13 * np.abs(terms).sum()


def test_alpha_never_moves_the_equilibria(rng):
    alphas = 10 ** rng.uniform(-3, 3, 50)
    x = np.asarray(jax.vmap(lambda a: tube3.equilibria(Tube3Params(alpha=a, u0=1.0)).x)(alphas))
    assert np.all(x == x[0])  # bit for bit: alpha only enters (3.38) through A


def test_thesis_numbers_at_u0_half():
    # ../shared/NOTES.md: equilibria -8.0868, -2.3093, 0, 8.0068 for (3.49), u0 = 0.5
    an = tube3.analyze(Tube3Params())
    x = np.sort(np.asarray(an.x))
    np.testing.assert_allclose(x, [-8.0868, -2.3093, 0.0, 8.0068], atol=5e-5)
    stable = dict(zip(np.round(np.asarray(an.x), 4), np.asarray(an.stable), strict=True))
    assert stable[8.0068] == 1 and stable[-2.3093] == 1
    assert stable[0.0] == 0 and stable[-8.0868] == 0


def test_u0_zero_degenerates_to_one_root():
    # V0 = 0: (3.45) is linear, 3/2 P x + P - M0 = 0
    p = Tube3Params(u0=0.0)
    eq = tube3.equilibria(p)
    P = 1.0 / (11 * 0.01 * 2)
    M0 = 3.0 / 22.0
    assert list(np.asarray(eq.kind)) == [REAL, REAL, ABSENT, ABSENT]
    np.testing.assert_allclose(eq.x[1], -(P - M0) / (1.5 * P), rtol=1e-14)


@pytest.mark.parametrize("k", [4, 8, 12])
@pytest.mark.parametrize("side", [1, -1])
def test_accuracy_near_the_fold(k, side):
    # at relative distance delta = 10^-k from the fold the merging roots lose about k/2 digits:
    # compare with a 60-digit solve of the exactly evaluated cubic (mpmath)
    mpmath.mp.dps = 60
    u0 = 0.3008947074179762 * (1 + side * 10.0**-k)
    mp = {name: mpmath.mpf(repr(val)) for name, val in ref.THESIS.items()}
    mp["u0"] = mpmath.mpf(u0)
    Z = mp["h"] ** 2 / mp["F1"]
    V0 = mp["u0"] * mp["T"] / mp["h"]
    P = mp["xi"] * mp["T"] ** 2 / (mp["rho"] * mp["h"] ** 2 * mp["F1"])
    Zt = V0**2 * mp["beta"] * Z / 2
    M0 = mp["mu0"] * mp["beta"] * mp["T"] ** 2 / (mp["rho"] * mp["F1"])
    coeffs = [
        Zt * (3 * mp["beta"] * Z / 4 + mpmath.mpf(5) / 2),
        6 * Zt,
        mpmath.mpf(3) / 2 * (P - V0**2 + Zt),
        P + Zt - M0 - 3 * V0**2,
    ]
    exact = np.array([complex(r) for r in mpmath.polyroots(coeffs, maxsteps=500, extraprec=500)])
    exact = exact[np.lexsort((-exact.imag, -exact.real))]
    eq = tube3.equilibria(Tube3Params(u0=u0))
    got = np.asarray(eq.x[1:]) + 1j * np.asarray(eq.x_imag[1:])
    rel = np.max(np.abs(got - exact) / np.abs(exact))
    assert rel < 2e-15 / np.sqrt(10.0**-k)


@pytest.mark.parametrize("u0", [1e-9, 1e-6, 1e-4, 1e-2, 0.05])
def test_accuracy_at_small_inflow(u0):
    # V0 -> 0: the cubic's leading coefficients vanish like V0^2 and Cardano's formula cancels; the
    # polished roots still match a 50-digit solve of the same float64 coefficients to rounding
    mpmath.mp.dps = 50
    coeffs = np.asarray(tube3.cubic_coefficients(Tube3Params(u0=u0)))
    exact = mpmath.polyroots([mpmath.mpf(float(c)) for c in coeffs], maxsteps=500, extraprec=300)
    exact = np.array([complex(r) for r in exact])
    exact = exact[np.lexsort((-exact.imag, -exact.real))]
    eq = tube3.equilibria(Tube3Params(u0=u0))
    got = np.asarray(eq.x[1:]) + 1j * np.asarray(eq.x_imag[1:])
    assert np.max(np.abs(got - exact) / np.abs(exact)) < 1e-14
