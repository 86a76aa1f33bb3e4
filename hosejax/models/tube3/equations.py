r"""The 3-point stretching tube of thesis §3: eq. (3.38) with the volume law (3.39).

Three points on a line: $r_0 = 0$ fixed, $r_1 = h(1 + x)$ free, $r_2 = r_1 + h$ rigidly attached (3.8).
With $\tau = t/T$ and $' = d/d\tau$ the linear-momentum law (3.19), divided by $\rho F_1 h$, reads (3.38)

$$
F(x, x', x'') = (A + 1 + \beta Z x)\,x'' + (\beta Z + \tfrac12 A + \tfrac12)\,x'^2 - \beta Z V_0\,x x'
  + 2 V_1 x' + \tfrac32 V_1^2 - \tfrac32 V_0^2 \tfrac{F_0}{F_1}(1+x)^2 + \tfrac32 P x^2 + P x
  + \tfrac12 V_0^2 \beta Z x (1+x)^3 - M_0 x = 0,
$$

with $F_0/F_1 = 1 - \tfrac12\beta Z x^2$ (3.14) and $V_1 = V_0 F_0/F_1 + \beta Z x x'$ (3.39). The groups
$A, Z, V_0, P, M_0$ are in `hosejax.models.tube3.params`. $F$ is affine in $x''$, with coefficient
$A + 1 + \beta Z x$; where that vanishes ($x = -(A+1)/(\beta Z)$, about $-69.7$ for (3.49)) the equation
is singular.

Steady states ($x' = x'' = 0$): $F(x, 0, 0) = x\,p(x)$ with the cubic (3.45)

$$
p(x) = \tilde Z(\tfrac34\beta Z + \tfrac52)x^3 + 6\tilde Z x^2 + \tfrac32(P - V_0^2 + \tilde Z)x
       + (P + \tilde Z - M_0 - 3V_0^2).
$$

Everything here is a pure function of arrays and a `Tube3Params` pytree: jit it, vmap it, differentiate
it. Nothing here does I/O or validation.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from hosejax.models.tube3.params import M0, V0, A, P, Tube3Params, Z, Z_tilde
from hosejax.numerics import polynomial
from hosejax.numerics.columns import stack_columns
from hosejax.numerics.stability import characteristic_coefficient_terms

__all__ = [
    "N_BRANCHES",
    "N_MODES",
    "area_ratio",
    "V1",
    "residual",
    "xpp_coefficient",
    "vector_field",
    "steady_state_residual",
    "cubic_coefficients",
    "cubic_coefficient_terms",
    "discriminant",
    "Equilibria",
    "equilibria",
    "Analysis",
    "analyze",
    "analyze_unstacked",
    "analyze_batch",
    "branch_stability",
    "equilibria_unstacked",
]

#: Branch 0 is x = 0; branches 1-3 are the roots of the cubic (3.45), by descending real part.
N_BRANCHES = 4
#: Two characteristic roots per equilibrium (a second-order scalar equation).
N_MODES = 2


def area_ratio(x, p: Tube3Params):
    r"""$F_0/F_1 = 1 - \tfrac12 \beta Z x^2$, from the area law (3.13)-(3.14)."""
    return 1.0 - 0.5 * p.beta * Z(p) * x**2


def V1(x, xp, p: Tube3Params):
    r"""Scaled outflow velocity $V_1 = V_0 F_0/F_1 + \beta Z x x'$, the volume law (3.39)."""
    return V0(p) * area_ratio(x, p) + p.beta * Z(p) * x * xp


def residual(x, xp, xpp, p: Tube3Params):
    """The left-hand side F(x, x', x''; p) of the equation of motion (3.38), with V1 from (3.39)."""
    bZ = p.beta * Z(p)
    a = A(p)
    v0 = V0(p)
    v1 = V1(x, xp, p)
    pp = P(p)
    return (
        (a + 1.0 + bZ * x) * xpp
        + (bZ + 0.5 * a + 0.5) * xp**2
        - bZ * v0 * x * xp
        + 2.0 * v1 * xp
        + 1.5 * v1**2
        - 1.5 * v0**2 * area_ratio(x, p) * (1.0 + x) ** 2
        + 1.5 * pp * x**2
        + pp * x
        + 0.5 * v0**2 * bZ * x * (1.0 + x) ** 3
        - M0(p) * x
    )


def xpp_coefficient(x, p: Tube3Params):
    r"""The coefficient $A + 1 + \beta Z x$ of $x''$ in (3.38); the equation is singular where it is 0."""
    return A(p) + 1.0 + p.beta * Z(p) * x


