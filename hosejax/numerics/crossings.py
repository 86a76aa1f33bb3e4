r"""Crossings of a sign along a sampled axis, located between samples and refined by bisection.

The problem: a scalar quantity $g(v)$ (a discriminant, a growth rate, a characteristic coefficient, ...)
or directly a boolean *side* $s(v)$ (stable or not, a pair of roots exists or not) is known on samples
$v_0 < v_1 < \dots < v_{N-1}$ of an axis, and every place where the side changes is wanted to float64
precision. Two steps, both pure JAX (`jit` and `vmap` them freely; nothing here knows about a model):

1. **Locate** (`sign_changes`, `changes`, `locate`): with $s_i = s(v_i)$ (for values: $s_i = g_i > 0$,
   so an exact zero, and NaN, count as the negative side), the bracket $[v_i, v_{i+1}]$ holds a crossing
   when $s_i \ne s_{i+1}$ and both samples are `valid`; `direction` keeps only rising
   ($s_i$ false, $s_{i+1}$ true: $+1$) or falling ($-1$) changes. The first `max_crossings` brackets
   (by index, ascending) come back as a fixed-size `Located`: `index` (the left sample $i$ of each, 0 in
   unused slots, so that $v_i, v_{i+1}$ can always be gathered), `count` (all changes found, which may
   exceed `max_crossings`: then the list is truncated) and `valid` (slot < count). Fixed sizes keep
   shapes static, so one compiled kernel serves a whole batch.
2. **Refine** (`bisect`, `bisect_tracking`): bisection on $[lo, hi]$ with the invariant
   $s(lo) = s_{lo}$ (the side at the left end of the bracket; given, or evaluated once as $s(lo)$). Each
   step evaluates the midpoint $m = \tfrac12(lo + hi)$ (computed as ``0.5 * (lo + hi)``) and moves
   $lo \leftarrow m$ when $s(m) = s_{lo}$ (the change is in $[m, hi]$), else $hi \leftarrow m$. After
   $n$ steps $hi - lo = 2^{-n}(hi_0 - lo_0)$ until it reaches one ulp; further steps change neither end
   (the midpoint rounds to one of them and $s$ there is known), so a fixed count of ``iterations`` (a
   `lax.fori_loop`, the same work for every item of a batch) is as good as stopping at the ulp. A crossing
   is reported as the midpoint $\tfrac12(lo + hi)$ of the final bracket (`midpoint`).

`illinois` refines a bracket of a sampled *value* $g$ (not only its side) to the same one-ulp bracket
with far fewer evaluations: regula falsi with the Illinois modification (Dowell & Jarratt 1971): the next
point is where the chord through $(lo, g_{lo})$ and $(hi, g_{hi})$ crosses zero; the end on the new
point's side moves there, and when the same end moves twice in a row the stored value at the other end
is halved, so that the far end moves too (convergence of order about 1.44 at a simple root, against
bisection's one bit per step). Safeguards keep bisection's guarantee: the midpoint replaces the chord's
point when that is not finite, when the same end has moved three times running, and when the bracket
did not halve over the last two steps (so it halves at least every third step). The sides, the invariant and the stopping rule are bisection's (the side
is $g > 0$); the loop ends when the bracket is `ulps` ulp wide (4: the reported midpoint is within 2 ulp
of the change) or after `iterations` steps. The chord's point is kept half that width away from the ends,
so that once one end is that close to the change the next point falls beyond it and the other end moves
in (as Brent's method steps by its tolerance). The result differs from bisection's by those few ulp,
and where $g$ changes side more than once inside the bracket.

`bisect_tracking` carries a state along at both ends (e.g. the equilibrium followed from the samples
while the parameter moves, as a Newton guess): ``step(m, state_lo, state_hi) -> (side, state_m)``, and
the state at $m$ replaces the state of the end that $m$ replaces. A step may report that it failed
(`can_fail`: ``step`` returns ``(side, state_m, ok)``, e.g. Newton did not converge): then the bisection
stops there (a `lax.while_loop`), keeps the bracket reached so far and `steps` says how many steps were
completed (``steps < iterations``: the bracket is wider than asked). With `stop_at_ulp` the loop also
stops as soon as the midpoint rounds to one of the ends (the bracket is then one ulp wide; the result is
the same as running on, since further steps change neither end, but costs fewer evaluations of the
side; with tracking, though, the states may still move on those steps).

Tie rules (kept exactly by every caller in hosejax): sides compare with ``==`` (booleans, no tolerance);
`index` is the left sample; unused slots hold index 0 and must be masked with `valid`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

__all__ = [
    "Located",
    "Bisection",
    "side_of",
    "changed",
    "changes",
    "locate",
    "sign_changes",
    "brackets",
    "bisect",
    "bisect_tracking",
    "illinois",
    "midpoint",
]


class Located(NamedTuple):
    """The first `max_crossings` brackets [v[index], v[index + 1]] that hold a change of side."""

    index: jax.Array  # (..., K) int: left sample of each bracket; 0 in unused slots
    count: jax.Array  # (...,) int32: every change found (more than K: truncated)
    valid: jax.Array  # (..., K) bool: the slot holds a change (slot < count)


class Bisection(NamedTuple):
    """The final bracket of a bisection, the states at its ends and the number of completed steps."""

    lo: jax.Array
    hi: jax.Array
    state_lo: Any
    state_hi: Any
    steps: jax.Array  # int32; < iterations only where a step failed (`can_fail`)


def side_of(values):
    """The side of each sample: ``values > 0`` (zero and NaN are on the negative side); booleans are
    returned as they are. Works on numpy and JAX arrays."""
    dtype = getattr(values, "dtype", None)
    if dtype is not None and jnp.issubdtype(dtype, jnp.bool_):
        return values
    return values > 0


def changed(side_a, side_b, valid=None, direction: int = 0):
    """Elementwise: whether the side differs from sample a to sample b (and both are `valid`).

    `direction`: 0 any change, +1 only false -> true, -1 only true -> false. Works on numpy and JAX
    arrays (and on scalars)."""
    if direction == 0:
        out = side_a != side_b
    elif direction > 0:
        out = ~side_a & side_b
    else:
        out = side_a & ~side_b
    return out if valid is None else out & valid


def changes(side, valid=None, direction: int = 0):
    """(N - 1,) mask over the brackets [v_i, v_{i+1}] of a sampled side (or values, see `side_of`) along
    the last axis: a change of side between two `valid` samples (see `changed`)."""
    side = side_of(side)
    ok = None if valid is None else valid[..., :-1] & valid[..., 1:]
    return changed(side[..., :-1], side[..., 1:], ok, direction)


def locate(change, max_crossings: int) -> Located:
    """The first `max_crossings` True entries of a 1-d bracket mask (``vmap`` for batches)."""
    count = jnp.sum(change).astype(jnp.int32)
    (index,) = jnp.nonzero(change, size=max_crossings, fill_value=0)
    valid = jnp.arange(max_crossings) < count
    return Located(index, count, valid)


def sign_changes(values, valid=None, *, direction: int = 0, max_crossings: int = 1) -> Located:
    """Locate the changes of side of sampled `values` (1-d; booleans are sides, else ``values > 0``):
    `locate` applied to `changes`."""
    return locate(changes(values, valid, direction), max_crossings)


def brackets(samples, located: Located):
    """(lo, hi) = (samples[index], samples[index + 1]) for every slot (unused slots: the first bracket)."""
    return samples[located.index], samples[located.index + 1]


def midpoint(lo, hi):
    """The reported position of a bracket: ½(lo + hi)."""
    return 0.5 * (lo + hi)


def _select(take, new, old):
    return jax.tree.map(lambda a, b: jnp.where(take, a, b), new, old)


def bisect_tracking(
    step: Callable,
    lo,
    hi,
    state_lo,
    state_hi,
    iterations: int,
    *,
    side_lo,
    can_fail: bool = False,
    stop_at_ulp: bool = False,
) -> Bisection:
    """Bisection of [lo, hi] for a change of side, carrying a state at each end (module doc).

    ``step(mid, state_lo, state_hi)`` returns ``(side, state_mid)`` (or ``(side, state_mid, ok)`` with
    `can_fail`); `side_lo` is the side at `lo` (the invariant). The states are pytrees of arrays."""

    def advance(lo, hi, s_lo, s_hi, steps, alive):
        mid = midpoint(lo, hi)
        out = step(mid, s_lo, s_hi)
        side, s_mid = out[0], out[1]
        ok = out[2] & alive if can_fail else alive
        right = side == side_lo  # the change is in [mid, hi]
        move_lo, move_hi = ok & right, ok & ~right
        return (
            jnp.where(move_lo, mid, lo),
            jnp.where(move_hi, mid, hi),
            _select(move_lo, s_mid, s_lo),
            _select(move_hi, s_mid, s_hi),
            steps + ok.astype(jnp.int32),
            ok,
        )

    init = (lo, hi, state_lo, state_hi, jnp.int32(0), jnp.bool_(True))
    if can_fail or stop_at_ulp:

        def cond(c):
            i, carry = c
            go = (i < iterations) & carry[-1]
            if stop_at_ulp:
                mid = midpoint(carry[0], carry[1])
                go = go & (mid != carry[0]) & (mid != carry[1])
            return go

        def body(c):
            i, carry = c
            return i + 1, advance(*carry)

        _, (lo, hi, s_lo, s_hi, steps, _) = jax.lax.while_loop(cond, body, (0, init))
    else:
        lo, hi, s_lo, s_hi, steps, _ = jax.lax.fori_loop(
            0, iterations, lambda _, c: advance(*c), init
        )
    return Bisection(lo, hi, s_lo, s_hi, steps)


def illinois(fn: Callable, lo, hi, g_lo, g_hi, iterations: int = 100, ulps: int = 4):
    """Refine the bracket [lo, hi] of a change of side of ``fn(v) > 0`` (`g_lo` = fn(lo) and `g_hi` =
    fn(hi) on opposite sides) by the Illinois method (module doc) until it is at most `ulps` ulp wide
    (or after `iterations` steps); returns (lo, hi, steps), the final bracket with
    ``fn(lo) > 0 == g_lo > 0`` and the number of evaluations of `fn`. `fn` maps a scalar to a scalar
    (``vmap`` for batches)."""
    side_lo = g_lo > 0
    dtype = jnp.result_type(lo, hi, g_lo, g_hi)
    eps = jnp.finfo(dtype).eps

    def width_tol(a, b):
        return ulps * eps * jnp.maximum(jnp.abs(a), jnp.abs(b)) + jnp.finfo(dtype).tiny

    def cond(c):
        i, a, b = c[0], c[1], c[2]
        return (i < iterations) & (jnp.abs(b - a) > width_tol(a, b))

    def body(c):
        # run: +k / -k = the lo / hi end moved k times running; w1, w2: the width 1 and 2 steps ago
        i, a, b, ga, gb, run, w1, w2 = c
        left, right = jnp.minimum(a, b), jnp.maximum(a, b)
        # the chord's zero, kept half the final width away from the ends: once one end is that
        # close to the change, the next point falls beyond it and the other end moves in
        nudge = 0.5 * width_tol(a, b)
        chord = jnp.clip(a + (ga / (ga - gb)) * (b - a), left + nudge, right - nudge)
        use_chord = jnp.isfinite(chord) & (jnp.abs(run) < 3) & (right - left <= 0.5 * w2)
        x = jnp.where(use_chord, chord, midpoint(a, b))
        gx = fn(x)
        move_lo = (gx > 0) == side_lo
        run = jnp.where(move_lo, jnp.maximum(run, 0) + 1, jnp.minimum(run, 0) - 1)
        a, ga = jnp.where(move_lo, x, a), jnp.where(move_lo, gx, ga)
        b, gb = jnp.where(move_lo, b, x), jnp.where(move_lo, gb, gx)
        # Illinois: the same end moved again -> halve the value kept at the other end
        gb = jnp.where(run >= 2, 0.5 * gb, gb)
        ga = jnp.where(run <= -2, 0.5 * ga, ga)
        return i + 1, a, b, ga, gb, run, right - left, w1

    lo, hi, g_lo, g_hi = (jnp.asarray(v, dtype) for v in (lo, hi, g_lo, g_hi))
    inf = jnp.asarray(jnp.inf, dtype)
    init = (jnp.int32(0), lo, hi, g_lo, g_hi, jnp.int32(0), inf, inf)
    steps, lo, hi, *_ = jax.lax.while_loop(cond, body, init)
    return lo, hi, steps


def bisect(pred: Callable, lo, hi, iterations: int, side_lo=None, *, stop_at_ulp: bool = False):
    """Bisection of [lo, hi] for a change of ``pred(v)`` (a boolean side); returns the final (lo, hi).

    The invariant is pred(lo) == `side_lo` (default: pred evaluated once at `lo`), so `hi` is on the
    other side (the caller located the bracket). Exactly `iterations` steps, or fewer with
    `stop_at_ulp` (module doc)."""
    if side_lo is None:
        side_lo = pred(lo)
    r = bisect_tracking(
        lambda mid, _a, _b: (pred(mid), ()),
        lo,
        hi,
        (),
        (),
        iterations,
        side_lo=side_lo,
        stop_at_ulp=stop_at_ulp,
    )
    return r.lo, r.hi
