r"""A lean batched explicit Runge–Kutta 5(4) solver for ensembles of small ODE systems.

For many independent solves of a small first-order system $y' = f(t, y; p)$ (here (3.38) in first-order
form) a general solver under `vmap` steps every trajectory in lockstep, as many steps as the slowest
one, and pays its per-step bookkeeping for each. This module does the same arithmetic as diffrax's
`Dopri5` / `Tsit5` with its `PIDController` (the defaults: an I controller) and `SaveAt(ts=...)`, in one
`lax.while_loop` over a fixed number of *lanes*: each lane integrates one trajectory, and when it
finishes its results are written out and the lane takes the next waiting trajectory, so no lane waits
for the slowest member of the batch (compaction by refilling).

The step, exactly as diffrax 0.7 does it (so the two agree to rounding, and step for step):

* stages $k_i = \Delta t\, f(t + c_i \Delta t, y + \sum_j a_{ij} k_j)$, first same as last (FSAL);
  $y_1 = y + \sum_i b_i k_i$, error estimate $e = \sum_i (b_i - \hat b_i) k_i$, NaN entries of $e$ set
  to $\infty$;
* error norm: the RMS over components of $e / (\mathrm{atol} + \mathrm{rtol}\max(|y|, |y_1|))$ ($y_1$
  replaced by $y$ where it has a NaN); the step is kept if the norm $\varepsilon < 1$;
* next step $\Delta t \cdot \mathrm{clip}(0.9\,\varepsilon^{-1/5}, 1, 10)$ after a kept step and
  $\Delta t \cdot \mathrm{clip}(0.9\,\varepsilon^{-1/5}, 0.2, 0.9)$ after a rejected one (5: diffrax's
  `error_order` of both tableaux); a next step end within
  100 ulp of $t_1$ (or past it) is put at $t_1$ (after a rejection: half way to $t_1$);
* the first step `dt0`, or 0.01 without one: what `diffrax.diffeqsolve` takes (diffrax 0.7 wraps the
  term before its Hairer-rule `_select_initial_step`, which then falls back to 0.01 for a term that is
  not a bare `ODETerm`; measured: the first attempted step of every solve is 0.01);
* saved times by each tableau's own dense output over the accepted step that contains them (Dopri5: the
  4th-order polynomial through $y$, $y_1$, the midpoint $y + \sum_i c^{mid}_i k_i$ and the end slopes;
  Tsit5: Tsitouras' $b_i(\theta)$);
* after every step (kept or not) the stop conditions are evaluated on the current state; the first
  condition that holds (in order) ends the solve with `EVENT` at the end of that step (saved times up to
  it are filled); `max_steps` counts attempted steps (kept or rejected) and ends with `MAX_STEPS`.

Everything is a pure function of arrays: the model's parameters travel in a traced pytree, so a sweep
over parameter values never recompiles. The settings (`Options`) are static.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

__all__ = [
    "OK",
    "EVENT",
    "MAX_STEPS",
    "Tableau",
    "DOPRI5",
    "TSIT5",
    "TABLEAUX",
    "Options",
    "rk_step",
    "fixed_step_solve",
    "solve_batch",
    "default_lanes",
]

#: `solve_batch` results per trajectory
OK, EVENT, MAX_STEPS = 0, 1, 2


@dataclasses.dataclass(frozen=True)
class Tableau:
    """An explicit FSAL Runge–Kutta pair: `a` (rows of the lower triangle, stage 2 on), weights `b`,
    error weights `b_err` (= b - b̂), nodes `c` (stage 2 on), the order of `b`, and the dense output
    (`"dopri5"`: `c_mid` of the midpoint polynomial; `"tsit5"`: Tsitouras' b(θ))."""

    name: str
    a: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    b_err: tuple[float, ...]
    c: tuple[float, ...]
    order: int
    dense: str
    c_mid: tuple[float, ...] = ()

    @property
    def stages(self) -> int:
        return len(self.b)


DOPRI5 = Tableau(
    name="Dopri5",
    a=(
        (1 / 5,),
        (3 / 40, 9 / 40),
        (44 / 45, -56 / 15, 32 / 9),
        (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
        (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
        (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84),
    ),
    b=(35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0.0),
    b_err=(
        35 / 384 - 1951 / 21600,
        0.0,
        500 / 1113 - 22642 / 50085,
        125 / 192 - 451 / 720,
        -2187 / 6784 - -12231 / 42400,
        11 / 84 - 649 / 6300,
        -1.0 / 60.0,
    ),
    c=(1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0),
    order=5,
    dense="dopri5",
    c_mid=(
        6025192743 / 30085553152 / 2,
        0.0,
        51252292925 / 65400821598 / 2,
        -2691868925 / 45128329728 / 2,
        187940372067 / 1594534317056 / 2,
        -1776094331 / 19743644256 / 2,
        11237099 / 235043384 / 2,
    ),
)

# Tsitouras (2011), Table 1, to double precision
_T_B = (
    0.09646076681806522951816731316512876333711995238157997181903319145764851595234062815396,
    1 / 100,
    0.4798896504144995747752495322905965199130404621990332488332634944254542060153074523509,
    1.379008574103741893192274821856872770756462643091360525934940067397245698027561293331,
    -3.290069515436080679901047585711363850115683290894936158531296799594813811049925401677,
    2.324710524099773982415355918398765796109060233222962411944060046314465391054716027841,
    0.0,
)
_T_BHAT = (
    0.09468075576583945807478876255758922856117527357724631226139574065785592789071067303271,
    0.009183565540343253096776363936645313759813746240984095238905939532922955247253608687270,
    0.4877705284247615707855642599631228241516691959761363774365216240304071651579571959813,
    1.234297566930478985655109673884237654035539930748192848315425833500484878378061439761,
    -2.707712349983525454881109975059321670689605166938197378763992255714444407154902012702,
    1.866628418170587035753719399566211498666255505244122593996591602841258328965767580089,
    1 / 66,
)
TSIT5 = Tableau(
    name="Tsit5",
    a=(
        (161 / 1000,),
        (
            -0.008480655492356988544426874250230774675121177393430391537369234245294192976164141156943,
            0.3354806554923569885444268742502307746751211773934303915373692342452941929761641411569,
        ),
        (
            2.897153057105493432130432594192938764924887287701866490314866693455023795137503079289,
            -6.359448489975074843148159912383825625952700647415626703305928850207288721235210244366,
            4.362295432869581411017727318190886861027813359713760212991062156752264926097707165077,
        ),
        (
            5.325864828439256604428877920840511317836476253097040101202360397727981648835607691791,
            -11.74888356406282787774717033978577296188744178259862899288666928009020615663593781589,
            7.495539342889836208304604784564358155658679161518186721010132816213648793440552049753,
            -0.09249506636175524925650207933207191611349983406029535244034750452930469056411389539635,
        ),
        (
            5.861455442946420028659251486982647890394337666164814434818157239052507339770711679748,
            -12.92096931784710929170611868178335939541780751955743459166312250439928519268343184452,
            8.159367898576158643180400794539253485181918321135053305748355423955009222648673734986,
            -0.07158497328140099722453054252582973869127213147363544882721139659546372402303777878835,
            -0.02826905039406838290900305721271224146717633626879770007617876201276764571291579142206,
        ),
        _T_B[:6],
    ),
    b=_T_B,
    b_err=tuple(b - bh for b, bh in zip(_T_B, _T_BHAT, strict=True)),
    c=(
        161 / 1000,
        327 / 1000,
        9 / 10,
        0.9800255409045096857298102862870245954942137979563024768854764293221195950761080302604,
        1.0,
        1.0,
    ),
    order=5,
    dense="tsit5",
)

#: the tableaux by the solver names of a trajectories block
TABLEAUX = {"Dopri5": DOPRI5, "Tsit5": TSIT5}

#: diffrax's PIDController defaults (an I controller): safety, factormin, factormax
SAFETY, FACTOR_MIN, FACTOR_MAX = 0.9, 0.2, 10.0
#: finished lanes are written out and refilled every this many passes (a lane waits at most that long)
REFILL_EVERY = 8
#: the first step of `diffrax.diffeqsolve` with `dt0=None` and a `PIDController` (see the docstring)
DIFFRAX_DT0 = 0.01


@dataclasses.dataclass(frozen=True)
class Options:
    """The static settings of a `solve_batch` call (constants of a run).

    `ts`: the saved times (ascending, within [t0, t1]); `dt0`: the first step (None: 0.01, as diffrax);
    `lanes`: how many trajectories are stepped together (None: `default_lanes`)."""

    t0: float
    t1: float
    ts: tuple[float, ...]
    rtol: float = 1e-8
    atol: float = 1e-8
    max_steps: int = 16384
    dt0: float | None = None
    tableau: Tableau = TSIT5
    lanes: int | None = None


def default_lanes(batch: int) -> int:
    """Lanes for a batch: at most 512. Measured on (3.38) (16,000 trajectories, one CPU core): 256 to
    1,024 lanes cost the same per lane and step, 4,096 lanes 1.5x to 2x more (the lane state outgrows the
    caches), and fewer lanes than the batch keep them full while the long solves finish (94% of the
    lane passes do work at 512 lanes, 72% at 4,096)."""
    return min(batch, 512)


def _rms(v):
    return jnp.sqrt(jnp.mean(v * v))


def rk_step(field, tab: Tableau, t, dt, y, f0, args):
    """One step of `tab` from (t, y) with f(t, y) = `f0`, for one trajectory.

    Returns (y1, error estimate, stages k (list of dt·f), f(t + dt, y1)) (FSAL: the last stage)."""
    k = [dt * f0]
    f = f0
    for ci, row in zip(tab.c, tab.a, strict=True):
        yi = y
        for aij, kj in zip(row, k, strict=False):
            if aij != 0.0:
                yi = yi + aij * kj
        f = field(t + ci * dt, yi, args)
        k.append(dt * f)
    y1 = y
    for bi, ki in zip(tab.b, k, strict=True):
        if bi != 0.0:
            y1 = y1 + bi * ki
    err = sum(ei * ki for ei, ki in zip(tab.b_err, k, strict=True) if ei != 0.0)
    return y1, err, k, f


def _dense_coefficients(tab: Tableau, y0, y1, k):
    """What the dense output of one step needs, stacked (m, n)."""
    if tab.dense == "dopri5":
        ymid = y0 + sum(c * ki for c, ki in zip(tab.c_mid, k, strict=True) if c != 0.0)
        f0, f1 = k[0], k[-1]
        a = 2 * (f1 - f0) - 8 * (y1 + y0) + 16 * ymid
        b = 5 * f0 - 3 * f1 + 18 * y0 + 14 * y1 - 32 * ymid
        c = f1 - 4 * f0 - 11 * y0 - 5 * y1 + 16 * ymid
        return jnp.stack([a, b, c, f0, y0])
    return jnp.stack([y0, *k])


def _dense_evaluate(tab: Tableau, coeffs, theta):
    """The dense output at θ ∈ [0, 1] of a step, from `_dense_coefficients`."""
    if tab.dense == "dopri5":
        a, b, c, f0, y0 = (coeffs[i] for i in range(5))
        return (((a * theta + b) * theta + c) * theta + f0) * theta + y0
    t = theta
    w = (
        -1.0530884977290216
        * t
        * (t - 1.3299890189751412)
        * (t**2 - 1.4364028541716351 * t + 0.7139816917074209),
        0.1017 * t**2 * (t**2 - 2.1966568338249754 * t + 1.2949852507374631),
        2.490627285651252793 * t**2 * (t**2 - 2.38535645472061657 * t + 1.57803468208092486),
        -16.54810288924490272 * (t - 1.21712927295533244) * (t - 0.61620406037800089) * t**2,
        47.37952196281928122 * (t - 1.203071208372362603) * (t - 0.658047292653547382) * t**2,
        -34.87065786149660974 * (t - 1.2) * (t - 0.666666666666666667) * t**2,
        2.5 * (t - 1) * (t - 0.6) * t**2,
    )
    return coeffs[0] + sum(wi * coeffs[i + 1] for i, wi in enumerate(w))


def fixed_step_solve(field, tab: Tableau, t0, t1, n_steps: int, y0, args):
    """`n_steps` equal steps of `tab` from (t0, y0) to t1, no error control: y(t1). For one trajectory
    (convergence checks of a tableau)."""
    dt = (t1 - t0) / n_steps

    def body(i, y):
        t = t0 + i * dt
        y1, _, _, _ = rk_step(field, tab, t, dt, y, field(t, y, args), args)
        return y1

    return jax.lax.fori_loop(0, n_steps, body, y0)


def _ulp_floor(t1: float, n: int = 100) -> float:
    """t1 less n ulp (diffrax's threshold at which a step end is put at t1)."""
    t = np.float64(t1)
    for _ in range(n):
        t = np.nextafter(t, -np.inf)
    return float(t)


def solve_batch(field: Callable, stop: Callable, y0, args, opts: Options, active=None) -> dict:
    """Solve B trajectories y' = field(t, y, args_b) from y0 (B, n), each with its own args (every leaf
    of `args` has a leading axis B).

    `stop(t, y, args_b)`: the index of the first stop condition that holds at (t, y), -1 if none (one
    trajectory). `active` (B,) bool: trajectories to solve (the others are left NaN with result -1);
    None: all. Returns, per trajectory: `ys` (B, S, n) at `opts.ts` (NaN after a stop), `t_end`,
    `y_end` (B, n), `result` (int8: OK, EVENT, MAX_STEPS), `event` (int8, the stop condition, -1
    for none), `n_steps` (int32, attempted steps) and `iterations` (a scalar: the loop's passes, each
    one attempted step of every lane). Jit it (`opts` and the functions are static)."""
    tab = opts.tableau
    y0 = jnp.asarray(y0, jnp.float64)
    B, n = y0.shape
    ts = jnp.asarray(opts.ts, jnp.float64)
    S = ts.shape[0]
    W = min(B, opts.lanes or default_lanes(B))
    t0 = jnp.float64(opts.t0)
    t1 = jnp.float64(opts.t1)
    t1_floor = _ulp_floor(opts.t1)
    error_order = tab.order  # diffrax's error_order of both tableaux
    rtol, atol = opts.rtol, opts.atol
    if active is None:
        active = jnp.ones(B, bool)

    # first slopes of every trajectory, in one vectorised pass; the first step as diffrax takes it
    f_init = jax.vmap(field, in_axes=(None, 0, 0))(t0, y0, args)
    dt_init = jnp.full(B, DIFFRAX_DT0 if opts.dt0 is None else opts.dt0, jnp.float64)
    tnext_init = jnp.minimum(t0 + dt_init, t1)

    # the order in which trajectories enter the lanes: the active ones first (ordering them by an
    # expected cost, e.g. the first step, measured no better)
    order = jnp.argsort(~active, stable=True).astype(jnp.int32)
    n_active = jnp.sum(active, dtype=jnp.int32)

    def gather(idx):
        """Initial lane state of trajectories idx (clamped; callers mask)."""
        j = order[jnp.minimum(idx, B - 1)]
        return (
            j,
            y0[j],
            f_init[j],
            tnext_init[j],
            jax.tree.map(lambda a: a[j], args),
        )

    def attempt(tprev, tnext, y, f, a):
        """One attempted step of one lane: the kept state, the controller's next interval, and the
        dense output of the attempted step."""
        dt = tnext - tprev
        y1, err, k, f1 = rk_step(field, tab, tprev, dt, y, f, a)
        err = jnp.where(jnp.isnan(err), jnp.inf, err)
        y1c = jnp.where(jnp.any(jnp.isnan(y1)), y, y1)
        scaled = _rms(err / (atol + jnp.maximum(jnp.abs(y), jnp.abs(y1c)) * rtol))
        keep = scaled < 1
        inv = 1.0 / scaled
        factor = jnp.clip(
            SAFETY * inv ** (1.0 / error_order),
            jnp.where(keep, 1.0, FACTOR_MIN),
            jnp.where(keep, FACTOR_MAX, SAFETY),
        )
        new_dt = dt * factor
        next0 = jnp.where(keep, tnext, tprev)
        next1 = next0 + new_dt
        new_prev = jnp.minimum(next0, t1)
        new_next = jnp.where(
            next1 > t1_floor, jnp.where(keep, t1, new_prev + 0.5 * (t1 - new_prev)), next1
        )
        y_new = jnp.where(keep, y1, y)
        f_new = jnp.where(keep, f1, f)
        dense = _dense_coefficients(tab, y, y1, k)
        return keep, new_prev, new_next, y_new, f_new, dense

    v_attempt = jax.vmap(attempt)
    v_stop = jax.vmap(stop)
    v_dense = jax.vmap(lambda c, th: _dense_evaluate(tab, c, th))

    lane0 = jnp.arange(W, dtype=jnp.int32)
    j0, y_l, f_l, tn_l, a_l = gather(lane0)
    live0 = lane0 < n_active
    n_rows = B * S  # the saved samples, (trajectory, time) rows of n components
    init = dict(
        slot=jnp.where(live0, lane0, B),  # position in `order`; B: an idle lane
        done=jnp.zeros(W, bool),  # finished, waiting for the next refill
        traj=j0,
        tprev=jnp.full(W, t0),
        tnext=tn_l,
        y=y_l,
        f=f_l,
        a=a_l,
        save=jnp.zeros(W, jnp.int32),
        steps=jnp.zeros(W, jnp.int32),
        res=jnp.zeros(W, jnp.int8),
        ev=jnp.zeros(W, jnp.int8),
        queue=jnp.minimum(jnp.int32(W), n_active),
        ys=jnp.full((n_rows, n), jnp.nan),
        t_end=jnp.full(B, jnp.nan),
        y_end=jnp.full((B, n), jnp.nan),
        result=jnp.full(B, -1, jnp.int8),
        event=jnp.full(B, -1, jnp.int8),
        n_steps=jnp.zeros(B, jnp.int32),
        iterations=jnp.int32(0),
    )

    def lanes(m, new, old):
        return jnp.where(m.reshape(m.shape + (1,) * (new.ndim - 1)), new, old)

    def flush_refill(s):
        """Write out the finished lanes and give them the next waiting trajectories."""
        done = s["done"]
        row = jnp.where(done, s["traj"], B)
        out = {
            "t_end": s["t_end"].at[row].set(s["tprev"], mode="drop", unique_indices=True),
            "y_end": s["y_end"].at[row].set(s["y"], mode="drop", unique_indices=True),
            "result": s["result"].at[row].set(s["res"], mode="drop", unique_indices=True),
            "event": s["event"].at[row].set(s["ev"], mode="drop", unique_indices=True),
            "n_steps": s["n_steps"].at[row].set(s["steps"], mode="drop", unique_indices=True),
        }
        nxt = s["queue"] + jnp.cumsum(done, dtype=jnp.int32) - 1
        refill = done & (nxt < n_active)
        j, y_n, f_n, tn_n, a_n = gather(nxt)
        return {
            **s,
            **out,
            "slot": jnp.where(done, jnp.where(refill, nxt, B), s["slot"]),
            "done": jnp.zeros(W, bool),
            "traj": lanes(refill, j, s["traj"]),
            "tprev": lanes(refill, jnp.full(W, t0), s["tprev"]),
            "tnext": lanes(refill, tn_n, s["tnext"]),
            "y": lanes(refill, y_n, s["y"]),
            "f": lanes(refill, f_n, s["f"]),
            "a": jax.tree.map(lambda new, old: lanes(refill, new, old), a_n, s["a"]),
            "save": lanes(refill, jnp.zeros(W, jnp.int32), s["save"]),
            "steps": lanes(refill, jnp.zeros(W, jnp.int32), s["steps"]),
            "queue": s["queue"] + jnp.sum(done, dtype=jnp.int32),
        }

    def cond(s):
        return jnp.any(s["slot"] < B)

    def body(s):
        live = (s["slot"] < B) & ~s["done"]
        keep, tprev, tnext, y, f, dense = v_attempt(s["tprev"], s["tnext"], s["y"], s["f"], s["a"])
        keep = keep & live
        # saved times inside the attempted step, if it was kept
        t_lo, t_hi = s["tprev"], s["tnext"]
        width = t_hi - t_lo
        base = s["traj"] * S

        def pending(k):
            return keep & (k < S) & (ts[jnp.minimum(k, S - 1)] <= t_hi)

        def save_body(c):
            ys, k = c
            due = pending(k)
            kc = jnp.minimum(k, S - 1)
            theta = jnp.where(width == 0, 0.0, (ts[kc] - t_lo) / width)
            val = v_dense(dense, theta)  # (W, n)
            # one row of n values per lane (a row index per lane, not one per value: measured 7%
            # faster on (3.38), where this scatter is a third of the loop's time)
            at = jnp.where(due, base + kc, n_rows)
            ys = ys.at[at].set(val, mode="drop", unique_indices=True)
            return ys, k + due.astype(jnp.int32)

        ys, save = jax.lax.while_loop(
            lambda c: jnp.any(pending(c[1])), save_body, (s["ys"], s["save"])
        )

        steps = s["steps"] + live.astype(jnp.int32)
        ev = v_stop(tprev, y, s["a"])
        finished = live & ((ev >= 0) | (tprev >= t1) | (steps >= opts.max_steps))
        res = jnp.where(ev >= 0, EVENT, jnp.where(tprev >= t1, OK, MAX_STEPS)).astype(jnp.int8)
        s = {
            **s,
            "done": s["done"] | finished,
            "tprev": jnp.where(live, tprev, s["tprev"]),
            "tnext": jnp.where(live, tnext, s["tnext"]),
            "y": lanes(live, y, s["y"]),
            "f": lanes(live, f, s["f"]),
            "save": save,
            "steps": steps,
            "res": jnp.where(finished, res, s["res"]),
            "ev": jnp.where(finished, ev.astype(jnp.int8), s["ev"]),
            "ys": ys,
            "iterations": s["iterations"] + 1,
        }
        # refill every `REFILL_EVERY` passes, or when no lane is running
        flush = (s["iterations"] % REFILL_EVERY == 0) | ~jnp.any((s["slot"] < B) & ~s["done"])
        return jax.lax.cond(flush, flush_refill, lambda s: s, s)

    s = jax.lax.while_loop(cond, body, init)
    out = {k: s[k] for k in ("t_end", "y_end", "result", "event", "n_steps", "iterations")}
    return {"ys": s["ys"].reshape(B, S, n), **out}
