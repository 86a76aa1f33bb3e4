"""Differentiable equilibria, folds and stability thresholds: Newton solves whose derivatives come from
the implicit function theorem (`jax.lax.custom_root`), never from unrolling the iterations.

Every quantity is the root z*(θ) of a square system F(z; θ) = 0; its derivative is
dz*/dθ = −(∂F/∂z)⁻¹ ∂F/∂θ at the root, which `custom_root` supplies to both forward and reverse mode.
The systems, for a model whose steady state is R(x; p) = 0 (x ∈ ℝᵈ; for the 3-point tube d = 1 and
R = F(x, 0, 0) of (3.41); for the m-point tube R is (4.9) at rest):

- **equilibrium**: F(x) = R(x; p);
- **fold** (saddle-node) along a parameter a: z = (x, v, a) with
  F = [R(x; p(a)), ∂ₓR(x; p(a)) v, ℓ·v − 1] (the Moore–Spence extended system; ℓ a fixed estimate of
  the null vector), a regular root exactly at a quadratic fold;
- **stability threshold** along a: z = (x, a) with F = [R(x; p(a)), Re λ₁(x; p(a))], λ₁ the eigenvalue
  with the largest real part of the linearization (K, C, M from autodiff of the model's residual).

Solves report a status per point (data, not exceptions): `converged` is whether ‖F‖ fell below the
tolerance.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import jax
import jax.numpy as jnp

from hosejax.numerics import linear

__all__ = ["Physics", "newton_root", "equilibrium", "fold", "threshold", "at"]

NEWTON_ITERATIONS = 40
FTOL = 1e-12


@dataclasses.dataclass(frozen=True)
class Physics:
    """A model's steady residual R(x; p) (x ∈ ℝᵈ) and its full residual F(x, x', x''; p)."""

    name: str
    dof: int
    residual: Callable  # (x, xp, xpp, p) -> (d,)
    steady: Callable  # (x, p) -> (d,)

    def linearization(self, x, p):
        """Jacobian of the first-order system at an equilibrium (`hosejax.numerics.linear`)."""
        M, C, K = linear.residual_matrices(lambda a, b, c: self.residual(a, b, c, p), x, self.dof)
        return linear.first_order(M, C, K)

    @classmethod
    def of(cls, residual) -> Physics:
        """The physics of a model's declared residual (`hosejax.model.Residual`)."""
        return cls(residual.name, residual.dof, residual.full, residual.steady)

    def leading_eigenvalue(self, x, p):
        return linear.leading(jnp.linalg.eigvals(self.linearization(x, p)))


def at(p, **values):
    """p with some fields replaced by (possibly traced) values; no validation inside jit."""
    return dataclasses.replace(p, **values)


def newton_root(F: Callable, z0):
    """The root of F near z0 by Newton's method, differentiable by the implicit function theorem in
    whatever F closes over. Returns (z, converged)."""
    # Kept on jax.lax.custom_root after measuring optimistix (0.1.0) in its place:
    # optx.root_find(lambda z, _: F(z), optx.Newton(rtol=1e-15, atol=1e-12), z0, None,
    # adjoint=optx.ImplicitAdjoint(), throw=False, max_steps=NEWTON_ITERATIONS). Same roots and
    # derivatives (≤ 1.1e-16 on a vmapped value-and-grad of a tube3 fold; tests/test_fit.py passed;
    # both shipped fits reach the same fitted values), but slower: that vmapped fold value-and-grad
    # compiled 1.96 s vs 1.62 s and ran 0.35 vs 0.23 ms per batch of 64; whole `hosejax fit` processes
    # (farm-bench, 5 paired runs, medians) took 1.26x the CPU time for configs/fit_fold_at_half.yaml
    # (9.1 vs 6.9 s) and 1.36x for configs/fit_equilibria.yaml (6.0 vs 4.4 s). Its termination (step
    # below atol + rtol·|z| and residual below atol) also changes the roots at rounding level, which
    # moved the fold fit's stopping step (184 optimizer steps instead of 183), so result files would not
    # stay identical.

    def solve(f, z_init):
        def body(carry):
            z, i, _ = carry
            J = jax.jacfwd(f)(z)
            step = jnp.linalg.solve(J, f(z))
            step = jnp.where(jnp.all(jnp.isfinite(step)), step, jnp.zeros_like(step))
            z_new = z - step
            return z_new, i + 1, jnp.max(jnp.abs(step)) <= 1e-15 * (1.0 + jnp.max(jnp.abs(z_new)))

        def cond(carry):
            z, i, small = carry
            return (i < NEWTON_ITERATIONS) & ~small

        z, _, _ = jax.lax.while_loop(cond, body, (z_init, 0, False))
        return z

    def tangent_solve(g, y):
        return jnp.linalg.solve(jax.jacfwd(g)(y), y)

    z = jax.lax.custom_root(F, z0, solve, tangent_solve)
    res = jax.lax.stop_gradient(F(z))
    scale = 1.0 + jnp.max(jnp.abs(jax.lax.stop_gradient(z)))
    converged = jnp.all(jnp.isfinite(z)) & (jnp.max(jnp.abs(res)) <= FTOL * scale)
    return z, converged