def vector_field(t, y, p: Tube3Params):
    r"""First-order form of (3.38) for time integration, in diffrax's `f(t, y, args)` convention.

    `y = [x, x']` (time $\tau = t/T$); returns `[x', x'']` with
    $x'' = -F(x, x', 0) / (A + 1 + \beta Z x)$ (F is affine in $x''$). Where the coefficient vanishes the
    result is infinite: callers integrating in time must detect that (a singular trajectory).
    """
    del t
    x, xp = y[0], y[1]
    xpp = -residual(x, xp, 0.0, p) / xpp_coefficient(x, p)
    return jnp.stack([xp, xpp])


def steady_state_residual(x, p: Tube3Params):
    """F(x, 0, 0; p), the steady-state equation (3.41)."""
    return residual(x, 0.0, 0.0, p)


def cubic_coefficient_terms(p: Tube3Params):
    r"""The coefficients $(a_3, a_2, a_1, a_0)$ of the steady-state cubic (3.45), as a tuple."""
    zt = Z_tilde(p)
    v0sq = V0(p) ** 2
    pp = P(p)
    return (
        zt * (0.75 * p.beta * Z(p) + 2.5),
        6.0 * zt,
        1.5 * (pp - v0sq + zt),
        pp + zt - M0(p) - 3.0 * v0sq,
    )


def cubic_coefficients(p: Tube3Params):
    r"""Coefficients $(a_3, a_2, a_1, a_0)$ of the steady-state cubic (3.45), as an array of shape (4,)."""
    return jnp.stack(cubic_coefficient_terms(p))


def discriminant(p: Tube3Params):
    """Discriminant of the cubic (3.45): it changes sign at every saddle-node bifurcation (3.47)-(3.48)."""
    return polynomial.cubic_discriminant(cubic_coefficients(p))


class Equilibria(NamedTuple):
    """The four steady states of (3.38) at one parameter point (leading batch axes under vmap).

    - `x`: (4,) real part; branch 0 is x = 0, branches 1-3 the cubic's roots by descending real part;
    - `x_imag`: (4,) imaginary part (0 for real roots, NaN for absent ones);
    - `kind`: (4,) int, `polynomial.REAL` / `COMPLEX` / `ABSENT` (absent: u0 = 0, where (3.45)
      degenerates to a linear equation with a single root).
    """

    x: jax.Array
    x_imag: jax.Array
    kind: jax.Array

    @property
    def is_real(self):
        return self.kind == polynomial.REAL


def equilibria_unstacked(p: Tube3Params, fence=None):
    """The four equilibria as tuples of scalars, (x, x_imag, kind), each a 4-tuple by branch.

    `fence`: an optional runtime-true, unbatched boolean for sweep kernels (see `_fence`); with it the
    roots are the same but not differentiable."""
    coeffs = cubic_coefficient_terms(p)
    if fence is None:
        re, im, kind = polynomial.cubic_roots_unstacked(*coeffs)
    else:
        re, im, kind = polynomial.cubic_roots_unstacked_fenced(*coeffs, fence)
    zero = jnp.zeros_like(re[0])
    return (zero, *re), (zero, *im), (jnp.int8(polynomial.REAL), *kind)


@jax.jit
def equilibria(p: Tube3Params) -> Equilibria:
    """All four equilibria of (3.38): x = 0 and the three roots of the cubic (3.45)."""
    # the barrier stores the scalars before stacking; otherwise XLA recomputes them per element
    x, x_imag, kind = jax.lax.optimization_barrier(equilibria_unstacked(p))
    return Equilibria(jnp.stack(x), jnp.stack(x_imag), jnp.stack(kind))


class Analysis(NamedTuple):
    r"""Equilibria and their linear stability at one parameter point (per branch, see `Equilibria`).

    - `x`, `x_imag`, `kind`: as in `Equilibria`;
    - `coeffs`: (4, 3) the coefficients $(c_2, c_1, c_0)$ of $c_2 r^2 + c_1 r + c_0 = 0$ (3.50), i.e.
      $\partial F/\partial x''$, $\partial F/\partial x'$, $\partial F/\partial x$ at $(x_0, 0, 0)$ by
      automatic differentiation (NaN for non-real branches);
    - `eig_re`, `eig_im`: (4, 2) the characteristic roots r, by descending real part;
    - `stable`: (4,) int8: 1 if both Re r < 0, 0 if not, -1 if the branch is not a real equilibrium.
    """

    x: jax.Array
    x_imag: jax.Array
    kind: jax.Array
    coeffs: jax.Array
    eig_re: jax.Array
    eig_im: jax.Array
    stable: jax.Array


