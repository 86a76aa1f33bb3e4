"""Bifurcation events of the m-point tube along one parameter axis.

The axis is sampled; at every sample all equilibria in the search box are found (multi-start Newton,
`hosejax.numerics.roots`) with their stability (eigenvalues of the autodiff Jacobian). Equilibria are
followed from sample to sample by nearest-neighbour matching (x = 0 is always followed as branch 0).

* **fold** (saddle-node): two equilibria that are followed up to a sample and have no partner at the next
  (or the reverse) and lie close together merge there; the value is refined by bisection on whether the
  pair still exists (Newton from the pair converges to two distinct roots), to ~1e-10 relative.
* **stability_change**: a followed equilibrium whose stability flips; refined by bisection on the sign of
  the largest real part of its eigenvalues, following it by Newton from the interpolated position.
  `kind` is `real` when the crossing eigenvalue is real (a zero eigenvalue) and `hopf` when it is a
  complex pair. Where following the equilibrium fails part-way (Newton does not converge near a
  crossing of branches), the event keeps its bracket: `refined` is false and `bracket` = (lo, hi).

Events closer than one sample spacing, or equilibria that move by more than the matching radius between
two samples, can be missed: raise `num`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from hosejax.models.mpoint import equations as mpoint
from hosejax.models.tube3.events import Event, _at
from hosejax.models.tube3.params import Tube3Params
from hosejax.numerics import crossings
from hosejax.numerics.roots import Search, newton

__all__ = ["scan"]

_BISECTION_STEPS = 45


class _Kernels:
    def __init__(self, model: mpoint.MPoint, p: Tube3Params, axis: str, search: Search):
        self.model, self.axis, self.search = model, axis, search
        starts = jnp.asarray(search.start_points(model.dof))

        def analyze(v, p):
            return mpoint.analyze(model, _at(p, axis, v), starts, search)

        def solve(v, guess, p, deflate):
            q = _at(p, axis, v)

            def deflated(x):  # with `deflate`, x = 0 is no root (deflation: R(x) (1 + 1/|x|^2))
                r = mpoint.steady_residual(model, x, q)
                norm2 = jnp.sum(x**2)
                factor = 1.0 + jnp.where(
                    deflate & (norm2 > 0), 1.0 / jnp.where(norm2 > 0, norm2, 1.0), 0.0
                )
                return r * factor

            return newton(deflated, guess, search.max_iterations)  # res of the deflated residual

        def follow(v, guess, p, deflate):
            x, res = solve(v, guess, p, deflate)
            return (x, res, *mpoint.leading_eigenvalue(model, x, _at(p, axis, v)))

        tol, ftol = search.xtol * 10, search.ftol

        def fold_bisection(lo, hi, pair, p, lost, deflate):
            # the pair exists at lo (`lost`) or at hi (gained); the side at v is whether Newton from the
            # pair at that end converges to two distinct roots; the pair found replaces it there
            def step(mid, pair_lo, pair_hi):
                a, b = jax.tree.map(lambda u, w: jnp.where(lost, u, w), pair_lo, pair_hi)
                xa, ra = solve(mid, a, p, deflate)
                xb, rb = solve(mid, b, p, deflate)
                scale = jnp.max(jnp.abs(xa))
                apart = jnp.max(jnp.abs(xa - xb)) > tol * jnp.where(scale > 1.0, scale, 1.0)
                return (ra <= ftol * 10) & (rb <= ftol * 10) & apart, (xa, xb)

            return crossings.bisect_tracking(
                step, lo, hi, pair, pair, _BISECTION_STEPS, side_lo=lost
            )

        def stability_bisection(lo, hi, x_lo, x_hi, stable_lo, p, deflate):
            # the side is stability (largest Re < 0) of the equilibrium followed by Newton from the
            # mean of the ends' states, else from x_lo, else from x_hi (near a crossing Newton may
            # need help); if all three fail the bisection stops there (Bisection.steps)
            def step(mid, x_lo, x_hi):
                def attempt(guess):
                    x, res = solve(mid, guess, p, deflate)
                    return jnp.all(jnp.isfinite(x)) & (res <= ftol * 100), x

                def others():
                    second = attempt(x_lo)
                    return jax.lax.cond(second[0], lambda: second, lambda: attempt(x_hi))

                first = attempt(0.5 * (x_lo + x_hi))
                ok, x = jax.lax.cond(first[0], lambda: first, others)
                lam_re, _ = mpoint.leading_eigenvalue(model, x, _at(p, axis, mid))
                return lam_re < 0, x, ok

            return crossings.bisect_tracking(
                step, lo, hi, x_lo, x_hi, _BISECTION_STEPS, side_lo=stable_lo, can_fail=True
            )

        self.analyze = jax.jit(jax.vmap(analyze, in_axes=(0, None)))
        self.follow = jax.jit(follow)
        self.fold_bisection = jax.jit(fold_bisection)
        self.stability_bisection = jax.jit(stability_bisection)
        self.p = p

    def sample(self, values):
        out = jax.tree.map(np.asarray, self.analyze(jnp.asarray(values), self.p))
        return out

    def track(self, v, guess, deflate_zero=False):
        """Newton from `guess` at axis value v; with deflate_zero, never converge to x = 0."""
        x, res, lam_re, lam_im = self.follow(
            jnp.float64(v), jnp.asarray(guess), self.p, jnp.bool_(deflate_zero)
        )
        return np.asarray(x), float(res), float(lam_re), float(lam_im)


def _match(xa, xb, radius):
    """Greedy nearest-neighbour matching of the rows of xa to those of xb within `radius`."""
    if len(xa) == 0 or len(xb) == 0:
        return [], list(range(len(xa))), list(range(len(xb)))
    dist = np.max(np.abs(xa[:, None, :] - xb[None, :, :]), axis=2)
    pairs, used_a, used_b = [], set(), set()
    for flat in np.argsort(dist, axis=None):
        i, j = np.unravel_index(flat, dist.shape)
        if i in used_a or j in used_b or dist[i, j] > radius * max(1.0, np.abs(xa[i]).max()):
            continue
        pairs.append((int(i), int(j)))
        used_a.add(int(i))
        used_b.add(int(j))
    return (
        pairs,
        [i for i in range(len(xa)) if i not in used_a],
        [j for j in range(len(xb)) if j not in used_b],
    )


def scan(
    model: mpoint.MPoint,
    p: Tube3Params,
    axis: str,
    start: float,
    stop: float,
    num: int = 201,
    search: Search | None = None,
    radius: float = 0.5,
) -> list[Event]:
    """Folds and stability changes of the m-point tube along `axis` in [start, stop] (see module doc)."""
    from hosejax.models.tube3.events import _validate_axis

    _validate_axis(p, axis, start, stop, num)
    search = search or Search()
    k = _Kernels(model, p, axis, search)
    values = np.linspace(start, stop, int(num))
    out = k.sample(values)
    roots, stable = out["x"], out["stable"]
    events: list[Event] = []

    for i in range(len(values) - 1):
        ra, rb = roots[i], roots[i + 1]
        fa, fb = np.flatnonzero(np.isfinite(ra[:, 0])), np.flatnonzero(np.isfinite(rb[:, 0]))
        # branch 0 (x = 0) is followed as itself; the others by matching
        others_a, others_b = [j for j in fa if j != 0], [j for j in fb if j != 0]
        pairs, lost, gained = _match(ra[others_a], rb[others_b], radius)
        pairs = [(others_a[a], others_b[b]) for a, b in pairs]
        pairs = ([(0, 0)] if 0 in fa and 0 in fb else []) + pairs
        # folds: two equilibria vanish (or appear) together
        for side, group, rows in (("lost", lost, ra), ("gained", gained, rb)):
            idx = [others_a[j] if side == "lost" else others_b[j] for j in group]
            while len(idx) >= 2:
                first = idx.pop(0)
                mate = min(idx, key=lambda j: np.max(np.abs(rows[j] - rows[first])))
                idx.remove(mate)
                # the pair exists at lo ("lost") or at hi ("gained"): bisect on its existence
                r = k.fold_bisection(
                    jnp.float64(values[i]),
                    jnp.float64(values[i + 1]),
                    (jnp.asarray(rows[first]), jnp.asarray(rows[mate])),
                    k.p,
                    jnp.bool_(side == "lost"),
                    jnp.bool_(False),
                )
                lo, hi = float(r.lo), float(r.hi)
                a, b = map(np.asarray, r.state_lo if side == "lost" else r.state_hi)
                value = 0.5 * (lo + hi)
                events.append(
                    Event(
                        float(value),
                        "fold",
                        [float(c) for c in 0.5 * (a + b)],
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
                k.p,
                jnp.bool_(ja != 0),
            )
            lo, hi, steps = float(r.lo), float(r.hi), int(r.steps)
            x_lo, x_hi = np.asarray(r.state_lo), np.asarray(r.state_hi)
            # a bisection that never left one end did not follow one equilibrium (two close ones were
            # swapped by the matching, or one was missed at a sample): keep the whole interval
            moved = lo != values[i] and hi != values[i + 1]
            if not moved:
                lo, hi = values[i], values[i + 1]
            value = 0.5 * (lo + hi)
            x, _, _, lam_im = k.track(value, 0.5 * (x_lo + x_hi), deflate_zero=ja != 0)
            scale = max(1.0, abs(lam_im))
            kind = "hopf" if abs(lam_im) > 1e-6 * scale else "real"
            branch = int(jb)  # its index at the sample just above the event
            events.append(
                Event(
                    float(value),
                    "stability_change",
                    [float(c) for c in x],
                    branch,
                    kind,
                    bool(stable[i + 1, jb] == 1),
                    None if steps == _BISECTION_STEPS and moved else (float(lo), float(hi)),
                )
            )
    events.sort(key=lambda e: (e.value, e.type, str(e.branch)))
    return events
