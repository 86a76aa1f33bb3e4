r"""The 3-point stretching tube of thesis §3: eq. (3.38) with the volume law (3.39).

Three points on a line: $r_0 = 0$ fixed, $r_1 = h(1 + x)$ free, $r_2 = r_1 + h$ rigidly attached (3.8).
With $\tau = t/T$ and $' = d/d\tau$ the linear-momentum law (3.19), divided by $\rho F_1 h$, reads (3.38)

$$
F(x, x', x'') = (A + 1 + \beta Z x)\,x'' + (\beta Z + \tfrac12 A + \tfrac12)\,x'^2 - \beta Z V_0\,x x'
  + 2 V_1 x' + \tfrac32 V_1^2 - \tfrac32 V_0^2 \tfrac{F_0}{F_1}(1+x)^2 + \tfrac32 P x^2 + P x
  + \tfrac12 V_0^2 \beta Z x (1+x)^3 - M_0 x = 0,
$$

with $F_0/F_1 = 1 - \tfrac12\beta Z x^2$ (3.14) and $V_1 = V_0 F_0/F_1 + \beta Z x x'$ (3.39). The groups
$A, Z, V_0, P, M_0$ are in `hosejax.params`. $F$ is affine in $x''$, with coefficient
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

from hosejax.analysis import polynomial
from hosejax.analysis.stability import characteristic_coefficients, characteristic_roots
from hosejax.params import M0, V0, A, P, Tube3Params, Z, Z_tilde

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
    "discriminant",
    "Equilibria",
    "equilibria",
    "Analysis",
    "analyze",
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


def cubic_coefficients(p: Tube3Params):
    r"""Coefficients $(a_3, a_2, a_1, a_0)$ of the steady-state cubic (3.45), as an array of shape (4,)."""
    zt = Z_tilde(p)
    v0sq = V0(p) ** 2
    pp = P(p)
    return jnp.stack(
        [
            zt * (0.75 * p.beta * Z(p) + 2.5),
            6.0 * zt,
            1.5 * (pp - v0sq + zt),
            pp + zt - M0(p) - 3.0 * v0sq,
        ]
    )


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


@jax.jit
def equilibria(p: Tube3Params) -> Equilibria:
    """All four equilibria of (3.38): x = 0 and the three roots of the cubic (3.45)."""
    re, im, kind = polynomial.cubic_roots(cubic_coefficients(p))
    zero = jnp.zeros(1)
    return Equilibria(
        x=jnp.concatenate([zero, re]),
        x_imag=jnp.concatenate([zero, im]),
        kind=jnp.concatenate([jnp.array([polynomial.REAL]), kind]),
    )


class Analysis(NamedTuple):
    """Equilibria and their linear stability at one parameter point (per branch, see `Equilibria`).

    - `x`, `x_imag`, `kind`: as in `Equilibria`;
    - `coeffs`: (4, 3) the coefficients $(c_2, c_1, c_0)$ of $c_2 r^2 + c_1 r + c_0 = 0$ (3.50), i.e.
      $\\partial F/\\partial x''$, $\\partial F/\\partial x'$, $\\partial F/\\partial x$ at $(x_0, 0, 0)$ by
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


@jax.jit
def analyze(p: Tube3Params) -> Analysis:
    """Equilibria of (3.38) and the linear stability (3.50) of each, by autodiff of `residual`."""
    eq = equilibria(p)
    real = eq.is_real
    x0 = jnp.where(real, eq.x, 0.0)  # evaluate somewhere harmless for non-real branches
    coeffs = jax.vmap(lambda x: characteristic_coefficients(residual, x, p))(x0)
    roots = jax.vmap(characteristic_roots)(coeffs)
    coeffs = jnp.where(real[:, None], coeffs, jnp.nan)
    eig_re = jnp.where(real[:, None], jnp.real(roots), jnp.nan)
    eig_im = jnp.where(real[:, None], jnp.imag(roots), jnp.nan)
    stable = jnp.where(real, jnp.all(eig_re < 0, axis=1).astype(jnp.int8), jnp.int8(-1))
    return Analysis(eq.x, eq.x_imag, eq.kind, coeffs, eig_re, eig_im, stable.astype(jnp.int8))
