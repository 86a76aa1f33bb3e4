r"""Closed-form roots of quadratics and cubics, jittable and vmappable, in float64.

The steady states of the 3-point tube are the roots of the cubic (3.45) and its characteristic equation
(3.50) is a quadratic. Both are solved here in closed form (no iteration count that depends on the data,
so they vectorize), with the two standard safeguards:

* quadratics use the cancellation-free form $q = -\tfrac12(b + \operatorname{sgn}(b)\sqrt{b^2-4ac})$,
  $r_1 = q/a$, $r_2 = c/q$;
* cubics are depressed and solved by the trigonometric form (three real roots) or Cardano's formula (one
  real root), then every root is polished by two Newton steps on the original polynomial, each kept only
  if it lowers $|p|$. Away from multiple roots this gives roots to about 1e-15 relative; near a double
  root at distance $\delta$ in the parameter, any method in float64 (this one and `numpy.roots`) keeps
  only about half the digits, $\sim\sqrt{\varepsilon / \delta}$ relative.

Root *kinds* are reported as small integer codes so that batched code never raises:
`REAL` (0), `COMPLEX` (1), `ABSENT` (2, a root lost because the leading coefficient vanishes).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

REAL = 0
COMPLEX = 1
ABSENT = 2

__all__ = [
    "REAL",
    "COMPLEX",
    "ABSENT",
    "quadratic_roots",
    "cubic_roots",
    "cubic_discriminant",
    "cubic_double_root",
    "polyval3",
]


def _sign_nonneg(v):
    """+1 for v >= 0, -1 otherwise (never 0, unlike `jnp.sign`)."""
    return jnp.where(v >= 0, 1.0, -1.0)


def quadratic_roots(a, b, c):
    r"""Roots of $a r^2 + b r + c = 0$ as complex128 of shape (2,), ordered by descending real part.

    A complex pair puts the positive imaginary part first. When $a = 0$ the root lost to infinity is
    NaN (its sign depends on the side from which $a \to 0$) and is put last; when $a = b = 0$ both are
    NaN.
    """
    a, b, c = (jnp.asarray(v, jnp.float64) for v in (a, b, c))
    disc = b * b - 4.0 * a * c
    real_case = disc >= 0
    q = -0.5 * (b + _sign_nonneg(b) * jnp.sqrt(jnp.where(real_case, disc, 0.0)))
    a_ok, q_ok = a != 0, q != 0
    safe_a = jnp.where(a_ok, a, 1.0)
    # real roots q/a and c/q; q = 0 only if b = 0 and ac = 0, i.e. the double root 0 when a != 0
    r_a = jnp.where(a_ok, q / safe_a, jnp.nan)
    r_b = jnp.where(q_ok, c / jnp.where(q_ok, q, 1.0), jnp.where(a_ok, 0.0, jnp.nan))
    hi = jnp.where(jnp.isnan(r_a), r_b, jnp.where(jnp.isnan(r_b), r_a, jnp.maximum(r_a, r_b)))
    lo = jnp.where(jnp.isnan(r_a) | jnp.isnan(r_b), jnp.nan, jnp.minimum(r_a, r_b))
    # complex pair (disc < 0 implies a != 0)
    re = -b / (2.0 * safe_a)
    im = jnp.sqrt(jnp.where(real_case, 0.0, -disc)) / (2.0 * jnp.abs(safe_a))
    r1 = jnp.where(real_case, hi + 0j, re + 1j * im)
    r2 = jnp.where(real_case, lo + 0j, re - 1j * im)
    return jnp.stack([r1, r2])


def polyval3(coeffs, x):
    """Horner evaluation of coeffs[0] x^3 + coeffs[1] x^2 + coeffs[2] x + coeffs[3]."""
    a3, a2, a1, a0 = coeffs
    return ((a3 * x + a2) * x + a1) * x + a0


def cubic_discriminant(coeffs):
    r"""Discriminant $\Delta = 18abcd - 4b^3d + b^2c^2 - 4ac^3 - 27a^2d^2$ of $ax^3+bx^2+cx+d$.

    $\Delta > 0$: three distinct real roots; $\Delta < 0$: one real root and a complex pair;
    $\Delta = 0$: a multiple root (a saddle-node bifurcation of the steady states (3.45)).
    """
    a, b, c, d = coeffs
    return 18 * a * b * c * d - 4 * b**3 * d + b**2 * c**2 - 4 * a * c**3 - 27 * a**2 * d**2


def cubic_double_root(coeffs):
    r"""The double root of a cubic with $\Delta = 0$: $x_d = (9ad - bc) / (2(b^2 - 3ac))$."""
    a, b, c, d = coeffs
    return (9 * a * d - b * c) / (2 * (b * b - 3 * a * c))


def _newton_polish(coeffs, z, iterations=2):
    a3, a2, a1, a0 = coeffs
    for _ in range(iterations):  # unrolled: a handful of steps, cheap to trace and to run eagerly
        pz = ((a3 * z + a2) * z + a1) * z + a0
        dpz = (3 * a3 * z + 2 * a2) * z + a1
        ok = dpz != 0
        z_new = z - pz / jnp.where(ok, dpz, 1.0)
        p_new = ((a3 * z_new + a2) * z_new + a1) * z_new + a0
        better = ok & (jnp.abs(p_new) <= jnp.abs(pz)) & jnp.isfinite(z_new)
        z = jnp.where(better, z_new, z)
    return z


def _cubic_roots_nondegenerate(a3, a2, a1, a0):
    """Roots of a cubic with a3 != 0 (a3 must be nonzero where this result is used)."""
    a3s = jnp.where(a3 == 0, 1.0, a3)
    b, c, d = a2 / a3s, a1 / a3s, a0 / a3s
    shift = b / 3.0
    p = c - b * b / 3.0
    q = 2.0 * b**3 / 27.0 - b * c / 3.0 + d
    three_real = (4.0 * p**3 + 27.0 * q * q) <= 0  # monic discriminant -(4p^3+27q^2) >= 0

    # three real roots: trigonometric form (needs p < 0; p = 0 here means a triple root at -shift)
    p_neg = jnp.where(p < 0, p, -1.0)
    m = 2.0 * jnp.sqrt(-p_neg / 3.0)
    arg = jnp.clip(3.0 * q / (p_neg * m), -1.0, 1.0)
    theta = jnp.arccos(arg) / 3.0
    k = jnp.arange(3.0)
    t_trig = m * jnp.cos(theta - 2.0 * jnp.pi * k / 3.0)
    t_trig = jnp.where(p < 0, t_trig, jnp.zeros(3))

    # one real root: Cardano with the cancellation-free choice of cube root
    half_q = 0.5 * q
    rad = jnp.sqrt(jnp.maximum(half_q * half_q + p**3 / 27.0, 0.0))
    big = -_sign_nonneg(half_q) * jnp.cbrt(jnp.abs(half_q) + rad)
    small = jnp.where(big == 0, 0.0, -p / (3.0 * jnp.where(big == 0, 1.0, big)))
    t_real = big + small
    pair_re = -0.5 * t_real
    pair_im = 0.5 * jnp.sqrt(3.0) * jnp.abs(big - small)
    t_card = jnp.stack([t_real + 0j, pair_re + 1j * pair_im, pair_re - 1j * pair_im])

    t = jnp.where(three_real, t_trig + 0j, t_card)
    z = t - shift
    z = _newton_polish((a3s, a2, a1, a0), z)
    kinds = jnp.where(three_real, jnp.full(3, REAL), jnp.array([REAL, COMPLEX, COMPLEX]))
    # a complex pair that polishing (or rounding) left with zero imaginary part is a double real root
    kinds = jnp.where(jnp.imag(z) == 0, REAL, kinds)
    return z, kinds


def _cubic_roots_primal(coeffs):
    a3, a2, a1, a0 = (jnp.asarray(v, jnp.float64) for v in coeffs)
    z3, k3 = _cubic_roots_nondegenerate(a3, a2, a1, a0)

    # degree 2 (a3 == 0): quadratic plus one absent root
    z2 = quadratic_roots(a2, a1, a0)
    z2 = jnp.concatenate([z2, jnp.array([jnp.nan + 0j])])
    k2 = jnp.where(jnp.imag(z2) == 0, REAL, COMPLEX)
    k2 = k2.at[2].set(ABSENT)
    # degree 1 (a3 == a2 == 0): one root; degree 0: none
    lin = jnp.where(a1 == 0, jnp.nan, -a0 / jnp.where(a1 == 0, 1.0, a1))
    z1 = jnp.array([lin + 0j, jnp.nan + 0j, jnp.nan + 0j])
    k1 = jnp.array([REAL, ABSENT, ABSENT])
    k1 = jnp.where(jnp.isnan(jnp.real(z1)), ABSENT, k1)

    deg3 = a3 != 0
    deg2 = (~deg3) & (a2 != 0)
    z = jnp.where(deg3, z3, jnp.where(deg2, z2, z1))
    kind = jnp.where(deg3, k3, jnp.where(deg2, k2, k1))
    kind = jnp.where(jnp.isnan(jnp.real(z)), ABSENT, kind)

    re = jnp.real(z)
    im = jnp.where(kind == REAL, 0.0, jnp.imag(z))
    im = jnp.where(kind == ABSENT, jnp.nan, im)
    # sort: present roots first by descending real part, then descending imaginary part
    absent = (kind == ABSENT).astype(jnp.float64)
    order = jnp.lexsort((-jnp.nan_to_num(im), -jnp.nan_to_num(re), absent))
    return re[order], im[order], kind[order]


@jax.custom_jvp
def cubic_roots(coeffs):
    r"""All roots of $a_3x^3 + a_2x^2 + a_1x + a_0$, ordered by descending real part.

    **Arguments:** `coeffs` — an array of shape (4,): $(a_3, a_2, a_1, a_0)$, float64.

    **Returns:** `(re, im, kind)`, each of shape (3,): real and imaginary parts, and the root kinds
    `REAL`/`COMPLEX`/`ABSENT`. Ties in the real part (a complex pair) put the positive imaginary part
    first. If $a_3 = 0$ the polynomial has lower degree and the missing roots are `ABSENT` (NaN), put
    last. Complex roots come in conjugate pairs with exactly opposite imaginary parts.

    Differentiable: the derivative of a simple root $z$ is given by the implicit function theorem,
    $dz = -\sum_k da_k z^k / p'(z)$ (never by differentiating the closed form), so `jax.grad` of an
    equilibrium with respect to the model parameters is exact; it is infinite at a double root (a fold).
    """
    return _cubic_roots_primal(coeffs)


@cubic_roots.defjvp
def _cubic_roots_jvp(primals, tangents):
    (coeffs,), (dcoeffs,) = primals, tangents
    re, im, kind = cubic_roots(coeffs)
    z = re + 1j * jnp.where(kind == ABSENT, 0.0, im)
    a3, a2, a1, _ = (jnp.asarray(c, jnp.float64) for c in coeffs)
    d3, d2, d1, d0 = (jnp.asarray(c, jnp.float64) for c in dcoeffs)
    dp = (3 * a3 * z + 2 * a2) * z + a1
    dz = -(((d3 * z + d2) * z + d1) * z + d0) / jnp.where(dp == 0, jnp.nan, dp)
    present = kind != ABSENT
    d_re = jnp.where(present, jnp.real(dz), 0.0)
    d_im = jnp.where(kind == COMPLEX, jnp.imag(dz), 0.0)
    d_kind = np.zeros(kind.shape, dtype=jax.dtypes.float0)
    return (re, im, kind), (d_re, d_im, d_kind)
