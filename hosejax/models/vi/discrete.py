"""The thesis's discrete Lagrangians of the §1 systems: (1.21) for the oscillator and (1.46) for the
particle on the circle, for `hosejax.integrate.variational.integrate`."""

from __future__ import annotations

import equinox as eqx

from hosejax.models.vi import circle, oscillator

__all__ = ["ThesisOscillator", "ThesisCircle", "thesis_oscillator", "thesis_circle"]


class ThesisOscillator(eqx.Module):
    r"""$L_d = h\big[\tfrac m2\big(\tfrac{q_1 - q_0}{h}\big)^2 - \tfrac k2 q_0^2\big]$: (1.21) times $h$.

    Its DEL equation is (1.22), i.e. the explicit recursion (1.23). `args` is ignored.
    """

    p: oscillator.OscillatorParams

    def __call__(self, q0, q1, h, args=None):
        return h * oscillator.lagrangian(q0, (q1 - q0) / h, self.p)

    def continuous(self, q, qdot, args=None):
        """The continuous Lagrangian (1.16), for the Legendre start."""
        return oscillator.lagrangian(q, qdot, self.p)


class ThesisCircle(eqx.Module):
    r"""$L_d = h\big[\tfrac m2\big|\tfrac{q_1 - q_0}{h}\big|^2 - U(q_0)\big]$: (1.46) times $h$, without
    the multiplier term; pass `constraint=circle.constraint` (1.47) to `integrate`.

    With it the DEL equations are (1.48)-(1.49) with $\lambda^{\text{thesis}} = -\lambda/h$; their
    tangential part is the polar scheme (1.69)-(1.72). `args` is ignored.
    """

    p: circle.CircleParams

    def __call__(self, q0, q1, h, args=None):
        return h * circle.lagrangian(q0, (q1 - q0) / h, self.p)

    def continuous(self, q, qdot, args=None):
        """The continuous Lagrangian (1.24) without the multiplier term, for the Legendre start."""
        return circle.lagrangian(q, qdot, self.p)


def thesis_oscillator(p: oscillator.OscillatorParams) -> ThesisOscillator:
    """The discrete Lagrangian (1.21) times h (DEL: (1.22)/(1.23)). See `ThesisOscillator`."""
    return ThesisOscillator(p)


def thesis_circle(p: circle.CircleParams) -> ThesisCircle:
    """The discrete Lagrangian (1.46) without the multiplier, times h. See `ThesisCircle`."""
    return ThesisCircle(p)
