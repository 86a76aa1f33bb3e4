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

from hosejax.models.tube3.events import Event, _at
from hosejax.numerics.roots import Search, newton
from hosejax.models.mpoint import equations as mpoint
from hosejax.models.tube3.params import Tube3Params

__all__ = ["scan"]

_BISECTION_STEPS = 45


class _Kernels:
    def __init__(self, model: mpoint.MPoint, p: Tube3Params, axis: str, search: Search):
        self.model, self.axis, self.search = model, axis, search
        starts = jnp.asarray(search.start_points(model.dof))

        def analyze(v, p):
            return mpoint.analyze(model, _at(p, axis, v), starts, search)

        def follow(v, guess, p, deflate):
            q = _at(p, axis, v)

            def deflated(x):  # with `deflate`, x = 0 is no root (deflation: R(x) (1 + 1/|x|^2))
                r = mpoint.steady_residual(model, x, q)
                norm2 = jnp.sum(x**2)
                factor = 1.0 + jnp.where(
                    deflate & (norm2 > 0), 1.0 / jnp.where(norm2 > 0, norm2, 1.0), 0.0
                )
                return r * factor

            x, res = newton(deflated, guess, search.max_iterations)  # res of the deflated residual
            return (x, res, *mpoint.leading_eigenvalue(model, x, q))

        self.analyze = jax.jit(jax.vmap(analyze, in_axes=(0, None)))
        self.follow = jax.jit(follow)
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
    tol = search.xtol * 10

    def exists_pair(v, a, b):
        xa, ra, _, _ = k.track(v, a)
        xb, rb, _, _ = k.track(v, b)
        ok = ra <= search.ftol * 10 and rb <= search.ftol * 10
        return ok and np.max(np.abs(xa - xb)) > tol * max(1.0, np.abs(xa).max())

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
                a, b = rows[first].copy(), rows[mate].copy()
                lo, hi = (
                    values[i],
                    values[i + 1],
                )  # the pair exists at lo ("lost") or at hi ("gained")
                for _ in range(_BISECTION_STEPS):
                    mid = 0.5 * (lo + hi)
                    present = exists_pair(mid, a, b)
                    if present:
                        xa, *_ = k.track(mid, a)
                        xb, *_ = k.track(mid, b)
                        a, b = xa, xb
                    if present == (side == "lost"):
                        lo = mid
                    else:
                        hi = mid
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
            lo, hi = values[i], values[i + 1]
            x_lo, x_hi = ra[ja].copy(), rb[jb].copy()
            s_lo = stable[i, ja]
            lam_im = 0.0
            steps = 0
            for steps in range(1, _BISECTION_STEPS + 1):
                mid = 0.5 * (lo + hi)
                for guess in (
                    0.5 * (x_lo + x_hi),
                    x_lo,
                    x_hi,
                ):  # near a crossing Newton may need help
                    x_mid, res, lam_re, lam_im = k.track(mid, guess, deflate_zero=ja != 0)
                    if np.all(np.isfinite(x_mid)) and res <= search.ftol * 100:
                        break
                else:
                    steps -= 1
                    break
                s_mid = int(lam_re < 0)
                if s_mid == s_lo:
                    lo, x_lo = mid, x_mid
                else:
                    hi, x_hi = mid, x_mid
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
