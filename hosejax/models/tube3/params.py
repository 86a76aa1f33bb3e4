"""Parameters of the 3-point stretching tube (thesis §3) and their derived groups.

`Tube3Params` is a small immutable pytree (an `equinox.Module`): every field is a float64 array leaf, so
a jitted function of it is traced once and re-used for any parameter values (a sweep never recompiles),
and `jax.vmap` batches over any field.

Units: any consistent system; in SI the fields are

| name  | meaning                                                   | SI unit  | thesis (3.49) |
|-------|-----------------------------------------------------------|----------|---------------|
| h     | rest length of one segment (space step)                   | m        | 0.1           |
| T     | time scale, tau = t / T                                   | s        | 1             |
| mu0   | pressure multiplier (Lagrange multiplier) at the inlet    | Pa       | 1             |
| rho   | fluid density                                             | kg/m^3   | 11            |
| F1    | undeformed cross-sectional area (F_a of (3.13))           | m^2      | 2             |
| alpha | linear density of the tube                                | kg/m     | 1             |
| beta  | area loss per squared stretch, F = F1 - beta/2 |k - h|^2  | 1        | 3             |
| xi    | stretch stiffness                                         | N        | 1             |
| u0    | inflow fluid velocity relative to the tube                | m/s      | 0.5 (3.40)    |

Validation happens at the boundary (the constructor, the CLI, configs), never inside jitted code: a
field that is a JAX tracer is not checked.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp

__all__ = [
    "PARAMETER_NAMES",
    "PARAMETER_INFO",
    "PARAMETERS",
    "THESIS_DEFAULTS",
    "ParameterError",
    "Tube3Params",
    "A",
    "Z",
    "V0",
    "P",
    "Z_tilde",
    "M0",
]


from hosejax.errors import ParameterError  # noqa: E402  (re-exported)
from hosejax.model import Parameter, check_parameters, params_repr  # noqa: E402

#: The thesis's parameters (3.49), with u0 = 0.5 as in (3.40).
THESIS_DEFAULTS: dict[str, float] = {
    "h": 0.1,
    "T": 1.0,
    "mu0": 1.0,
    "rho": 11.0,
    "F1": 2.0,
    "alpha": 1.0,
    "beta": 3.0,
    "xi": 1.0,
    "u0": 0.5,
}

PARAMETER_NAMES: tuple[str, ...] = tuple(THESIS_DEFAULTS)

#: name -> (description, SI unit, valid range as text, lower bound, lower bound strict?)
PARAMETER_INFO: dict[str, tuple[str, str, str, float | None, bool]] = {
    "h": ("rest length of one segment", "m", "> 0", 0.0, True),
    "T": ("time scale (tau = t/T)", "s", "> 0", 0.0, True),
    "mu0": ("inlet pressure multiplier", "Pa", "any finite value", None, False),
    "rho": ("fluid density", "kg/m^3", "> 0", 0.0, True),
    "F1": ("undeformed cross-sectional area", "m^2", "> 0", 0.0, True),
    "alpha": ("linear density of the tube", "kg/m", ">= 0", 0.0, False),
    "beta": ("area loss per squared stretch", "1", "> 0", 0.0, True),
    "xi": ("stretch stiffness", "N", ">= 0", 0.0, False),
    "u0": ("inflow fluid velocity", "m/s", "any finite value", None, False),
}


#: the parameters as declared for the model interface (`hosejax.model.Parameter`)
PARAMETERS: dict[str, Parameter] = {
    name: Parameter(name, info[0], info[1], THESIS_DEFAULTS[name], info[3], info[4])
    for name, info in PARAMETER_INFO.items()
}


def _as_float64(value):
    try:
        return jnp.asarray(value, dtype=jnp.float64)
    except (TypeError, ValueError):
        return value  # not a number: `check_parameter` reports it with the parameter's name


def check_parameter(name: str, value) -> None:
    """Raise `ParameterError` unless every element of `value` is valid for parameter `name` (its
    `Parameter` in `PARAMETERS`). Tracers (values inside `jit`/`vmap`) are not checked: validation
    belongs at the boundary."""
    check_parameters(PARAMETERS, name, value)


def _check_names(names) -> None:
    unknown = sorted(set(names) - set(PARAMETER_NAMES))
    if unknown:
        raise ParameterError(
            f"unknown parameter(s) {', '.join(map(repr, unknown))}; "
            f"the parameters are: {', '.join(PARAMETER_NAMES)}"
        )


def _field(name: str):
    return eqx.field(default=THESIS_DEFAULTS[name], converter=_as_float64)


class Tube3Params(eqx.Module):
    """Parameters of the 3-point stretching tube, eq. (3.38), defaults (3.49) with u0 = 0.5 (3.40).

    Every field is a float64 array (a scalar for one point, any shape for a batch). Construct with
    keywords; out-of-range or non-finite values raise `ParameterError` naming the parameter:
    h, T, rho, F1, beta must be > 0; alpha, xi must be >= 0; mu0 and u0 may be any finite value.

    !!! Example
        >>> p = Tube3Params(u0=0.3)
        >>> p2 = p.replace(xi=2.0)        # a new, validated point
    """

    h: jax.Array = _field("h")
    T: jax.Array = _field("T")
    mu0: jax.Array = _field("mu0")
    rho: jax.Array = _field("rho")
    F1: jax.Array = _field("F1")
    alpha: jax.Array = _field("alpha")
    beta: jax.Array = _field("beta")
    xi: jax.Array = _field("xi")
    u0: jax.Array = _field("u0")

    __repr__ = params_repr  # values, not f64[] (hosejax.model.params_repr)

    def __check_init__(self):
        for name in PARAMETER_NAMES:
            check_parameter(name, getattr(self, name))

    @classmethod
    def from_dict(cls, values: dict) -> Tube3Params:
        """Build from a mapping; unknown names raise `ParameterError` listing the valid ones."""
        _check_names(values)
        return cls(**values)

    def replace(self, **changes) -> Tube3Params:
        """A copy with some fields changed (validated like the constructor)."""
        _check_names(changes)
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, float]:
        """The values as Python floats (scalar parameters only)."""
        return {name: float(getattr(self, name)) for name in PARAMETER_NAMES}

    def broadcast(self) -> Tube3Params:
        """All fields broadcast to one common shape, so that `jax.vmap(f)(params)` maps over them."""
        shape = jnp.broadcast_shapes(*(jnp.shape(getattr(self, n)) for n in PARAMETER_NAMES))
        return dataclasses.replace(
            self, **{n: jnp.broadcast_to(getattr(self, n), shape) for n in PARAMETER_NAMES}
        )


# --- derived groups, as defined under (3.38) and in §3.3.1 ------------------------------------


def A(p: Tube3Params) -> jax.Array:
    r"""Mass ratio $A = \alpha / (\rho F_1)$ (3.38): tube mass per unit length over fluid mass."""
    return p.alpha / (p.rho * p.F1)


def Z(p: Tube3Params) -> jax.Array:
    r"""Slenderness $Z = h^2 / F_1$ (3.38)."""
    return p.h**2 / p.F1


def V0(p: Tube3Params) -> jax.Array:
    r"""Scaled inflow velocity $V_0 = u_0 T / h$ (3.38)."""
    return p.u0 * p.T / p.h


def P(p: Tube3Params) -> jax.Array:
    r"""Scaled stiffness $P = \xi T^2 / (\rho h^2 F_1)$ (3.38)."""
    return p.xi * p.T**2 / (p.rho * p.h**2 * p.F1)


def Z_tilde(p: Tube3Params) -> jax.Array:
    r"""$\tilde Z = \tfrac12 V_0^2 \beta Z$ (§3.3.1, below (3.43))."""
    return 0.5 * V0(p) ** 2 * p.beta * Z(p)


def M0(p: Tube3Params) -> jax.Array:
    r"""Scaled inlet pressure $M_0 = \mu_0 \beta T^2 / (\rho F_1)$ (§3.3.1, below (3.43))."""
    return p.mu0 * p.beta * p.T**2 / (p.rho * p.F1)
