r"""Closed-form roots of quadratics and cubics, jittable and vmappable, in float64 real arithmetic.

The steady states of the 3-point tube are the roots of the cubic (3.45) and its characteristic equation
(3.50) is a quadratic. Both are solved here in closed form (no data-dependent iteration counts, so they
vectorize), in real arithmetic only (complex128 and sorting are several times slower on the CPU), with
the standard safeguards:

* quadratics use the cancellation-free form $q = -\tfrac12(b + \operatorname{sgn}(b)\sqrt{b^2-4ac})$,
  $r_1 = q/a$, $r_2 = c/q$;
* cubics are made monic and depressed, then solved by the trigonometric form (three real roots) or
  Cardano's formula with the cancellation-free choice of cube root (one real root). Every real root is
  polished by two Newton steps on the monic polynomial, each kept only if it lowers $|p|$; a complex
  pair comes from the polished real root $r$ by Vieta: sum $-b - r$, product $-d/r$.

Away from multiple roots this gives roots to about 1e-15 relative. Near a double root at relative
distance $\delta$ in a parameter, the roots themselves are ill-conditioned: any float64 method (this one
and `numpy.roots` alike) is good to about $0.2\,\varepsilon/\sqrt\delta$ relative (docs: the 3-point tube).

Root *kinds* are small integer codes so that batched code never raises: `REAL` (0), `COMPLEX` (1),
`ABSENT` (2, a root lost because the leading coefficient vanishes).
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
    "quadratic_roots_real",
    "quadratic_roots_unstacked",
    "cubic_roots",
    "cubic_roots_unstacked",
    "cubic_roots_unstacked_fenced",
    "fence",
    "cubic_discriminant",
    "cubic_double_root",
    "polyval3",
]


def _sign_nonneg(v):
    """+1 for v >= 0, -1 otherwise (never 0, unlike `jnp.sign`)."""
    return jnp.where(v >= 0, 1.0, -1.0)


def quadratic_roots_unstacked(a, b, c, flag=None):
    """(re1, im1, re2, im2) of a r^2 + b r + c = 0; see `quadratic_roots_real`. `flag`: see `fence`
    (for sweep kernels: the same values, computed once for the four outputs)."""
    a, b, c = (jnp.asarray(v, jnp.float64) for v in (a, b, c))
    disc = b * b - 4.0 * a * c
    real_case = disc >= 0
    q = -0.5 * (b + _sign_nonneg(b) * jnp.sqrt(jnp.where(real_case, disc, 0.0)))
    a_ok, q_ok = a != 0, q != 0
    safe_a = jnp.where(a_ok, a, 1.0)
    # real roots q/a and c/q; q = 0 only if b = 0 and ac = 0, i.e. the double root 0 when a != 0
    r_a = jnp.where(a_ok, q / safe_a, jnp.nan)
    r_b = jnp.where(q_ok, c / jnp.where(q_ok, q, 1.0), jnp.where(a_ok, 0.0, jnp.nan))
    # complex pair (disc < 0 implies a != 0)
    pair_re = -b / (2.0 * safe_a)
    pair_im = jnp.sqrt(jnp.where(real_case, 0.0, -disc)) / (2.0 * jnp.abs(safe_a))
    real_case, r_a, r_b, pair_re, pair_im = fence((real_case, r_a, r_b, pair_re, pair_im), flag)
    hi = jnp.where(jnp.isnan(r_a), r_b, jnp.where(jnp.isnan(r_b), r_a, jnp.maximum(r_a, r_b)))
    lo = jnp.where(jnp.isnan(r_a) | jnp.isnan(r_b), jnp.nan, jnp.minimum(r_a, r_b))
    return (
        jnp.where(real_case, hi, pair_re),
        jnp.where(real_case, 0.0, pair_im),
        jnp.where(real_case, lo, pair_re),
        jnp.where(real_case, 0.0, -pair_im),
    )


def quadratic_roots_real(a, b, c):
    r"""Roots of $a r^2 + b r + c = 0$ as (re (2,), im (2,)), by descending real part.

    A complex pair puts the positive imaginary part first. When $a = 0$ the root lost to infinity is
    NaN (its sign depends on the side from which $a \to 0$) and is put last; when $a = b = 0$ both are
    NaN.
    """
    re1, im1, re2, im2 = quadratic_roots_unstacked(a, b, c)
    return jnp.stack([re1, re2]), jnp.stack([im1, im2])


def quadratic_roots(a, b, c):
    r"""Roots of $a r^2 + b r + c = 0$ as complex128 of shape (2,); see `quadratic_roots_real`."""
    re, im = quadratic_roots_real(a, b, c)
    return re + 1j * im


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


def _newton_polish(b, c, d, xs, iterations=2):
    """Newton steps on the monic x^3 + b x^2 + c x + d for each x in `xs`, each step kept only if it
    lowers |p|."""
    for _ in range(iterations):  # unrolled: cheap to trace, and fast eagerly
        new = []
        for x in xs:
            px = ((x + b) * x + c) * x + d
            dpx = (3.0 * x + 2.0 * b) * x + c
            ok = dpx != 0
            x_new = x - px / jnp.where(ok, dpx, 1.0)
            p_new = ((x_new + b) * x_new + c) * x_new + d
            new.append(jnp.where(ok & (jnp.abs(p_new) <= jnp.abs(px)), x_new, x))
        xs = new
    return xs


def _sort3_desc(x0, x1, x2):
    """Sorting network for three values, largest first."""
    x0, x1 = jnp.maximum(x0, x1), jnp.minimum(x0, x1)
    x1, x2 = jnp.maximum(x1, x2), jnp.minimum(x1, x2)
    x0, x1 = jnp.maximum(x0, x1), jnp.minimum(x0, x1)
    return x0, x1, x2


def fence(tree, flag):
    """Store `tree` before it is used again, when `flag` is a runtime-true, unbatched predicate.

    XLA's CPU fusion copies cheap-looking producers into each consumer, so under `vmap` a value used by
    many later expressions (the roots of a cubic, a cosine) is recomputed in each of them. A conditional
    on a value XLA cannot see at compile time is a boundary it does not fuse across
    (`optimization_barrier` is not). The other branch adds 0.0 (so it cannot be merged with the first)
    and is never taken for a true flag. `flag=None` turns the fence off. The values are unchanged.
    """
    if flag is None:
        return tree
    leaves, treedef = jax.tree.flatten(tree)
    dtypes = [jnp.result_type(a) for a in leaves]
    # integers and booleans go through as float64 (exactly): an output that is the same in both
    # branches would be hoisted out of the conditional, and recomputed in every consumer again
    floats = [
        a if jnp.issubdtype(d, jnp.floating) else jnp.asarray(a, jnp.float64)
        for a, d in zip(leaves, dtypes, strict=True)
    ]
    floats = jax.lax.cond(flag, lambda v: v, lambda v: [a + 0.0 for a in v], floats)
    out = [
        a if jnp.issubdtype(d, jnp.floating) else a.astype(d)
        for a, d in zip(floats, dtypes, strict=True)
    ]
    return jax.tree.unflatten(treedef, out)


def _cubic_nondegenerate(a3, a2, a1, a0, flag=None):
    """Sorted roots of a cubic with a3 != 0 (only used where a3 != 0), as scalars.

    Returns ((re0, re1, re2), (im0, im1, im2), three_real). Everything stays scalar per point: under
    `vmap` small stacked vectors cost layout shuffles that are several times slower on the CPU than the
    arithmetic itself. `flag`: see `fence` (stores the transcendental values and the polished roots).
    """
    a3s = jnp.where(a3 == 0, 1.0, a3)
    b, c, d = a2 / a3s, a1 / a3s, a0 / a3s
    shift = b / 3.0
    p = c - b * b / 3.0
    q = 2.0 * b**3 / 27.0 - b * c / 3.0 + d
    three_real = (4.0 * p**3 + 27.0 * q * q) <= 0  # monic discriminant -(4p^3 + 27q^2) >= 0

    # three real roots: trigonometric form (p < 0; p = 0 here is a triple root at -shift)
    p_neg = jnp.where(p < 0, p, -1.0)
    m = 2.0 * jnp.sqrt(-p_neg / 3.0)
    theta = jnp.arccos(jnp.clip(3.0 * q / (p_neg * m), -1.0, 1.0)) / 3.0
    # cos(theta - 2 pi k / 3) from one cosine: theta is in [0, pi/3], so sin(theta) = sqrt(1 - cos^2)
    # (each float64 cos costs as much as ~10 multiplications on the CPU; the polish below absorbs
    # the rounding, which near a double root is of the same order as that of theta itself)
    cos_t = jnp.cos(theta)
    half_sin = 0.5 * jnp.sqrt(3.0) * jnp.sqrt(jnp.maximum(1.0 - cos_t * cos_t, 0.0))
    # one real root: Cardano with the cancellation-free choice of cube root
    half_q = 0.5 * q
    rad = jnp.sqrt(jnp.maximum(half_q * half_q + p**3 / 27.0, 0.0))
    big = -_sign_nonneg(half_q) * jnp.cbrt(jnp.abs(half_q) + rad)
    b, c, d, p, shift, m, cos_t, half_sin, big, three_real = fence(
        (b, c, d, p, shift, m, cos_t, half_sin, big, three_real), flag
    )

    unit = (cos_t, -0.5 * cos_t + half_sin, -0.5 * cos_t - half_sin)
    tri = [jnp.where(p < 0, m * u, 0.0) - shift for u in unit]
    small = jnp.where(big == 0, 0.0, -p / (3.0 * jnp.where(big == 0, 1.0, big)))
    *tri, real = fence(_newton_polish(b, c, d, [*tri, big + small - shift], iterations=1), flag)
    r0, r1, r2 = _sort3_desc(*tri)
    # the pair from Vieta on the polished real root: sum -b - r, product -d / r (or c + r(b + r))
    pair_re = 0.5 * (-b - real)
    pair_prod = jnp.where(real != 0, -d / jnp.where(real != 0, real, 1.0), c + real * (b + real))
    pair_im = jnp.sqrt(jnp.maximum(pair_prod - pair_re * pair_re, 0.0))
    first = real >= pair_re  # the real root has the largest real part
    re = (
        jnp.where(three_real, r0, jnp.where(first, real, pair_re)),
        jnp.where(three_real, r1, pair_re),
        jnp.where(three_real, r2, jnp.where(first, pair_re, real)),
    )
    im = (
        jnp.where(three_real, 0.0, jnp.where(first, 0.0, pair_im)),
        jnp.where(three_real, 0.0, jnp.where(first, pair_im, -pair_im)),
        jnp.where(three_real, 0.0, jnp.where(first, -pair_im, 0.0)),
    )
    return re, im, three_real


def _kind(im):
    return jnp.where(im == 0, jnp.int8(REAL), jnp.int8(COMPLEX))


@jax.custom_jvp
def cubic_roots_unstacked(a3, a2, a1, a0):
    r"""The roots of $a_3x^3 + a_2x^2 + a_1x + a_0$ as scalars: ((re0, re1, re2), (im0, im1, im2),
    (kind0, kind1, kind2)), by descending real part; see `cubic_roots`. This is the fast form for
    batched kernels (no small stacked vectors); `cubic_roots` stacks it."""
    return _cubic_roots(a3, a2, a1, a0)


def cubic_roots_unstacked_fenced(a3, a2, a1, a0, flag):
    """`cubic_roots_unstacked` (the same values) with fusion fences (see `fence`) for sweep kernels:
    `flag` is a runtime-true, unbatched boolean. Not differentiable (no implicit-function rule)."""
    return _cubic_roots(a3, a2, a1, a0, flag)


def _cubic_roots(a3, a2, a1, a0, flag=None):
    a3, a2, a1, a0 = (jnp.asarray(v, jnp.float64) for v in (a3, a2, a1, a0))
    re3, im3, _ = _cubic_nondegenerate(a3, a2, a1, a0, flag)
    k3 = tuple(_kind(i) for i in im3)

    # degree 2 (a3 == 0): the quadratic's roots, then one absent root
    q_re0, q_im0, q_re1, q_im1 = quadratic_roots_unstacked(a2, a1, a0)
    # degree 1 (a3 == a2 == 0): one root; degree 0: none
    lin = jnp.where(a1 == 0, jnp.nan, -a0 / jnp.where(a1 == 0, 1.0, a1))

    deg3 = a3 != 0
    deg2 = (~deg3) & (a2 != 0)
    nan = jnp.full_like(a3, jnp.nan)
    re = (
        jnp.where(deg3, re3[0], jnp.where(deg2, q_re0, lin)),
        jnp.where(deg3, re3[1], jnp.where(deg2, q_re1, nan)),
        jnp.where(deg3, re3[2], nan),
    )
    im = (
        jnp.where(deg3, im3[0], jnp.where(deg2, q_im0, 0.0)),
        jnp.where(deg3, im3[1], jnp.where(deg2, q_im1, nan)),
        jnp.where(deg3, im3[2], nan),
    )
    kind = tuple(
        jnp.where(jnp.isnan(r), jnp.int8(ABSENT), jnp.where(deg3, k, _kind(i)))
        for r, i, k in zip(re, im, k3, strict=True)
    )
    im = tuple(jnp.where(k == ABSENT, jnp.nan, i) for i, k in zip(im, kind, strict=True))
    return re, im, kind


@cubic_roots_unstacked.defjvp
def _cubic_roots_jvp(primals, tangents):
    # implicit function theorem: dz = -(da3 z^3 + da2 z^2 + da1 z + da0) / p'(z)
    a3, a2, a1, _ = (jnp.asarray(v, jnp.float64) for v in primals)
    d3, d2, d1, d0 = (jnp.asarray(v, jnp.float64) for v in tangents)
    re, im, kind = cubic_roots_unstacked(*primals)
    d_re, d_im = [], []
    for r, i, k in zip(re, im, kind, strict=True):
        z = r + 1j * jnp.where(k == ABSENT, 0.0, i)
        dp = (3 * a3 * z + 2 * a2) * z + a1
        dz = -(((d3 * z + d2) * z + d1) * z + d0) / jnp.where(dp == 0, jnp.nan, dp)
        d_re.append(jnp.where(k != ABSENT, jnp.real(dz), 0.0))
        d_im.append(jnp.where(k == COMPLEX, jnp.imag(dz), 0.0))
    d_kind = tuple(np.zeros(jnp.shape(k), dtype=jax.dtypes.float0) for k in kind)
    return (re, im, kind), (tuple(d_re), tuple(d_im), d_kind)


def cubic_roots(coeffs):
    r"""All roots of $a_3x^3 + a_2x^2 + a_1x + a_0$, ordered by descending real part.

    **Arguments:** `coeffs` — an array of shape (4,): $(a_3, a_2, a_1, a_0)$, float64.

    **Returns:** `(re, im, kind)`, each of shape (3,): real and imaginary parts, and the root kinds
    (int8) `REAL`/`COMPLEX`/`ABSENT`. A complex pair (equal real parts) puts the positive imaginary part
    first, and its imaginary parts are exactly opposite. If $a_3 = 0$ the polynomial has lower degree
    and the missing roots are `ABSENT` (NaN), put last.

    Differentiable: the derivative of a simple root $z$ is given by the implicit function theorem,
    $dz = -\sum_k da_k z^k / p'(z)$ (never by differentiating the closed form), so `jax.grad` of an
    equilibrium with respect to the model parameters is exact; it is infinite at a double root (a fold).
    """
    re, im, kind = cubic_roots_unstacked(*(coeffs[i] for i in range(4)))
    return jnp.stack(re), jnp.stack(im), jnp.stack(kind)
