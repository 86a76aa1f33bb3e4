"""Nonlinear motion of the articulated pipe past its critical flow velocity: the flapping hose.

A trajectory of the full nonlinear equations (`articulated.vector_field`, diffrax Tsit5, adaptive) is
started near the straight state; past a supercritical flutter boundary it grows and settles on a limit
cycle. Over the second half of the run the lateral position of the free end, Y_L(τ), gives the
amplitude (max |Y_L|) and the frequency (2π / the mean period between upward zero crossings).
`settled` says whether the amplitude of the last quarter equals that of the third to `settle_tol`.
"""

from __future__ import annotations

import dataclasses
import functools

import diffrax
import jax
import jax.numpy as jnp
import numpy as np

from hosejax.models import articulated as ar

__all__ = ["LimitCycle", "limit_cycle"]


@dataclasses.dataclass(frozen=True)
class LimitCycle:
    u: float
    amplitude: float  # max |Y_L| over the second half, in units of L
    omega: float  # dimensionless angular frequency (NaN if fewer than 3 crossings)
    settled: bool
    times: np.ndarray
    tip: np.ndarray  # Y_L(τ)


@functools.lru_cache(maxsize=8)
def _solver(model: ar.Articulated, t1: float, samples: int, rtol: float):
    ts = jnp.linspace(0.0, t1, samples)

    def tip_of(y):
        return ar._points(model, y[: model.dof])[3][1]

    @jax.jit
    def solve(par, y0):
        term = diffrax.ODETerm(lambda t, y, a: ar.vector_field(model, t, y, a))
        sol = diffrax.diffeqsolve(
            term,
            diffrax.Tsit5(),
            0.0,
            t1,
            1e-3,
            y0,
            args=par,
            saveat=diffrax.SaveAt(ts=ts),
            stepsize_controller=diffrax.PIDController(rtol=rtol, atol=rtol * 1e-2),
            max_steps=4_000_000,
        )
        return jax.vmap(tip_of)(sol.ys), sol.result == diffrax.RESULTS.successful

    return ts, solve


def limit_cycle(
    model: ar.Articulated,
    par: ar.PipeParams,
    t1: float = 300.0,
    samples: int = 6001,
    amplitude0: float = 1e-3,
    rtol: float = 1e-8,
    settle_tol: float = 1e-3,
) -> LimitCycle:
    """Run the nonlinear pipe from q = amplitude0 (all joints), q̇ = 0, and measure its late motion."""
    ts, solve = _solver(model, float(t1), int(samples), float(rtol))
    y0 = jnp.concatenate([jnp.full(model.dof, amplitude0), jnp.zeros(model.dof)])
    tip, ok = solve(par, y0)
    ts, tip = np.asarray(ts), np.asarray(tip)
    if not bool(ok):
        return LimitCycle(float(par.u), np.nan, np.nan, False, ts, tip)
    half = len(ts) // 2
    late, t_late = tip[half:], ts[half:]
    up = np.flatnonzero((late[:-1] < 0) & (late[1:] >= 0))
    # linear interpolation of the crossing times
    t_cross = t_late[up] - late[up] * (t_late[up + 1] - t_late[up]) / (late[up + 1] - late[up])
    omega = 2 * np.pi / np.mean(np.diff(t_cross)) if len(t_cross) >= 3 else np.nan
    q3, q4 = np.array_split(np.abs(late), 2)
    a3, a4 = q3.max(), q4.max()
    settled = bool(abs(a4 - a3) <= settle_tol * max(a4, 1e-300))
    return LimitCycle(float(par.u), float(np.abs(late).max()), float(omega), settled, ts, tip)
