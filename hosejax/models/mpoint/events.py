r"""Bifurcation events of the m-point tube along one parameter axis.

The axis is sampled; at every sample all equilibria in the search box are found (multi-start Newton,
`hosejax.numerics.roots`) with their stability (eigenvalues of the autodiff Jacobian of the first-order
form of (4.9), `equations.linearization`). Equilibria are followed from sample to sample by
**continuation** on the static equations $R(x, 0, 0; v) = 0$ of (4.9):

* each equilibrium of a sample is continued to the next sample (and each of the next sample back), by
  steps of an Euler predictor along the tangent $\dot x = -R_x^{-1}R_v$ and an undamped Newton corrector.
  A step is accepted when Newton converges (max $|R| \le$ `ftol`), contracts (the second correction at
  most half the first) and stays close to the predictor (the correction at most a quarter of the
  predicted move); else it is halved (`_MAX_HALVINGS` times at most: then the branch is taken to end
  there, a fold);
* the match between two samples is accepted when it is unique: every continued point lands on an
  equilibrium of the other sample's set, the forward and backward continuations agree (a -> b and
  b -> a) and no two branches land on the same root. Otherwise the largest step of that interval is
  halved and both continuations are redone (`_MAX_REFINEMENTS` times at most; what is still ambiguous
  then, e.g. where equilibria closer than `xtol` were found as one at a sample, is followed no further
  across that interval, so its events there are missed rather than invented).

Events:

* **fold** (saddle-node): two equilibria whose continuation fails between two samples (or, backwards,
  two that appear there) merge there; the value is refined by bisection on whether the pair still
  exists (Newton from the pair converges to two distinct roots), to ~1e-10 relative. `x` is the double
  root (the one of the pair's mean and the pair itself with the smallest residual at the value).
* **stability_change**: a followed equilibrium whose stability flips; refined by bisection on the sign of
  the largest real part of its eigenvalues, the equilibrium at each midpoint continued (as above) from
  the end of the bracket on the same branch. `x` is *that branch's* equilibrium at the event value:
  for branch 0 (x = 0 losing or gaining stability) it is 0; at the point where x = 0 loses stability
  (a double zero eigenvalue, thesis (3.49) defaults: u0 = 0.12138...) four branches, (0, 0), (s, 0),
  (0, s) and (s, s) for n = 3, meet at x = 0, and the event of the branch that takes over (gains
  stability) reports that branch's own point, which tends to 0 there. Branches that close together
  are resolved only down to about 1e-8 in x (rounding), so that event usually keeps a bracket of that
  order. `kind` is `real` when the crossing eigenvalue is real (a zero eigenvalue) and `hopf` when it is
  a complex pair. Where the continuation fails part-way, the event keeps its bracket: `refined` is false
  and `bracket` = (lo, hi).

Every reported `x` is checked to be an equilibrium at the reported value: max $|R(x, 0, 0)|$ at most
`RESIDUAL_RTOL` $\cdot \max(1, |x|_\infty)$ (after Newton polishing there if needed); an event whose
point cannot be made one is not reported.

Events closer than one sample spacing, or a branch that changes stability and back between two samples,
can be missed: raise `num`.
"""

from __future__ import annotations

import logging

import jax
import jax.numpy as jnp
import numpy as np

from hosejax.models.mpoint import equations as mpoint
from hosejax.models.tube3.events import Event, _at
from hosejax.models.tube3.params import Tube3Params
from hosejax.numerics import crossings
from hosejax.numerics.roots import Search, newton
from hosejax.progress import Progress

__all__ = ["scan", "RESIDUAL_RTOL"]

LOGGER = logging.getLogger(__name__)

_BISECTION_STEPS = 45
#: Newton iterations of the continuation corrector (undamped, from the predictor)
_CORRECTOR_ITERATIONS = 10
#: step halvings below the largest step before a continuation gives up (the branch ends: a fold)
_MAX_HALVINGS = 20
#: loop iterations of one continuation at most (steps accepted and rejected together)
_MAX_LOOP = 200
#: halvings of an interval's largest step while its match is not unique (2^this < _MAX_LOOP)
_MAX_REFINEMENTS = 6
#: continuations run in batches of this many (one compiled shape)
_CHUNK = 256
#: a reported x is an equilibrium when max |R(x, 0, 0)| <= RESIDUAL_RTOL * max(1, |x|)
RESIDUAL_RTOL = 1e-8


