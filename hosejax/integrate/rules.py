"""Ready-made discrete Lagrangians of a continuous Lagrangian `lagrangian(q, qdot, args)`: the
midpoint and trapezoid rules (second order), for `hosejax.integrate.variational.integrate`."""

from __future__ import annotations

from collections.abc import Callable

import equinox as eqx
import jax

__all__ = ["Midpoint", "Trapezoid", "midpoint", "trapezoid"]


def _tree_velocity(q0, q1, h):
    return jax.tree.map(lambda a, b: (b - a) / h, q0, q1)


class Midpoint(eqx.Module):
    r"""The midpoint rule $L_d = h\,L\big(\tfrac{q_0 + q_1}{2}, \tfrac{q_1 - q_0}{h}, \text{args}\big)$
    for a continuous Lagrangian `lagrangian(q, qdot, args)` (second order)."""

    lagrangian: Callable = eqx.field(static=True)

    def __call__(self, q0, q1, h, args=None):
        mid = jax.tree.map(lambda a, b: 0.5 * (a + b), q0, q1)
        return h * self.lagrangian(mid, _tree_velocity(q0, q1, h), args)

    def continuous(self, q, qdot, args=None):
        return self.lagrangian(q, qdot, args)


class Trapezoid(eqx.Module):
    r"""The trapezoid rule (1.13)-(1.14): $L_d = \tfrac h2\big[L(q_0, v) + L(q_1, v)\big]$ with
    $v = (q_1 - q_0)/h$, for a continuous Lagrangian `lagrangian(q, qdot, args)` (second order; for
    $L = \tfrac12\dot q^{\mathsf T} M\dot q - U(q)$ its DEL equations are Störmer-Verlet's)."""

    lagrangian: Callable = eqx.field(static=True)

    def __call__(self, q0, q1, h, args=None):
        v = _tree_velocity(q0, q1, h)
        return 0.5 * h * (self.lagrangian(q0, v, args) + self.lagrangian(q1, v, args))

    def continuous(self, q, qdot, args=None):
        return self.lagrangian(q, qdot, args)


def midpoint(lagrangian: Callable) -> Midpoint:
    """The midpoint-rule discrete Lagrangian of `lagrangian(q, qdot, args)`. See `Midpoint`."""
    return Midpoint(lagrangian)


def trapezoid(lagrangian: Callable) -> Trapezoid:
    """The trapezoid-rule discrete Lagrangian (1.13)-(1.14) of `lagrangian(q, qdot, args)`."""
    return Trapezoid(lagrangian)
