"""Trajectories of the 3-point tube (3.38): its first-order field as a `trajectories.System`."""

from __future__ import annotations

import jax.numpy as jnp

from hosejax.integrate.trajectories import Settings, System, solve_system
from hosejax.models.tube3 import equations as tube3
from hosejax.models.tube3.params import Tube3Params
from hosejax.numerics.polynomial import REAL

__all__ = ["TUBE3", "solve"]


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
)


def solve(x0, xdot0, p: Tube3Params, settings: Settings) -> dict:
    """One trajectory of (3.38) from $(x_0, x'_0)$; returns x and x' at the saved times, `status`
    (int8, see `hosejax.integrate.trajectories`), `settled_branch` (int8, -1 if none) and `t_end`.
    Pure: vmap it."""
    out = solve_system(TUBE3, x0, xdot0, p, settings)
    return {**out, "x": out["x"][:, 0], "xdot": out["xdot"][:, 0]}
