r"""All real roots of $R(x) = 0$, $x \in \mathbb R^d$, inside a box: batched multi-start Newton.

Every start runs up to a fixed number of damped Newton steps: the step $\Delta = J^{-1}R$ is scaled
by the first of $1, \tfrac12, \dots, 2^{-8}$ that lowers $\|R\|_\infty$ (a backtracking line search
evaluated for all nine factors at once). A start has converged when
$\|R\|_\infty \le$ `ftol` and it ends inside the box. Converged points closer than `xtol` (relative to
$\max(1, |x|)$) to an earlier one are duplicates. The roots come back sorted (a given `first` root, e.g.
$x = 0$, leads; then by descending mean of $x$), NaN-padded to `max_roots`; with the count found, the
number of converged starts, and each root's residual.

`find_roots` runs all `max_iterations` steps for every start (a fixed-size loop that vmaps over
parameters). `find_roots_batch` does many parameter points at once through `newton_queue`: a fixed pool
of slots in which a start stops one step after it reaches `ftol` and a free slot takes the next start,
so the work is the sum of the starts' iterations rather than `max_iterations` for each.

Starts: `halton_starts` (a deterministic low-discrepancy set in the box, good in any dimension) or
`grid_starts` (a tensor grid, for small $d$).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

__all__ = [
    "Search",
    "halton_starts",
    "grid_starts",
    "newton_step",
    "newton",
    "newton_queue",
    "find_roots",
    "find_roots_batch",
    "Roots",
]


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


def newton_step(fn: Callable, x, jacobian: Callable | None = None):
    """One damped Newton step from x: (x_new, ||fn(x)||_inf, ||fn(x_new)||_inf). `jacobian(x)`, if
    given, replaces `jax.jacfwd(fn)(x)` (e.g. a coloured Jacobian with the same numbers)."""
    factors = 0.5 ** jnp.arange(9.0)
    r = fn(x)
    jac = jax.jacfwd(fn)(x) if jacobian is None else jacobian(x)
    step = jnp.linalg.solve(jac, r)
    step = jnp.where(jnp.all(jnp.isfinite(step)), step, jnp.zeros_like(step))
    trials = x[None, :] - factors[:, None] * step[None, :]
    norms = jax.vmap(lambda z: jnp.max(jnp.abs(fn(z))))(trials)
    norms = jnp.where(jnp.isfinite(norms), norms, jnp.inf)
    r0 = jnp.max(jnp.abs(r))
    better = norms < r0
    k = jnp.where(jnp.any(better), jnp.argmax(better), len(factors) - 1)
    taken = jnp.isfinite(norms[k])
    return jnp.where(taken, trials[k], x), r0, jnp.where(taken, norms[k], r0)


def newton(fn: Callable, x0, max_iterations: int, jacobian: Callable | None = None):
    """Damped Newton for fn(x) = 0 from x0; returns (x, ||fn(x)||_inf). Pure: vmap it over starts.
    `jacobian` as in `newton_step`."""

    def body(_, x):
        return newton_step(fn, x, jacobian)[0]

    x = jax.lax.fori_loop(0, max_iterations, body, jnp.asarray(x0, jnp.float64))
    return x, jnp.max(jnp.abs(fn(x)))


def newton_queue(
    fn: Callable,
    params,
    x0,
    owner,
    max_iterations: int,
    ftol: float,
    lanes: int = 256,
    jacobian: Callable | None = None,
):
    """Damped Newton (`newton_step`) for many tasks, task t solving fn(x, p_owner[t]) = 0 from x0[t],
    through a fixed pool of `lanes` slots: a task leaves its slot once a step has been taken from a
    point where ||fn||_inf <= ftol (converged, and polished by one more step) or after max_iterations
    steps, and the next task in line takes the slot. The work is the sum of the tasks' iterations, not
    max_iterations for every task (as under `vmap(newton)`), and the loop ends when the queue is empty.
    Each task's steps are those of `newton` (which only goes on polishing a converged start).

    params: a pytree whose leaves have a leading axis (P,); x0 (T, d); owner (T,) int in [0, P);
    `jacobian(x, p)` as in `newton_step`. Returns (x (T, d), ||fn(x)||_inf (T,), the steps taken (T,)).
    Pure and jittable.
    """
    x0 = jnp.asarray(x0, jnp.float64)
    owner = jnp.asarray(owner, jnp.int32)
    T, d = x0.shape
    L = max(1, min(int(lanes), T))

    def step(x, i):
        p = jax.tree.map(lambda a: a[i], params)
        jac = None if jacobian is None else (lambda z: jacobian(z, p))
        return newton_step(lambda z: fn(z, p), x, jac)

    def cond(state):
        return jnp.any(state[0] < T)

    def body(state):
        task, x, it, nxt, out_x, out_r, out_n = state
        active = task < T
        x_new, r0, r1 = jax.vmap(step)(x, owner[jnp.minimum(task, T - 1)])
        it = it + 1
        done = active & ((r0 <= ftol) | (it >= max_iterations))
        slot = jnp.where(done, task, T)  # T: dropped
        out_x = out_x.at[slot].set(x_new, mode="drop")
        out_r = out_r.at[slot].set(r1, mode="drop")
        out_n = out_n.at[slot].set(it, mode="drop")
        rank = jnp.cumsum(done, dtype=jnp.int32) - 1
        refill = jnp.minimum(nxt + rank, T)
        task = jnp.where(done, refill, task)
        x = jnp.where(done[:, None], x0[jnp.minimum(task, T - 1)], x_new)
        it = jnp.where(done, 0, it)
        return task, x, it, nxt + jnp.sum(done, dtype=jnp.int32), out_x, out_r, out_n

    state = (
        jnp.arange(L, dtype=jnp.int32),
        x0[:L],
        jnp.zeros(L, jnp.int32),
        jnp.int32(L),
        jnp.zeros_like(x0),
        jnp.full((T,), jnp.inf),
        jnp.zeros(T, jnp.int32),
    )
    return tuple(jax.lax.while_loop(cond, body, state)[4:])


@dataclasses.dataclass(frozen=True)
class Roots:
    x: jax.Array  # (max_roots, d), NaN-padded
    residual: jax.Array  # (max_roots,)
    count: jax.Array  # distinct roots found (may exceed max_roots: then truncated)
    converged: jax.Array  # starts that converged


jax.tree_util.register_dataclass(
    Roots, data_fields=["x", "residual", "count", "converged"], meta_fields=[]
)


def _collect(xs, res, search: Search, first: bool) -> Roots:
    """The distinct roots among the ends xs (S, d) of the starts, sorted and padded (see the module)."""
    ok = (res <= search.ftol) & jnp.all(jnp.abs(xs) <= search.box * (1 + 1e-9), axis=1)
    ok = ok & jnp.all(jnp.isfinite(xs), axis=1)
    scale = jnp.maximum(1.0, jnp.max(jnp.abs(xs), axis=1))
    dist = jnp.max(jnp.abs(xs[:, None, :] - xs[None, :, :]), axis=2) / scale[:, None]
    earlier = jnp.tril(jnp.ones((len(xs), len(xs)), bool), k=-1)
    duplicate = jnp.any(earlier & ok[None, :] & (dist <= search.xtol), axis=1)
    unique = ok & ~duplicate
    # sort: the given first root leads, then descending mean of x; non-roots last
    key = -jnp.mean(xs, axis=1)
    if first:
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


def _with_first(starts, first):
    starts = jnp.asarray(starts, jnp.float64)
    if first is not None:
        starts = jnp.concatenate([jnp.asarray(first, jnp.float64)[None], starts])
    return starts


def find_roots(
    fn: Callable,
    starts,
    search: Search,
    first=None,
    jacobian: Callable | None = None,
) -> Roots:
    """All distinct roots of fn in the box, from the given starts (S, d); `first` (d,), if given, is
    a known root put first (x = 0 for the tube); `jacobian(x)` as in `newton_step`. Pure and
    fixed-size: vmap it over parameters (or, for many parameter points, `find_roots_batch`)."""
    starts = _with_first(starts, first)
    xs, res = jax.vmap(lambda s: newton(fn, s, search.max_iterations, jacobian))(starts)
    return _collect(xs, res, search, first is not None)


def find_roots_batch(
    fn: Callable,
    params,
    starts,
    search: Search,
    first=None,
    jacobian: Callable | None = None,
    lanes: int = 256,
) -> Roots:
    """`find_roots` at P parameter points at once: fn(x, p), `params` a pytree with leading axis (P,),
    the same starts (S, d) at every point; the Roots fields get a leading axis (P,). The P x S Newton
    runs go through one `newton_queue`, so a converged start stops (it is polished by one step past
    `ftol` instead of running all `max_iterations`) and a free slot takes the next start of any point.
    The roots are those of `find_roots` to rounding (the same steps, fewer polishing ones)."""
    starts = _with_first(starts, first)
    S, d = starts.shape
    P = jax.tree.leaves(params)[0].shape[0]
    x0 = jnp.broadcast_to(starts[None], (P, S, d)).reshape(P * S, d)
    owner = jnp.repeat(jnp.arange(P, dtype=jnp.int32), S)
    xs, res, _ = newton_queue(
        fn, params, x0, owner, search.max_iterations, search.ftol, lanes, jacobian
    )
    return jax.vmap(lambda a, b: _collect(a, b, search, first is not None))(
        xs.reshape(P, S, d), res.reshape(P, S)
    )