class _Kernels:
    """The jitted pieces of a scan, compiled once per (structure, axis, search) and reused."""

    def __init__(self, model: mpoint.MPoint, axis: str, search: Search):
        self.model, self.axis, self.search = model, axis, search
        starts = jnp.asarray(search.start_points(model.dof))
        ftol = search.ftol

        def analyze(v, p):
            return mpoint.analyze(model, _at(p, axis, v), starts, search)

        def static(x, v, p):  # R(x, 0, 0) of (4.9) at axis value v: zero at the equilibria
            return mpoint.steady_residual(model, x, _at(p, axis, v))

        def solve(v, guess, p):
            return newton(lambda x: static(x, v, p), guess, search.max_iterations)

        def tangent(x, v, p):  # dx/dv = -R_x^{-1} R_v along the branch (implicit function theorem)
            jac = jax.jacfwd(static)(x, v, p)
            _, r_v = jax.jvp(lambda w: static(x, w, p), (v,), (jnp.ones_like(v),))
            t = -jnp.linalg.solve(jac, r_v)
            return jnp.where(jnp.all(jnp.isfinite(t)), t, jnp.zeros_like(t))

        def corrector(v, x_pred, p):
            # undamped Newton; returns the first two corrections and the largest of the last ones (the
            # rounding noise of the root once converged: large near a point where branches meet)
            def body(i, c):
                x, d1, d2, noise = c
                r = static(x, v, p)
                dx = jnp.linalg.solve(jax.jacfwd(static)(x, v, p), r)
                n = jnp.max(jnp.abs(dx))
                tail = i >= _CORRECTOR_ITERATIONS // 2
                return (
                    x - dx,
                    jnp.where(i == 0, n, d1),
                    jnp.where(i == 1, n, d2),
                    jnp.where(tail, jnp.maximum(noise, n), noise),
                )

            zero, inf = jnp.float64(0.0), jnp.float64(jnp.inf)
            x, d1, d2, noise = jax.lax.fori_loop(
                0, _CORRECTOR_ITERATIONS, body, (x_pred, inf, inf, zero)
            )
            return x, jnp.max(jnp.abs(static(x, v, p))), d1, d2, noise

        def continuation(v0, v1, x0, h0, p):
            """Follow the equilibrium x0 at v0 to v1 (largest step |h0|): (x1, ok, failed), `failed`
            when the step fell below the smallest (the branch ends: a fold), neither when the loop ran
            out of iterations."""
            span = v1 - v0
            direction = jnp.where(span >= 0, 1.0, -1.0)
            h_max = jnp.abs(h0)
            h_min = h_max * 0.5**_MAX_HALVINGS
            tiny = 1e-9 * jnp.maximum(1.0, jnp.max(jnp.abs(x0)))

            def cond(c):
                v, x, h, done, failed, k = c
                return ~done & ~failed & (k < _MAX_LOOP)

            def body(c):
                v, x, h, done, failed, k = c
                left = jnp.abs(v1 - v)
                last = h >= left * (1 - 1e-12)
                v_new = jnp.where(last, v1, v + direction * h)
                move = (v_new - v) * tangent(x, v, p)
                x_pred = x + move
                x_new, res, d1, d2, noise = corrector(v_new, x_pred, p)
                size = jnp.max(jnp.abs(x_new))
                ok = (
                    jnp.all(jnp.isfinite(x_new))
                    & (res <= ftol)
                    # converged to rounding, and that noise small against the root itself
                    & ((noise <= 1e-3 * size) | (noise <= 1e-13 * jnp.maximum(1.0, size)))
                    # Newton contracts (quadratic basin) and stays near the predictor
                    & (d2 <= 0.5 * d1 + 2.0 * noise)
                    & (
                        jnp.max(jnp.abs(x_new - x_pred))
                        <= 0.25 * jnp.max(jnp.abs(move)) + tiny + 2.0 * noise
                    )
                )
                h_next = jnp.where(ok, jnp.minimum(2.0 * h, h_max), 0.5 * h)
                return (
                    jnp.where(ok, v_new, v),
                    jnp.where(ok, x_new, x),
                    h_next,
                    ok & last,
                    ~ok & (h_next < h_min),
                    k + 1,
                )

            start = jnp.all(jnp.isfinite(x0))
            x_safe = jnp.where(start, x0, 0.0)
            init = (v0, x_safe, h_max, span == 0, ~start, jnp.int32(0))
            _, x, _, done, failed, _ = jax.lax.while_loop(cond, body, init)
            return x, done & start, failed & ~done

        def follow(v0, v1, x0, p):  # continuation to v1 and the stability there
            x, ok, _ = continuation(v0, v1, x0, v1 - v0, p)
            lam_re, lam_im = mpoint.leading_eigenvalue(model, x, _at(p, axis, v1))
            return x, ok, lam_re, lam_im, jnp.max(jnp.abs(static(x, v1, p)))

        tol = search.xtol * 10

        def fold_bisection(lo, hi, pair, p, lost):
            # the pair exists at lo (`lost`) or at hi (gained); the side at v is whether Newton from the
            # pair at that end converges to two distinct roots; the pair found replaces it there
            def step(mid, pair_lo, pair_hi):
                a, b = jax.tree.map(lambda u, w: jnp.where(lost, u, w), pair_lo, pair_hi)
                xa, ra = solve(mid, a, p)
                xb, rb = solve(mid, b, p)
                scale = jnp.max(jnp.abs(xa))
                apart = jnp.max(jnp.abs(xa - xb)) > tol * jnp.where(scale > 1.0, scale, 1.0)
                return (ra <= ftol * 10) & (rb <= ftol * 10) & apart, (xa, xb)

            return crossings.bisect_tracking(
                step, lo, hi, pair, pair, _BISECTION_STEPS, side_lo=lost
            )

        def stability_bisection(lo, hi, x_lo, x_hi, stable_lo, p):
            # the side is stability (largest Re < 0) of the equilibrium continued to the midpoint from
            # the lower end of the bracket (else from the upper end); the state of an end is (v, x)
            def step(mid, s_lo, s_hi):
                def from_end(s):
                    x, ok, _ = continuation(s[0], mid, s[1], mid - s[0], p)
                    return x, ok

                first = from_end(s_lo)
                x, ok = jax.lax.cond(first[1], lambda: first, lambda: from_end(s_hi))
                lam_re, _ = mpoint.leading_eigenvalue(model, x, _at(p, axis, mid))
                return lam_re < 0, (mid, x), ok

            return crossings.bisect_tracking(
                step,
                lo,
                hi,
                (lo, x_lo),
                (hi, x_hi),
                _BISECTION_STEPS,
                side_lo=stable_lo,
                can_fail=True,
            )

        def polish(v, x, p):  # a few undamped Newton steps at v: the residual and the point
            x_new, res, _, _, _ = corrector(v, x, p)
            return x_new, res, jnp.max(jnp.abs(static(x, v, p)))

        self.analyze = jax.jit(jax.vmap(analyze, in_axes=(0, None)))
        self.continuation = jax.jit(jax.vmap(continuation, in_axes=(0, 0, 0, 0, None)))
        self.follow = jax.jit(follow)
        self.fold_bisection = jax.jit(fold_bisection)
        self.stability_bisection = jax.jit(stability_bisection)
        self.polish = jax.jit(polish)

    def sample(self, values, p):
        return jax.tree.map(np.asarray, self.analyze(jnp.asarray(values), p))

    def continue_all(self, v0, v1, x0, h0, p, desc="scan: continuations"):
        """Continuations of the rows of x0 from v0 to v1 (numpy in and out, in fixed-size batches)."""
        n = len(v0)
        xs, oks, fails = np.full((n, x0.shape[1]), np.nan), np.zeros(n, bool), np.zeros(n, bool)
        with Progress(n, "branches", desc=desc) as bar:
            for a in range(0, n, _CHUNK):
                b = min(n, a + _CHUNK)
                take = np.minimum(np.arange(a, a + _CHUNK), n - 1)  # padding repeats the last row
                x, ok, failed = self.continuation(
                    jnp.asarray(v0[take], jnp.float64),
                    jnp.asarray(v1[take], jnp.float64),
                    jnp.asarray(x0[take], jnp.float64),
                    jnp.asarray(h0[take], jnp.float64),
                    p,
                )
                xs[a:b], oks[a:b] = np.asarray(x)[: b - a], np.asarray(ok)[: b - a]
                fails[a:b] = np.asarray(failed)[: b - a]
                bar.update(b - a)
        return xs, oks, fails


