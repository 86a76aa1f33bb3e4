r"""The forced Duffing oscillator $x'' + \delta x' + a x + b x^3 = F$ (constant force F).

- **Equilibria**: the real roots of the cubic $b x^3 + a x - F = 0$, by descending real part.
- **Stability**: at an equilibrium $x_0$, $x = x_0 + \epsilon e^{r t}$ gives $r^2 + \delta r + (a + 3 b x_0^2) = 0$;
  stable iff $\delta > 0$ and $a + 3 b x_0^2 > 0$ (Routh–Hurwitz), computed here by autodiff of the residual.
- **Folds** (saddle-nodes): where the cubic has a double root, i.e. its discriminant
  $\Delta = -4 b a^3 - 27 b^2 F^2$ vanishes; along $a$ (for $b > 0$): $a^* = -3b\,(F^2/4b^2)^{1/3}$, with the
  double root $x^* = 3F/(2a^*)$.

Everything is a pure function of a `DuffingParams` pytree: jit it, vmap it.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from hosejax.model import Parameter, params_repr
from hosejax.numerics.polynomial import (
    REAL,
    cubic_discriminant,
    cubic_roots_unstacked,
    quadratic_roots_unstacked,
)

__all__ = ["PARAMETERS", "DuffingParams", "residual", "vector_field", "coefficients", "analyze"]

N_BRANCHES, N_MODES = 3, 2

PARAMETERS = {
    "delta": Parameter("delta", "damping", "1", 0.1, 0.0),
    "a": Parameter("a", "linear stiffness", "1", -1.0),
    "b": Parameter("b", "cubic stiffness", "1", 1.0),
    "F": Parameter("F", "constant force", "1", 0.2),
}


def _float64(value):
    try:
        return jnp.asarray(value, dtype=jnp.float64)
    except (TypeError, ValueError):
        return value


class DuffingParams(eqx.Module):
    """δ >= 0, a, b, F: any finite values (defaults 0.1, -1, 1, 0.2); checked at construction."""

    delta: jax.Array = eqx.field(default=0.1, converter=_float64)
    a: jax.Array = eqx.field(default=-1.0, converter=_float64)
    b: jax.Array = eqx.field(default=1.0, converter=_float64)
    F: jax.Array = eqx.field(default=0.2, converter=_float64)

    __repr__ = params_repr  # values, not f64[] (hosejax.model.params_repr)

    def __check_init__(self):
        for name, parameter in PARAMETERS.items():
            parameter.check(getattr(self, name))

    def to_dict(self) -> dict[str, float]:
        return {name: float(getattr(self, name)) for name in PARAMETERS}


def residual(x, xp, xpp, p: DuffingParams):
    """F(x, x', x''; p) = x'' + δx' + ax + bx³ - F: zero along solutions."""
    return xpp + p.delta * xp + p.a * x + p.b * x**3 - p.F


def vector_field(t, y, p: DuffingParams):
    """The first-order field of (x, x')."""
    x, v = y[0], y[1]
    return jnp.stack([v, -residual(x, v, 0.0, p)])


def coefficients(p: DuffingParams):
    """(b, 0, a, -F): the cubic whose real roots are the equilibria."""
    return (p.b, jnp.zeros_like(p.b), p.a, -p.F)


def discriminant(p: DuffingParams):
    return cubic_discriminant(coefficients(p))


def analyze(p: DuffingParams):
    """Per branch: x (NaN where complex), Im of the root, and the stability of the real ones:
    eig_re, eig_im (the two roots r, by descending real part) and stable (1, 0, -1: not real)."""
    re, im, kind = cubic_roots_unstacked(*coefficients(p))
    out = {"x": [], "x_imag": [], "eig_re": [], "eig_im": [], "stable": []}
    for x, xi, k in zip(re, im, kind, strict=True):
        real = k == REAL
        c2 = jax.grad(residual, argnums=2)(x, 0.0, 0.0, p)
        c1 = jax.grad(residual, argnums=1)(x, 0.0, 0.0, p)
        c0 = jax.grad(residual, argnums=0)(x, 0.0, 0.0, p)
        r1, i1, r2, i2 = quadratic_roots_unstacked(c2, c1, c0)
        nan = jnp.nan
        stable = jnp.where(real, ((r1 < 0) & (r2 < 0)).astype(jnp.int8), jnp.int8(-1))
        out["x"].append(jnp.where(real, x, nan))
        out["x_imag"].append(xi)
        out["eig_re"].append((jnp.where(real, r1, nan), jnp.where(real, r2, nan)))
        out["eig_im"].append((jnp.where(real, i1, nan), jnp.where(real, i2, nan)))
        out["stable"].append(stable)
    return {k: tuple(v) for k, v in out.items()}
