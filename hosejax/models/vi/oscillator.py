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
import numpy as np

from hosejax.models.tube3.params import ParameterError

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
        return value  # not a number: `check_positive` reports it with the parameter's name


def check_positive(cls_name: str, name: str, value, *, strict: bool = True) -> None:
    """Raise `ParameterError` unless every element of `value` is finite and > 0 (>= 0 if not strict).

    Tracers (values inside `jit`/`vmap`) are not checked: validation belongs at the boundary.
    """
    if isinstance(value, jax.core.Tracer):
        return
    bound = "> 0" if strict else ">= 0"
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(
            f"{cls_name}.{name} must be {bound}; got {value!r}, which is not a number"
        ) from None
    flat = arr.reshape(-1)
    with np.errstate(invalid="ignore"):
        bad = ~np.isfinite(flat) | ((flat <= 0) if strict else (flat < 0))
    if bad.any():
        raise ParameterError(f"{cls_name}.{name} must be {bound}; got {float(flat[bad][0]):g}")


class OscillatorParams(eqx.Module):
    """Mass `m` > 0 and spring constant `k` > 0 of (1.16) (float64 arrays; any shape for a batch).

    Out-of-range or non-finite values raise `hosejax.models.tube3.params.ParameterError` at construction; fields
    that are JAX tracers are not checked.
    """

    m: jax.Array = eqx.field(default=1.0, converter=_as_float64)
    k: jax.Array = eqx.field(default=1.0, converter=_as_float64)

    def __check_init__(self):
        check_positive("OscillatorParams", "m", self.m)
        check_positive("OscillatorParams", "k", self.k)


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