_KERNELS: dict = {}  # compiled kernels, by (structure, axis, search)


def _kernels(model, axis, search) -> _Kernels:
    key = (model, axis, search)
    if key not in _KERNELS:
        _KERNELS[key] = _Kernels(model, axis, search)
    return _KERNELS[key]


def _landing(x, roots, rows, xtol):
    """Index (into `rows`) of the root of `roots[rows]` that x lands on (within xtol relative), or -1."""
    if len(rows) == 0 or not np.all(np.isfinite(x)):
        return -1
    dist = np.max(np.abs(roots[rows] - x[None, :]), axis=1) / max(1.0, float(np.max(np.abs(x))))
    j = int(np.argmin(dist))
    return j if dist[j] <= xtol else -1


def _follow_branches(k: _Kernels, p, values, roots):
    """The branches followed across every interval [v_i, v_{i+1}] by continuation (module doc).

    Returns, per interval, (pairs, lost, gained): `pairs` the matched (row at i, row at i + 1), `lost`
    the rows at i whose continuation failed (they end in the interval), `gained` the rows at i + 1
    whose continuation back failed (they begin in it)."""
    n_int = len(values) - 1
    finite = [np.flatnonzero(np.isfinite(r[:, 0])) for r in roots]
    xtol = max(k.search.xtol, 1e-9)
    result = [None] * n_int
    todo = list(range(n_int))
    for refinement in range(_MAX_REFINEMENTS + 1):
        final = refinement == _MAX_REFINEMENTS
        tasks = []  # (interval, direction, row)
        for i in todo:
            tasks += [(i, +1, a) for a in finite[i]] + [(i, -1, b) for b in finite[i + 1]]
        if not tasks:
            break
        v0 = np.array([values[i] if d > 0 else values[i + 1] for i, d, _ in tasks])
        v1 = np.array([values[i + 1] if d > 0 else values[i] for i, d, _ in tasks])
        x0 = np.array([roots[i if d > 0 else i + 1][r] for i, d, r in tasks])
        h0 = (v1 - v0) * 0.5**refinement
        LOGGER.debug(
            "scan: following %s branch pieces over %d intervals (pass %d, first step 2^-%d of an "
            "interval)",
            f"{len(tasks):,}",
            len(todo),
            refinement + 1,
            refinement,
        )
        desc = "scan: continuations" + (f" (pass {refinement + 1})" if refinement else "")
        xs, oks, fails = k.continue_all(v0, v1, x0, h0, p, desc)
        per = {i: ({}, {}) for i in todo}
        for (i, d, r), x, ok, failed in zip(tasks, xs, oks, fails, strict=True):
            other = finite[i + 1] if d > 0 else finite[i]
            # the row it lands on; -1 no root of the other sample (or undecided), -2 the branch ends
            j = _landing(x, roots[i + 1] if d > 0 else roots[i], other, xtol) if ok else -1
            j = -2 if failed else j
            per[i][0 if d > 0 else 1][int(r)] = int(other[j]) if j >= 0 else j
        again = []
        for i in todo:
            fwd, bwd = per[i]
            # mutually consistent pairs; failures; anything else (a landing on no root, or not back)
            pairs = [(a, b) for a, b in fwd.items() if b >= 0 and bwd.get(b) == a]
            hit_a = {a for a, b in pairs}
            hit_b = {b for a, b in pairs}
            lost = [a for a, b in fwd.items() if b == -2 and a not in bwd.values()]
            gained = [b for b, a in bwd.items() if a == -2 and b not in fwd.values()]
            unique = all(a in hit_a or a in lost for a in fwd) and all(
                b in hit_b or b in gained for b in bwd
            )
            if unique or final:
                result[i] = (sorted(pairs), lost, gained)
            else:
                again.append(i)
        todo = again
    return result


