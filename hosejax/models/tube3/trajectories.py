"""Trajectories of the 3-point tube (3.38): its first-order field as a `trajectories.System`."""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from hosejax.integrate.trajectories import Settings, System, solve_system
from hosejax.models.tube3 import equations as tube3
from hosejax.models.tube3.params import M0, V0, A, P, Tube3Params, Z
from hosejax.numerics.polynomial import REAL

__all__ = ["TUBE3", "Groups", "groups", "groups_field", "groups_singular", "solve"]


class Groups(NamedTuple):
    """The groups of (3.38) at one parameter point: A, βZ, V0, P, M0 (`tube3.params`)."""

    a: object
    bZ: object
    v0: object
    pp: object
    m0: object


def groups(p: Tube3Params) -> Groups:
    """The groups of (3.38), computed once per trajectory (the lean solver's `prepare`)."""
    return Groups(A(p), p.beta * Z(p), V0(p), P(p), M0(p))


def groups_field(t, y, g: Groups):
    r"""`tube3.vector_field` from the groups: $[x', x'']$ with $x'' = -F(x, x', 0)/(A + 1 + \beta Z x)$,
    F the left-hand side of (3.38), $V_1$ from (3.39) and $F_0/F_1 = 1 - \tfrac12\beta Z x^2$ (3.14);
    the same expressions as `equations.residual`."""
    del t
    x, xp = y[0], y[1]
    ratio = 1.0 - 0.5 * g.bZ * x**2  # (3.14)
    v1 = g.v0 * ratio + g.bZ * x * xp  # (3.39)
    rest = (
        (g.bZ + 0.5 * g.a + 0.5) * xp**2
        - g.bZ * g.v0 * x * xp
        + 2.0 * v1 * xp
        + 1.5 * v1**2
        - 1.5 * g.v0**2 * ratio * (1.0 + x) ** 2
        + 1.5 * g.pp * x**2
        + g.pp * x
        + 0.5 * g.v0**2 * g.bZ * x * (1.0 + x) ** 3
        - g.m0 * x
    )
    return jnp.stack([xp, -rest / (g.a + 1.0 + g.bZ * x)])


def groups_singular(x, g: Groups):
    """`TUBE3.singular` from the groups: (A + 1 + βZ x)/(A + 1), the coefficient of x'' in (3.38)
    relative to its value at x = 0."""
    return (g.a + 1.0 + g.bZ * x[0]) / (g.a + 1.0)


def _tube3_equilibria(p):
    xs, _, kinds = tube3.equilibria_unstacked(p)
    return jnp.stack([jnp.where(k == REAL, x, jnp.nan) for x, k in zip(xs, kinds, strict=True)])[
        :, None
    ]


#: (3.38) as a first-order system; singular where A + 1 + βZx reaches 0 (see `integrate.trajectories`)
TUBE3 = System(
    dof=1,
    field=tube3.vector_field,
    singular=lambda x, p: tube3.xpp_coefficient(x[0], p) / tube3.xpp_coefficient(0.0, p),
    equilibria=_tube3_equilibria,
    prepare=groups,
    prepared_field=groups_field,
    prepared_singular=groups_singular,
)


def solve(x0, xdot0, p: Tube3Params, settings: Settings) -> dict:
    """One trajectory of (3.38) from $(x_0, x'_0)$; returns x and x' at the saved times, `status`
    (int8, see `hosejax.integrate.trajectories`), `settled_branch` (int8, -1 if none) and `t_end`.
    Pure: vmap it."""
    out = solve_system(TUBE3, x0, xdot0, p, settings)
    return {**out, "x": out["x"][:, 0], "xdot": out["xdot"][:, 0]}
