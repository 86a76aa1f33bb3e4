r"""The harmonic oscillator of thesis §1.1, eq. (1.16): a mass on a linear spring, no damping.

$$
L(x, \dot x) = \tfrac12 m \dot x^2 - \tfrac12 k x^2, \qquad m\ddot x = -kx \quad (1.17),
$$

with first-order form $\dot x = v$, $\dot v = -kx/m$ (1.18)-(1.19), angular frequency
$\omega = \sqrt{k/m}$ and conserved energy $E = \tfrac12 m v^2 + \tfrac12 k x^2$.

Everything here is a pure, jittable, vmappable function of arrays and an `OscillatorParams` pytree; a
jitted function of the parameters is traced once for all parameter values.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from hosejax.model import Parameter, params_repr

__all__ = [
    "OscillatorParams",
    "lagrangian",
    "field",
    "energy",
    "omega",
    "exact",
]


def _as_float64(value):
    try:
        return jnp.asarray(value, dtype=jnp.float64)
    except (TypeError, ValueError):
        return value  # not a number: the check reports it with the parameter's name


#: the parameters of (1.16), as the model declares them (the pytree checks these ranges)
PARAMETERS = {
    "m": Parameter("m", "mass", "kg", 1.0, 0.0, True),
    "k": Parameter("k", "spring constant", "N/m", 1.0, 0.0, True),
}


def check(parameters: dict, obj) -> None:
    """Check every field of the pytree `obj` against its `Parameter` (tracers pass)."""
    for name, parameter in parameters.items():
        parameter.check(getattr(obj, name))


class OscillatorParams(eqx.Module):
    """Mass `m` > 0 and spring constant `k` > 0 of (1.16) (float64 arrays; any shape for a batch).

    Out-of-range or non-finite values raise `hosejax.errors.ParameterError` at construction; fields
    that are JAX tracers are not checked.
    """

    m: jax.Array = eqx.field(default=1.0, converter=_as_float64)
    k: jax.Array = eqx.field(default=1.0, converter=_as_float64)

    __repr__ = params_repr  # values, not f64[] (hosejax.model.params_repr)

    def __check_init__(self):
        check(PARAMETERS, self)


def lagrangian(q, qdot, p: OscillatorParams):
    r"""$L = \tfrac12 m \dot q^2 - \tfrac12 k q^2$ (1.16), summed over the elements of `q` (a scalar)."""
    return jnp.sum(0.5 * p.m * qdot**2 - 0.5 * p.k * q**2)


def field(y, p: OscillatorParams):
    r"""The first-order field (1.18)-(1.19): for $y = (x, v)$ (last axis) returns $(v, -kx/m)$."""
    x, v = y[..., 0], y[..., 1]
    return jnp.stack([v, -p.k * x / p.m], axis=-1)


def energy(x, v, p: OscillatorParams):
    r"""Total energy $E = \tfrac12 m v^2 + \tfrac12 k x^2$ (elementwise)."""
    return 0.5 * p.m * v**2 + 0.5 * p.k * x**2


def omega(p: OscillatorParams):
    r"""Angular frequency $\omega = \sqrt{k/m}$ of (1.17)."""
    return jnp.sqrt(p.k / p.m)


def exact(t, x0, v0, p: OscillatorParams):
    r"""The exact solution of (1.17): $x = x_0\cos\omega t + (v_0/\omega)\sin\omega t$,
    $v = -x_0\omega\sin\omega t + v_0\cos\omega t$. Returns `(x, v)`, broadcast over `t`."""
    w = omega(p)
    c, s = jnp.cos(w * t), jnp.sin(w * t)
    return x0 * c + v0 / w * s, -x0 * w * s + v0 * c
