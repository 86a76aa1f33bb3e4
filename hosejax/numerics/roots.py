r"""All real roots of $R(x) = 0$, $x \in \mathbb R^d$, inside a box: batched multi-start Newton.

Every start runs the same fixed number of damped Newton steps (so a batch vectorizes): the step
$\Delta = J^{-1}R$ is scaled by the first of $1, \tfrac12, \dots, 2^{-8}$ that lowers $\|R\|_\infty$ (a
backtracking line search evaluated for all nine factors at once). A start has converged when
$\|R\|_\infty \le$ `ftol` and it ends inside the box. Converged points closer than `xtol` (relative to
$\max(1, |x|)$) to an earlier one are duplicates. The roots come back sorted (a given `first` root, e.g.
$x = 0$, leads; then by descending mean of $x$), NaN-padded to `max_roots`; with the count found, the
number of converged starts, and each root's residual.

Starts: `halton_starts` (a deterministic low-discrepancy set in the box, good in any dimension) or
`grid_starts` (a tensor grid, for small $d$).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["Search", "halton_starts", "grid_starts", "newton", "find_roots", "Roots"]


@dataclasses.dataclass(frozen=True)
class Search:
    """Settings of the equilibrium search (a config's `search:` block)."""

    box: float = 12.0  # |x_i| <= box
    starts: int = 256
    method: str = "halton"  # or "grid"
    max_iterations: int = 40
    ftol: float = 1e-10
    xtol: float = 1e-6
    max_roots: int = 16

    def start_points(self, d: int) -> np.ndarray:
        if self.method == "grid":
            return grid_starts(d, self.starts, self.box)
        return halton_starts(d, self.starts, self.box)


def halton_starts(d: int, n: int, box: float) -> np.ndarray:
    """n points of the Halton sequence in [-box, box]^d, any d: coordinate k of point i (i = 1, ..., n)
    is the radical inverse of i in the k-th prime base, unscrambled (`scipy.stats.qmc.Halton` with
    scramble=False; its point 0, the corner (-box, ..., -box), is skipped)."""
    from scipy.stats import qmc

    engine = qmc.Halton(d, scramble=False)
    engine.fast_forward(1)
    return box * (2.0 * engine.random(n) - 1.0)


def grid_starts(d: int, n: int, box: float) -> np.ndarray:
    """A tensor grid of about n points in [-box, box]^d (at least 2 per dimension)."""
    per = max(2, int(round(n ** (1.0 / d))))
    axes = [np.linspace(-box, box, per)] * d
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, d)


def newton(fn: Callable, x0, max_iterations: int):
    """Damped Newton for fn(x) = 0 from x0; returns (x, ||fn(x)||_inf). Pure: vmap it over starts."""
    factors = 0.5 ** jnp.arange(9.0)

    def body(_, x):
        r = fn(x)
        step = jnp.linalg.solve(jax.jacfwd(fn)(x), r)
        step = jnp.where(jnp.all(jnp.isfinite(step)), step, jnp.zeros_like(step))
        trials = x[None, :] - factors[:, None] * step[None, :]
        norms = jax.vmap(lambda z: jnp.max(jnp.abs(fn(z))))(trials)
        norms = jnp.where(jnp.isfinite(norms), norms, jnp.inf)
        better = norms < jnp.max(jnp.abs(r))
        k = jnp.where(jnp.any(better), jnp.argmax(better), len(factors) - 1)
        return jnp.where(jnp.isfinite(norms[k]), trials[k], x)

    x = jax.lax.fori_loop(0, max_iterations, body, jnp.asarray(x0, jnp.float64))
    return x, jnp.max(jnp.abs(fn(x)))


@dataclasses.dataclass(frozen=True)
class Roots:
    x: jax.Array  # (max_roots, d), NaN-padded
    residual: jax.Array  # (max_roots,)
    count: jax.Array  # distinct roots found (may exceed max_roots: then truncated)
    converged: jax.Array  # starts that converged


jax.tree_util.register_dataclass(
    Roots, data_fields=["x", "residual", "count", "converged"], meta_fields=[]
)


def find_roots(fn: Callable, starts, search: Search, first=None) -> Roots:
    """All distinct roots of fn in the box, from the given starts (S, d); `first` (d,), if given, is
    a known root put first (x = 0 for the tube). Pure and fixed-size: vmap it over parameters."""
    starts = jnp.asarray(starts, jnp.float64)
    if first is not None:
        starts = jnp.concatenate([jnp.asarray(first, jnp.float64)[None], starts])
    xs, res = jax.vmap(lambda s: newton(fn, s, search.max_iterations))(starts)
    ok = (res <= search.ftol) & jnp.all(jnp.abs(xs) <= search.box * (1 + 1e-9), axis=1)
    ok = ok & jnp.all(jnp.isfinite(xs), axis=1)
    scale = jnp.maximum(1.0, jnp.max(jnp.abs(xs), axis=1))
    dist = jnp.max(jnp.abs(xs[:, None, :] - xs[None, :, :]), axis=2) / scale[:, None]
    earlier = jnp.tril(jnp.ones((len(xs), len(xs)), bool), k=-1)
    duplicate = jnp.any(earlier & ok[None, :] & (dist <= search.xtol), axis=1)
    unique = ok & ~duplicate
    # sort: the given first root leads, then descending mean of x; non-roots last
    key = -jnp.mean(xs, axis=1)
    if first is not None:
        key = key.at[0].set(-jnp.inf)
    key = jnp.where(unique, key, jnp.inf)
    order = jnp.argsort(key)[: search.max_roots]
    keep = unique[order]
    return Roots(
        x=jnp.where(keep[:, None], xs[order], jnp.nan),
        residual=jnp.where(keep, res[order], jnp.nan),
        count=jnp.sum(unique).astype(jnp.int32),
        converged=jnp.sum(ok).astype(jnp.int32),
    )
