r"""Trajectories of the 3-point tube (3.38) with diffrax, one solve per initial condition, batched.

The first-order field is `tube3.vector_field` (time $\tau = t/T$, state $(x, x')$). Each solve stops
early, as data and not as an exception, when

* the coefficient of $x''$, $c(x) = A + 1 + \beta Z x$, falls below `singular_tol` times its value at
  $x = 0$, or $|x'|$ exceeds `diverge_xdot` while moving towards the singular point
  $x_s = -(A+1)/(\beta Z)$ (about $-69.7$ for (3.40)): status `SINGULAR`. Near $x_s$ the $x'^2$ terms
  of (3.38) dominate, $c(x)\,x'' \approx -K x'^2$, so $x' \propto |x - x_s|^{-K/(\beta Z)}$ with
  $K/(\beta Z) \approx 150$: the velocity explodes on the way into $x_s$, before $c$ is small ("the
  solutions begin to explode"), and the velocity bound is what catches it;
* $|x|$ exceeds `diverge`, or $|x'|$ exceeds `diverge_xdot` moving away from $x_s$: `DIVERGED`;
* the solver uses `max_steps` steps (status `STEP_LIMIT`).

Saved samples after a stop are NaN, and `t_end` is the time the solve stopped. A trajectory that reaches
$t_1$ settled on a branch if it ends within `settle_tol` of that equilibrium with $|x'| <$ `settle_tol`
(relative to $\max(1, |x_0|)$); otherwise its branch is $-1$.
"""

from __future__ import annotations

import dataclasses

import diffrax
import jax.numpy as jnp

from hosejax.analysis.polynomial import REAL
from hosejax.models import tube3
from hosejax.params import Tube3Params

__all__ = [
    "OK",
    "DIVERGED",
    "SINGULAR",
    "STEP_LIMIT",
    "FAILED",
    "STATUS_NAMES",
    "Settings",
    "solve",
]

OK, DIVERGED, SINGULAR, STEP_LIMIT, FAILED = 0, 1, 2, 3, 4
STATUS_NAMES = {
    OK: "ok",
    DIVERGED: "diverged",
    SINGULAR: "singular",
    STEP_LIMIT: "step limit",
    FAILED: "failed",
}


@dataclasses.dataclass(frozen=True)
class Settings:
    """Solver settings of an ensemble (constants of a run, so they are static)."""

    t0: float
    t1: float
    saveat: tuple[float, ...]
    rtol: float = 1e-8
    atol: float = 1e-8
    solver: str = "Tsit5"
    dt0: float | None = None
    max_steps: int = 16384
    diverge: float = 1e3
    diverge_xdot: float = 1e4
    singular_tol: float = 1e-3
    settle_tol: float = 1e-3
    adaptive: bool = True

    @classmethod
    def from_spec(cls, spec) -> Settings:
        from hosejax.sweep.config import ADAPTIVE_SOLVERS

        return cls(
            t0=spec.t0,
            t1=spec.t1,
            saveat=tuple(float(t) for t in spec.saveat),
            rtol=spec.rtol,
            atol=spec.atol,
            solver=spec.solver,
            dt0=spec.dt0,
            max_steps=spec.max_steps,
            diverge=spec.diverge,
            diverge_xdot=spec.diverge_xdot,
            singular_tol=spec.singular_tol,
            settle_tol=spec.settle_tol,
            adaptive=spec.solver in ADAPTIVE_SOLVERS,
        )


def solve(x0, xdot0, p: Tube3Params, settings: Settings) -> dict:
    """One trajectory of (3.38) from $(x_0, x'_0)$; returns x and x' at the saved times, `status`
    (int8, see the module doc), `settled_branch` (int8, -1 if none) and `t_end`. Pure: vmap it."""
    coef_rest = tube3.xpp_coefficient(0.0, p)

    def diverged(t, y, args, **kwargs):
        bounded = (jnp.abs(y[0]) <= settings.diverge) & (jnp.abs(y[1]) <= settings.diverge_xdot)
        return ~bounded  # also catches NaN

    def singular(t, y, args, **kwargs):
        return tube3.xpp_coefficient(y[0], args) / coef_rest < settings.singular_tol

    solver = getattr(diffrax, settings.solver)()
    if settings.adaptive:
        controller = diffrax.PIDController(rtol=settings.rtol, atol=settings.atol)
        dt0 = settings.dt0
    else:
        controller = diffrax.ConstantStepSize()
        dt0 = settings.dt0
    ts = jnp.asarray(settings.saveat)
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(tube3.vector_field),
        solver,
        settings.t0,
        settings.t1,
        dt0,
        jnp.stack([jnp.asarray(x0, jnp.float64), jnp.asarray(xdot0, jnp.float64)]),
        args=p,
        saveat=diffrax.SaveAt(subs=[diffrax.SubSaveAt(ts=ts), diffrax.SubSaveAt(t1=True)]),
        stepsize_controller=controller,
        max_steps=settings.max_steps,
        throw=False,
        # singular first: near x = -(A+1)/(beta Z) the velocity blows up too, and when both trigger on
        # one step diffrax reports the first
        event=diffrax.Event((singular, diverged)),
    )
    ys, (t_end,), y_end = sol.ys[0], sol.ts[1], sol.ys[1][0]
    result = sol.result
    hit_singular, hit_diverge = sol.event_mask
    event = result == diffrax.RESULTS.event_occurred
    x_s = -coef_rest / (p.beta * tube3.Z(p))
    x_end, v_end = y_end[0], y_end[1]
    into_singularity = (jnp.abs(x_end) <= settings.diverge) & ((x_s - x_end) * v_end > 0)
    status = jnp.where(
        result == diffrax.RESULTS.successful,
        OK,
        jnp.where(
            event & (hit_singular | (hit_diverge & into_singularity)),
            SINGULAR,
            jnp.where(
                event & hit_diverge,
                DIVERGED,
                jnp.where(result == diffrax.RESULTS.max_steps_reached, STEP_LIMIT, FAILED),
            ),
        ),
    ).astype(jnp.int8)
    finite = jnp.isfinite(ys)
    ys = jnp.where(finite, ys, jnp.nan)

    # the equilibrium it settled on (same parameters), -1 if none
    xs, _, kinds = tube3.equilibria_unstacked(p)
    settled = jnp.int8(-1)
    for b in range(len(xs) - 1, -1, -1):
        scale = jnp.maximum(1.0, jnp.abs(xs[b]))
        near = (kinds[b] == REAL) & (jnp.abs(x_end - xs[b]) <= settings.settle_tol * scale)
        near = near & (jnp.abs(v_end) <= settings.settle_tol * scale) & (status == OK)
        settled = jnp.where(near, jnp.int8(b), settled)
    return {
        "x": ys[:, 0],
        "xdot": ys[:, 1],
        "status": status,
        "settled_branch": settled,
        "t_end": jnp.where(jnp.isfinite(t_end), t_end, jnp.nan),
    }
