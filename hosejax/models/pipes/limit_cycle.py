"""Nonlinear motion of the articulated pipe past its critical flow velocity: the flapping hose.

A trajectory of the full nonlinear equations (`articulated.vector_field`, diffrax Tsit5, adaptive) is
started near the straight state (every joint at `amplitude0`, at rest); past a supercritical flutter
boundary it grows and settles on a limit cycle. Over the second half of the run the lateral position of
the free end, Y_L(τ), gives the amplitude (max |Y_L|, in units of L) and the frequency ω = 2π(n − 1)/
(t_n − t_1) from its n upward zero crossings (linearly interpolated). `settled`: the amplitude of the
last quarter equals that of the third to `settle_tol`. Pure and jittable (`solve_tip`, `measure`), so
the sweep engine vmaps it over grid points (`compute: [limit_cycle]`).
"""

from __future__ import annotations

import dataclasses
import functools

import diffrax
import jax
import jax.numpy as jnp
import numpy as np

from hosejax.models.pipes import articulated as ar

__all__ = ["LimitCycle", "solve_tip", "measure", "limit_cycle"]


@dataclasses.dataclass(frozen=True)
class LimitCycle:
    u: float
    amplitude: float
    omega: float  # NaN with fewer than 3 zero crossings
    settled: bool
    ok: bool  # the solve reached t1
    times: np.ndarray
    tip: np.ndarray  # Y_L(τ)


def solve_tip(model: ar.Articulated, par: ar.PipeParams, t1, samples: int, amplitude0, rtol):
    """(times, Y_L at those times, solve succeeded) of one nonlinear run."""
    ts = jnp.linspace(0.0, t1, samples)
    y0 = jnp.concatenate([jnp.full(model.dof, amplitude0), jnp.zeros(model.dof)])
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(lambda t, y, a: ar.vector_field(model, t, y, a)),
        diffrax.Tsit5(),
        0.0,
        t1,
        1e-3,
        y0,
        args=par,
        saveat=diffrax.SaveAt(ts=ts),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=rtol * 1e-2),
        max_steps=4_000_000,
        throw=False,
    )
    tip = jax.vmap(lambda y: ar._points(model, y[: model.dof])[3][1])(sol.ys)
    return ts, tip, sol.result == diffrax.RESULTS.successful


def measure(ts, tip, settle_tol):
    """(amplitude, omega, settled) of the second half of Y_L(τ)."""
    half = ts.shape[0] // 2
    late, tl = tip[half:], ts[half:]
    up = (late[:-1] < 0) & (late[1:] >= 0)
    dy = jnp.where(up, late[1:] - late[:-1], 1.0)
    tc = tl[:-1] - late[:-1] * (tl[1:] - tl[:-1]) / dy
    n = jnp.sum(up)
    first = jnp.min(jnp.where(up, tc, jnp.inf))
    last = jnp.max(jnp.where(up, tc, -jnp.inf))
    omega = jnp.where(n >= 3, 2 * jnp.pi * (n - 1) / jnp.where(n >= 3, last - first, 1.0), jnp.nan)
    q = late.shape[0] // 2
    a3, a4 = jnp.max(jnp.abs(late[:q])), jnp.max(jnp.abs(late[q:]))
    settled = jnp.abs(a4 - a3) <= settle_tol * jnp.maximum(a4, 1e-300)
    return jnp.max(jnp.abs(late)), omega, settled


@functools.lru_cache(maxsize=16)
def _compiled(model, t1, samples, amplitude0, rtol, settle_tol):
    """One jitted run per model and settings: calls at other parameters do not recompile."""

    @jax.jit
    def run(p):
        ts, tip, ok = solve_tip(model, p, t1, samples, amplitude0, rtol)
        return (tip, ok, *measure(ts, tip, settle_tol))

    return run


def limit_cycle(
    model: ar.Articulated,
    par: ar.PipeParams,
    t1: float = 300.0,
    samples: int = 6001,
    amplitude0: float = 1e-3,
    rtol: float = 1e-8,
    settle_tol: float = 1e-3,
) -> LimitCycle:
    """One nonlinear run and its late motion (module docstring)."""

    run = _compiled(
        model, float(t1), int(samples), float(amplitude0), float(rtol), float(settle_tol)
    )
    tip, ok, amp, omega, settled = (np.asarray(v) for v in run(par))
    ts = np.linspace(0.0, t1, samples)
    return LimitCycle(float(par.u), float(amp), float(omega), bool(settled), bool(ok), ts, tip)
