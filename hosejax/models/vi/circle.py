r"""A particle on the unit circle in a centre potential, thesis §1.1.1, (1.24)-(1.75).

The configuration is $q = (x, y)$ with the holonomic constraint $g(q) = x^2 + y^2 - 1 = 0$ (1.47), and
the potential is centred at $(L, 0)$ (text after (1.71)):

$$
U(x, y) = \tfrac{k}{2}\big((x - L)^2 + y^2\big), \qquad
U(\theta) = \tfrac{k}{2}\big(1 + L^2 - 2L\cos\theta\big) \quad\text{on } r = 1.
$$

The constrained Euler-Lagrange equations of $L = \tfrac m2|\dot q|^2 - U(q) - \lambda g(q)$ (1.24) are
$m\ddot q + \nabla U = -2\lambda q$. Dotting with $q$ and using $q\cdot\ddot q = -|\dot q|^2$ (1.32)
gives, for any $L$,

$$
2\lambda = m|\dot q|^2 - k(1 - Lx),
$$

which for $L = 0$ is (1.33). Substituting back, the first-order field for $Y = (x, y, \dot x, \dot y)$
(1.36) is

$$
\dot Y = \Big(Y_3,\; Y_4,\; \tfrac{kL(1 - Y_1^2) - m|v|^2 Y_1}{m},\;
  \tfrac{-kL Y_1 Y_2 - m|v|^2 Y_2}{m}\Big), \qquad |v|^2 = Y_3^2 + Y_4^2,
$$

which for $L = 0$ is exactly (1.39) (there $m$ and $k$ cancel). In the angle $\theta$ the motion is the
pendulum $m\ddot\theta + kL\sin\theta = 0$ (1.75); for $L = 0$ it is uniform rotation (1.65).
The energy $E = \tfrac m2 |v|^2 + U(q)$ is conserved by the exact flow.

Pure, jittable, vmappable functions of arrays (coordinates on the last axis) and a `CircleParams`
pytree.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from hosejax.model import Parameter, params_repr
from hosejax.models.vi.oscillator import _as_float64, check

__all__ = [
    "CircleParams",
    "potential",
    "lagrangian",
    "constraint",
    "multiplier",
    "field",
    "energy",
    "polar_potential",
    "polar_force",
    "polar_to_xy",
    "xy_to_polar",
]


#: the parameters of the particle on the circle (the pytree checks these ranges)
PARAMETERS = {
    "m": Parameter("m", "mass", "kg", 1.0, 0.0, True),
    "k": Parameter("k", "spring constant", "N/m", 1.0, 0.0),
    "L": Parameter("L", "centre of the potential on the x axis", "m", 0.0),
}


class CircleParams(eqx.Module):
    """Mass `m` > 0, spring constant `k` >= 0 and centre offset `L` (finite) of the potential.

    Float64 arrays (any shape for a batch); invalid values raise `hosejax.errors.ParameterError` at
    construction; fields that are JAX tracers are not checked.
    """

    m: jax.Array = eqx.field(default=1.0, converter=_as_float64)
    k: jax.Array = eqx.field(default=1.0, converter=_as_float64)
    L: jax.Array = eqx.field(default=0.0, converter=_as_float64)

    __repr__ = params_repr  # values, not f64[] (hosejax.model.params_repr)

    def __check_init__(self):
        check(PARAMETERS, self)


def potential(q, p: CircleParams):
    r"""$U = \tfrac k2((x - L)^2 + y^2)$ for $q = (x, y)$ on the last axis."""
    return 0.5 * p.k * ((q[..., 0] - p.L) ** 2 + q[..., 1] ** 2)


def lagrangian(q, qdot, p: CircleParams):
    r"""$L = \tfrac m2|\dot q|^2 - U(q)$: (1.24) without the multiplier term (the constraint is
    imposed separately, see `constraint`)."""
    return 0.5 * p.m * jnp.sum(qdot**2, axis=-1) - potential(q, p)


def constraint(q):
    r"""$g(q) = x^2 + y^2 - 1$ (1.47), with a trailing axis of length 1 (shape (..., 1))."""
    return q[..., 0:1] ** 2 + q[..., 1:2] ** 2 - 1.0


def multiplier(Y, p: CircleParams):
    r"""The continuous multiplier $\lambda = \tfrac12(m|v|^2 - k(1 - Lx))$ ((1.33)/(1.38) for $L = 0$)."""
    v2 = Y[..., 2] ** 2 + Y[..., 3] ** 2
    return 0.5 * (p.m * v2 - p.k * (1.0 - p.L * Y[..., 0]))


def field(Y, p: CircleParams):
    r"""$F(Y)$ for $Y = (x, y, \dot x, \dot y)$: (1.37) with $\lambda$ from `multiplier`, i.e.
    $\ddot x = (kL(1 - x^2) - m|v|^2 x)/m$, $\ddot y = (-kLxy - m|v|^2 y)/m$ ((1.39) when $L = 0$).
    """
    x, y, vx, vy = Y[..., 0], Y[..., 1], Y[..., 2], Y[..., 3]
    mv2 = p.m * (vx**2 + vy**2)
    kL = p.k * p.L
    ax = (kL * (1.0 - x**2) - mv2 * x) / p.m
    ay = (-kL * x * y - mv2 * y) / p.m
    return jnp.stack([vx, vy, ax, ay], axis=-1)


def energy(Y, p: CircleParams):
    r"""$E = \tfrac m2(\dot x^2 + \dot y^2) + U(x, y)$ for $Y = (x, y, \dot x, \dot y)$."""
    return 0.5 * p.m * (Y[..., 2] ** 2 + Y[..., 3] ** 2) + potential(Y[..., :2], p)


def polar_potential(theta, p: CircleParams):
    r"""$U(\theta) = \tfrac k2(1 + L^2 - 2L\cos\theta)$ (text before (1.72))."""
    return 0.5 * p.k * (1.0 + p.L**2 - 2.0 * p.L * jnp.cos(theta))


def polar_force(theta, p: CircleParams):
    r"""$\partial U/\partial\theta = kL\sin\theta$, as in (1.72) and (1.75)."""
    return p.k * p.L * jnp.sin(theta)


def polar_to_xy(theta):
    r"""$(x, y) = (\cos\theta, \sin\theta)$ on a new last axis ($r = 1$)."""
    return jnp.stack([jnp.cos(theta), jnp.sin(theta)], axis=-1)


def xy_to_polar(q):
    r"""$\theta = \operatorname{atan2}(y, x)$ in $(-\pi, \pi]$ (unwrap it for a continuous angle)."""
    return jnp.arctan2(q[..., 1], q[..., 0])