def _residual_ok(res, x):
    return bool(np.isfinite(res)) and res <= RESIDUAL_RTOL * max(1.0, float(np.max(np.abs(x))))


def _certified(k: _Kernels, p, value, x):
    """x as an equilibrium at `value` (polished by Newton there if needed), or None if it is none."""
    x_new, res_new, res = k.polish(jnp.float64(value), jnp.asarray(x, jnp.float64), p)
    x, res, x_new, res_new = np.asarray(x), float(res), np.asarray(x_new), float(res_new)
    near = np.max(np.abs(x_new - x)) <= 1e-6 * max(1.0, float(np.max(np.abs(x))))
    if near and res_new <= res and _residual_ok(res_new, x_new):
        return x_new  # polished: the same point to 1e-6, with a smaller residual
    return x if _residual_ok(res, x) else None


def scan(
    model: mpoint.MPoint,
    p: Tube3Params,
    axis: str,
    start: float,
    stop: float,
    num: int = 201,
    search: Search | None = None,
) -> list[Event]:
    """Folds and stability changes of the m-point tube along `axis` in [start, stop] (see module doc)."""
    from hosejax.models.tube3.events import _validate_axis

    _validate_axis(p, axis, start, stop, num)
    search = search or Search()
    k = _kernels(model, axis, search)
    values = np.linspace(start, stop, int(num))
    LOGGER.info(
        "scan: equilibria at %d values of %s (%s Newton starts each)",
        len(values),
        axis,
        f"{search.starts:,}",
    )
    out = k.sample(values, p)
    roots, stable = out["x"], out["stable"]
    events: list[Event] = []
    followed = _follow_branches(k, p, values, roots)
    for i, (pairs, lost, gained) in _counted(followed, "intervals", "scan: refining events"):
        ra, rb = roots[i], roots[i + 1]
        # folds: two equilibria vanish (or appear) together
        for side, idx, rows in (("lost", list(lost), ra), ("gained", list(gained), rb)):
            while len(idx) >= 2:
                first = idx.pop(0)
                mate = min(idx, key=lambda j: np.max(np.abs(rows[j] - rows[first])))
                idx.remove(mate)
                # the pair exists at lo ("lost") or at hi ("gained"): bisect on its existence
                r = k.fold_bisection(
                    jnp.float64(values[i]),
                    jnp.float64(values[i + 1]),
                    (jnp.asarray(rows[first]), jnp.asarray(rows[mate])),
                    p,
                    jnp.bool_(side == "lost"),
                )
                lo, hi = float(r.lo), float(r.hi)
                a, b = map(np.asarray, r.state_lo if side == "lost" else r.state_hi)
                value = 0.5 * (lo + hi)
                x = None
                for guess in sorted(
                    (0.5 * (a + b), a, b), key=lambda g: _residual_of(k, p, value, g)
                ):
                    x = _certified(k, p, value, guess)
                    if x is not None:
                        break
                if x is None:
                    continue
                events.append(
                    Event(
                        float(value),
                        "fold",
                        [float(c) for c in x],
                        (int(min(first, mate)), int(max(first, mate))),
                        "saddle_node",
                    )
                )
        # stability changes along followed equilibria
        for ja, jb in pairs:
            if stable[i, ja] == stable[i + 1, jb] or min(stable[i, ja], stable[i + 1, jb]) < 0:
                continue
            r = k.stability_bisection(
                jnp.float64(values[i]),
                jnp.float64(values[i + 1]),
                jnp.asarray(ra[ja]),
                jnp.asarray(rb[jb]),
                jnp.bool_(stable[i, ja] == 1),
                p,
            )
            lo, hi, steps = float(r.lo), float(r.hi), int(r.steps)
            (_, x_lo), (_, x_hi) = r.state_lo, r.state_hi
            value = 0.5 * (lo + hi)
            # the branch's equilibrium at the value: continued from an end of the bracket, else (the
            # bracket is as narrow as the continuation resolves) Newton there from an end's state
            x = None
            for v_end, x_end in ((lo, x_lo), (hi, x_hi)):
                x_c, ok, *_ = k.follow(jnp.float64(v_end), jnp.float64(value), x_end, p)
                if bool(ok):
                    x = _certified(k, p, value, np.asarray(x_c))
                if x is not None:
                    break
            for x_end in (x_lo, x_hi) if x is None else ():
                x = _certified(k, p, value, np.asarray(x_end))
                if x is not None:
                    break
            if x is None:
                continue
            _, _, _, lam_im, _ = k.follow(jnp.float64(value), jnp.float64(value), x, p)
            lam_im = float(lam_im)
            kind = "hopf" if abs(lam_im) > 1e-6 * max(1.0, abs(lam_im)) else "real"
            events.append(
                Event(
                    float(value),
                    "stability_change",
                    [float(c) for c in x],
                    int(jb),  # its index at the sample just above the event
                    kind,
                    bool(stable[i + 1, jb] == 1),
                    None if steps == _BISECTION_STEPS else (float(lo), float(hi)),
                )
            )
    events.sort(key=lambda e: (e.value, e.type, str(e.branch)))
    return events


def _counted(items: list, unit: str, desc: str):
    """`enumerate(items)`, with the progress of the items done (`hosejax.progress`)."""
    with Progress(len(items), unit, desc=desc) as bar:
        for i, item in enumerate(items):
            yield i, item
            bar.update(1)


def _residual_of(k: _Kernels, p, value, x):
    return float(k.polish(jnp.float64(value), jnp.asarray(x, jnp.float64), p)[2])