def _fence(tree, flag):
    """Store `tree` before it is used again, when `flag` is a runtime-true, unbatched predicate.

    XLA's CPU fusion copies cheap-looking producers into each consumer, so under `vmap` the roots of
    (3.45), used by every later expression, are recomputed many times over; see
    `hosejax.numerics.polynomial.fence`. `flag=None` turns the fence off.
    """
    return polynomial.fence(tree, flag)


def branch_stability(x, x_imag, kind, p: Tube3Params, fence=None) -> dict:
    """Linear stability (3.50) of one branch: coefficients (c2, c1, c0), the two roots and the flag.

    Written for one branch; `analyze` vmaps it over the four branches, `analyze_unstacked` unrolls it.
    `fence`: see `_fence` (stores the coefficients and the roots once each).
    """
    del x_imag
    real = kind == polynomial.REAL
    # evaluate somewhere harmless for non-real branches
    c = _fence(characteristic_coefficient_terms(residual, jnp.where(real, x, 0.0), p), fence)
    r1, i1, r2, i2 = _fence(polynomial.quadratic_roots_unstacked(*c, fence), fence)

    def only_real(v):
        return jnp.where(real, v, jnp.nan)

    stable = ((r1 < 0) & (r2 < 0)).astype(jnp.int8)
    return {
        "coeffs": tuple(only_real(ci) for ci in c),
        "eig_re": (only_real(r1), only_real(r2)),
        "eig_im": (only_real(i1), only_real(i2)),
        "stable": jnp.where(real, stable, jnp.int8(-1)),
    }


def analyze_unstacked(p: Tube3Params, fence=None) -> dict:
    """`analyze` as nested tuples of scalars (branch, then coefficient or mode): the fast form for
    batched kernels, where small stacked vectors cost more than the arithmetic. `fence`: an optional
    runtime-true, unbatched boolean (e.g. `fixed.h > 0` in a sweep kernel) that keeps XLA from
    recomputing shared intermediate results (see `_fence`); the values are the same."""
    xs, ims, kinds = _fence(equilibria_unstacked(p, fence), fence)
    per_branch = [
        branch_stability(x, im, k, p, fence) for x, im, k in zip(xs, ims, kinds, strict=True)
    ]
    out = {"x": xs, "x_imag": ims, "kind": kinds}
    for key in ("coeffs", "eig_re", "eig_im", "stable"):
        out[key] = tuple(b[key] for b in per_branch)
    return out


@jax.jit
def analyze(p: Tube3Params) -> Analysis:
    """Equilibria of (3.38) and the linear stability (3.50) of each, by autodiff of `residual`.

    For one parameter point; for large batches `analyze_batch` is much faster than `jax.vmap(analyze)`.
    """
    eq = equilibria(p)
    b = jax.vmap(branch_stability, in_axes=(0, 0, 0, None))(eq.x, eq.x_imag, eq.kind, p)
    return Analysis(
        eq.x,
        eq.x_imag,
        eq.kind,
        jnp.stack(b["coeffs"], axis=-1),
        jnp.stack(b["eig_re"], axis=-1),
        jnp.stack(b["eig_im"], axis=-1),
        b["stable"],
    )


@jax.jit
def _analyze_columns(p: Tube3Params):
    return jax.vmap(lambda q: analyze_unstacked(q, fence=p.h[0] > 0))(p)


@jax.jit
def _assemble(cols):
    return Analysis(*(stack_columns(cols[k]) for k in Analysis._fields))


def analyze_batch(p: Tube3Params) -> Analysis:
    """`analyze` for a batch of parameter points of any shape (fields broadcast together).

    Returns an `Analysis` whose arrays have the batch shape in front. Use this rather than
    `jax.vmap(analyze)` for large batches: it computes unstacked columns and stacks them in a separate
    XLA computation, which on the CPU is about 10x faster (XLA would otherwise recompute the solve for
    each element of the stacked per-branch arrays).
    """
    p = p.broadcast()
    shape = jnp.shape(p.u0)
    flat = jax.tree.map(lambda a: jnp.reshape(a, (-1,)), p)
    out = _assemble(_analyze_columns(flat))
    return Analysis(*(jnp.reshape(a, shape + a.shape[1:]) for a in out))