def equilibrium(phys: Physics, p, x0):
    """The equilibrium x*(p) near x0, and whether Newton converged."""
    return newton_root(lambda x: phys.steady(x, p), jnp.asarray(x0, jnp.float64))


def fold(phys: Physics, p, axis: str, x0, v0, a0):
    """The fold along `axis` near (x0, a0), v0 the null vector of ∂ₓR there.

    Returns (a*, x*, v*, converged); a* is differentiable in p (not in the starting guesses)."""
    d = phys.dof
    ell = jax.lax.stop_gradient(jnp.asarray(v0, jnp.float64))

    def F(z):
        x, v, a = z[:d], z[d : 2 * d], z[2 * d]
        q = at(p, **{axis: a})
        J = jax.jacfwd(lambda y: phys.steady(y, q))(x)
        return jnp.concatenate([phys.steady(x, q), J @ v, jnp.atleast_1d(ell @ v - 1.0)])

    z0 = jnp.concatenate(
        [jnp.asarray(x0, jnp.float64), ell, jnp.atleast_1d(jnp.asarray(a0, jnp.float64))]
    )
    z, ok = newton_root(F, z0)
    return z[2 * d], z[:d], z[d : 2 * d], ok


def threshold(phys: Physics, p, axis: str, x0, a0, trivial: bool = False):
    """Where the equilibrium followed from x0 changes stability along `axis` (Re λ₁ = 0), near a0.

    With `trivial`, the equilibrium is x = 0 for every parameter (the straight tube: R(0; p) = 0), and
    only a is solved for (the extended system would be singular where another branch crosses x = 0, at
    a transcritical point). Returns (a*, x*, |Im λ₁| there (0 for a real crossing, ω for a Hopf),
    converged)."""
    d = phys.dof
    x0 = jnp.asarray(x0, jnp.float64)
    a0 = jnp.atleast_1d(jnp.asarray(a0, jnp.float64))
    if trivial:
        zero = jnp.zeros(d)

        def G(z):
            return jnp.atleast_1d(phys.leading_eigenvalue(zero, at(p, **{axis: z[0]}))[0])

        z, ok = newton_root(G, a0)
        a, x = z[0], zero
    else:

        def F(z):
            x, a = z[:d], z[d]
            q = at(p, **{axis: a})
            lead = phys.leading_eigenvalue(x, q)[0]
            return jnp.concatenate([phys.steady(x, q), jnp.atleast_1d(lead)])

        z, ok = newton_root(F, jnp.concatenate([x0, a0]))
        a, x = z[d], z[:d]
    _, omega = phys.leading_eigenvalue(
        jax.lax.stop_gradient(x), at(p, **{axis: jax.lax.stop_gradient(a)})
    )
    return a, x, jnp.abs(omega), ok
