r"""Trajectories of the 3-point tube (3.38), one solve per initial condition, batched.

The adaptive `Dopri5` and `Tsit5` solves go through `hosejax.integrate.batched_rk` (the same steps,
error control and dense output as diffrax's, in one loop over lanes that each take the next trajectory
when theirs ends: a batch does not wait for its slowest member); every other solver, and these with
`Settings(lean=False)`, through `diffrax.diffeqsolve` under `vmap`.

The first-order field is `tube3.vector_field` (time $\tau = t/T$, state $(x, x')$). Each solve stops
early, as data and not as an exception, when

* the coefficient of $x''$, $c(x) = A + 1 + \beta Z x$, falls below `singular_tol` times its value at
  $x = 0$, or $|x'|$ exceeds `diverge_xdot` while $c$ is falling, i.e. moving towards the singular
  point $x_s = -(A+1)/(\beta Z)$ (about $-69.7$ for (3.40)): status `SINGULAR`. Near $x_s$ the $x'^2$ terms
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
from collections.abc import Callable

import jax
import jax.numpy as jnp

from hosejax.integrate import batched_rk

__all__ = [
    "OK",
    "DIVERGED",
    "SINGULAR",
    "STEP_LIMIT",
    "FAILED",
    "STATUS_NAMES",
    "Settings",
    "solve_system",
    "solve_systems",
    "System",
    "SOLVERS",
    "ADAPTIVE_SOLVERS",
]

OK, DIVERGED, SINGULAR, STEP_LIMIT, FAILED = 0, 1, 2, 3, 4
STATUS_NAMES = {
    OK: "ok",
    DIVERGED: "diverged",
    SINGULAR: "singular",
    STEP_LIMIT: "step limit",
    FAILED: "failed",
}


#: diffrax solvers a trajectories block may name (explicit and implicit ODE solvers)
SOLVERS = (
    "Tsit5",
    "Dopri5",
    "Dopri8",
    "Bosh3",
    "Heun",
    "Midpoint",
    "Ralston",
    "Euler",
    "ImplicitEuler",
    "Kvaerno3",
    "Kvaerno4",
    "Kvaerno5",
)
#: the ones with an error estimate (adaptive steps)
ADAPTIVE_SOLVERS = tuple(s for s in SOLVERS if s not in ("Euler", "ImplicitEuler"))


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
    #: adaptive Dopri5/Tsit5 through `batched_rk` (False: diffrax for every solver)
    lean: bool = True

    @property
    def uses_lean(self) -> bool:
        """Whether these settings solve through `batched_rk`."""
        return self.lean and self.adaptive and self.solver in batched_rk.TABLEAUX

    @classmethod
    def from_spec(cls, spec) -> Settings:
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


@dataclasses.dataclass(frozen=True)
class System:
    """What a trajectory solve needs from a model (all pure functions of JAX arrays).

    - `field(t, y, p)`: the first-order field, y = [x (dof), x' (dof)];
    - `singular(x, p)`: an indicator, 1 at x = 0, that reaches 0 where the equation is singular;
    - `equilibria(p)`: candidate equilibria (B, dof), NaN rows for none, for the settled branch;
    - optional, for the lean solver: `prepare(p)`, constants q of one parameter point computed once
      per trajectory, with `prepared_field(t, y, q) == field(t, y, p)` and
      `prepared_singular(x, q) == singular(x, p)` (e.g. the equation's dimensionless groups, so that
      the steps do not recompute them from the parameters).
    """

    dof: int
    field: Callable
    singular: Callable
    equilibria: Callable
    prepare: Callable | None = None
    prepared_field: Callable | None = None
    prepared_singular: Callable | None = None


def _stop_conditions(system: System, settings: Settings, indicator=None):
    """(singular, diverged) of a state y = [x, x'], as in the module docstring (`indicator`: the
    singular indicator, default `system.singular`)."""
    d = system.dof
    indicator = system.singular if indicator is None else indicator

    def diverged(y):
        bounded = jnp.all(jnp.abs(y[:d]) <= settings.diverge) & jnp.all(
            jnp.abs(y[d:]) <= settings.diverge_xdot
        )
        return ~bounded  # also catches NaN

    def singular(y, p):
        return indicator(y[:d], p) < settings.singular_tol

    return singular, diverged


def _solve_diffrax(system: System, y0, p, settings: Settings):
    """(ys, t_end, y_end, ok, step_limit, hit_singular, hit_diverge) of one trajectory, by diffrax."""
    import diffrax  # here: a sweep on the lean path starts without it (~0.7 s of imports)

    singular, diverged = _stop_conditions(system, settings)
    solver = getattr(diffrax, settings.solver)()
    if settings.adaptive:
        controller = diffrax.PIDController(rtol=settings.rtol, atol=settings.atol)
    else:
        controller = diffrax.ConstantStepSize()
    ts = jnp.asarray(settings.saveat)
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(system.field),
        solver,
        settings.t0,
        settings.t1,
        settings.dt0,
        y0,
        args=p,
        saveat=diffrax.SaveAt(subs=[diffrax.SubSaveAt(ts=ts), diffrax.SubSaveAt(t1=True)]),
        stepsize_controller=controller,
        max_steps=settings.max_steps,
        throw=False,
        # singular first: approaching the singular set the velocity blows up too, and when both
        # trigger on one step diffrax reports the first
        event=diffrax.Event(
            (lambda t, y, args, **kw: singular(y, args), lambda t, y, args, **kw: diverged(y))
        ),
    )
    result = sol.result
    hit_singular, hit_diverge = sol.event_mask
    event = result == diffrax.RESULTS.event_occurred
    return (
        sol.ys[0],
        sol.ts[1][0],
        sol.ys[1][0],
        result == diffrax.RESULTS.successful,
        result == diffrax.RESULTS.max_steps_reached,
        event & hit_singular,
        event & hit_diverge,
    )


def _lean_batch(system: System, settings: Settings) -> Callable:
    """The lean solve of a batch: (y0 (B, 2 dof), p with leading axis B) -> the tuple of
    `_solve_diffrax` with a leading axis B, by one `batched_rk.solve_batch` call."""
    field, prepare = system.field, None
    if system.prepare is not None:
        field, prepare = system.prepared_field, system.prepare
        singular, diverged = _stop_conditions(system, settings, system.prepared_singular)
    else:
        singular, diverged = _stop_conditions(system, settings)
    opts = batched_rk.Options(
        t0=settings.t0,
        t1=settings.t1,
        ts=settings.saveat,
        rtol=settings.rtol,
        atol=settings.atol,
        max_steps=settings.max_steps,
        dt0=settings.dt0,
        tableau=batched_rk.TABLEAUX[settings.solver],
    )

    def stop(t, y, args):
        return jnp.where(singular(y, args), 0, jnp.where(diverged(y), 1, -1))

    def batch(yb, pb):
        args = pb if prepare is None else jax.vmap(prepare)(pb)
        out = batched_rk.solve_batch(field, stop, yb, args, opts)
        result, event = out["result"], out["event"]
        return (
            out["ys"],
            out["t_end"],
            out["y_end"],
            result == batched_rk.OK,
            result == batched_rk.MAX_STEPS,
            (result == batched_rk.EVENT) & (event == 0),
            (result == batched_rk.EVENT) & (event == 1),
        )

    return batch


def _solve_lean(system: System, y0, p, settings: Settings):
    """As `_solve_diffrax`, by `batched_rk.solve_batch`: under `vmap` the whole batch goes to one
    `solve_batch` call (a custom batching rule), so the lanes refill from the batch. (`solve_systems`
    calls the batch directly, without the rule's second trace of the solve.)"""
    batch = _lean_batch(system, settings)

    @jax.custom_batching.custom_vmap
    def one(y, q):
        out = batch(y[None], jax.tree.map(lambda a: jnp.asarray(a)[None], q))
        return jax.tree.map(lambda a: a[0], out)

    @one.def_vmap
    def _rule(axis_size, in_batched, y, q):
        y_b, q_b = in_batched

        def widen(a, batched):
            a = jnp.asarray(a)
            return a if batched else jnp.broadcast_to(a, (axis_size, *a.shape))

        out = batch(widen(y, y_b), jax.tree.map(widen, q, q_b))
        return out, jax.tree.map(lambda _: True, out)

    return one(y0, p)


def _initial_state(system: System, x0, xdot0):
    d = system.dof
    return jnp.concatenate(
        [jnp.asarray(x0, jnp.float64).reshape(d), jnp.asarray(xdot0, jnp.float64).reshape(d)]
    )


def solve_system(system: System, x0, xdot0, p, settings: Settings) -> dict:
    """One trajectory of `system` from (x0, x'0) (each of shape (dof,)); see `solve`."""
    solve = _solve_lean if settings.uses_lean else _solve_diffrax
    raw = solve(system, _initial_state(system, x0, xdot0), p, settings)
    return _outcome(system, p, settings, raw)


def solve_systems(system: System, x0, xdot0, p, settings: Settings) -> dict:
    """`solve_system` over a batch: x0, xdot0 (B, dof) and every leaf of `p` with a leading axis B;
    every result with a leading axis B. The same numbers as `jax.vmap(solve_system)`, with the lean
    solver traced once (under `vmap` its batching rule traces it a second time)."""
    if not settings.uses_lean:
        return jax.vmap(lambda a, b, q: solve_system(system, a, b, q, settings))(x0, xdot0, p)
    y0 = jax.vmap(lambda a, b: _initial_state(system, a, b))(x0, xdot0)
    raw = _lean_batch(system, settings)(y0, p)
    return jax.vmap(lambda q, r: _outcome(system, q, settings, r))(p, raw)


def _outcome(system: System, p, settings: Settings, raw) -> dict:
    """The results of one solve from its raw outcome (the tuple of `_solve_diffrax`): the status
    code, the saved samples (NaN after a stop), the branch it settled on."""
    d = system.dof
    ys, t_end, y_end, ok, step_limit, hit_singular, hit_diverge = raw
    x_end, v_end = y_end[:d], y_end[d:]
    # a velocity blow-up while the singular indicator is falling is the approach to the singular set
    _, falling_rate = jax.jvp(lambda x: system.singular(x, p), (x_end,), (v_end,))
    into_singularity = jnp.all(jnp.abs(x_end) <= settings.diverge) & (falling_rate < 0)
    status = jnp.where(
        ok,
        OK,
        jnp.where(
            hit_singular | (hit_diverge & into_singularity),
            SINGULAR,
            jnp.where(hit_diverge, DIVERGED, jnp.where(step_limit, STEP_LIMIT, FAILED)),
        ),
    ).astype(jnp.int8)
    ys = jnp.where(jnp.isfinite(ys), ys, jnp.nan)

    # the equilibrium it settled on (same parameters), -1 if none
    eq = system.equilibria(p)
    scale = jnp.maximum(1.0, jnp.max(jnp.abs(eq), axis=1))
    near = jnp.max(jnp.abs(eq - x_end[None, :]), axis=1) <= settings.settle_tol * scale
    near = near & (jnp.max(jnp.abs(v_end)) <= settings.settle_tol * scale) & (status == OK)
    near = near & jnp.all(jnp.isfinite(eq), axis=1)
    settled = jnp.where(jnp.any(near), jnp.argmax(near), -1).astype(jnp.int8)
    return {
        "x": ys[:, :d],
        "xdot": ys[:, d:],
        "status": status,
        "settled_branch": settled,
        "t_end": jnp.where(jnp.isfinite(t_end), t_end, jnp.nan),
    }
