"""The model-free crossing search (`hosejax.numerics.crossings`): sign changes located on samples and
refined by bisection, on functions with known roots, against plain-Python loops of the same algorithm
(the callers rely on getting exactly those numbers), batched and jitted."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import hosejax  # noqa: F401  (float64)
from hosejax.numerics import crossings as cx

ROOTS = (-1.3, 0.2, 0.75)


def cubic(v, roots=ROOTS):
    a, b, c = roots
    return (v - a) * (v - b) * (v - c)


def _all_crossings(f, samples, max_crossings, iterations=80):
    """Every sign change of f on the samples, bisected: (position (NaN in unused slots), count)."""
    found = cx.sign_changes(jax.vmap(f)(samples), max_crossings=max_crossings)
    lo, hi = jax.vmap(lambda a, b: cx.bisect(lambda v: f(v) > 0, a, b, iterations))(
        *cx.brackets(samples, found)
    )
    return jnp.where(found.valid, cx.midpoint(lo, hi), jnp.nan), found.count


def test_a_cubic_with_known_roots_to_the_resolution_of_the_bisection():
    samples = jnp.linspace(-2.0, 2.0, 41)
    got, count = jax.jit(lambda s: _all_crossings(cubic, s, 5))(samples)
    assert int(count) == 3
    np.testing.assert_allclose(np.asarray(got[:3]), ROOTS, rtol=0, atol=4e-16)
    assert np.all(np.isnan(np.asarray(got[3:])))


def test_the_bracket_halves_each_step_and_stops_changing_at_one_ulp():
    f = lambda v: cubic(v) > 0  # noqa: E731
    lo0, hi0 = jnp.float64(0.1), jnp.float64(0.3)  # holds the root 0.2
    for n in (1, 5, 20):
        lo, hi = cx.bisect(f, lo0, hi0, n)
        assert float(hi - lo) == pytest.approx(0.2 * 2.0**-n, rel=1e-12)
        assert lo <= 0.2 <= hi
    a = [float(e) for e in cx.bisect(f, lo0, hi0, 60)]
    b = [float(e) for e in cx.bisect(f, lo0, hi0, 200)]
    assert a == b and np.nextafter(a[0], 1.0) == a[1]


def test_more_crossings_than_slots_are_counted_and_the_first_kept():
    samples = jnp.linspace(0.5, 20.0, 400)  # sin has its roots pi .. 6 pi here
    got, count = _all_crossings(jnp.sin, samples, 3)
    assert int(count) == 6
    np.testing.assert_allclose(np.asarray(got), np.pi * np.arange(1, 4), rtol=0, atol=1e-14)


def test_no_crossing_gives_count_zero_and_invalid_slots():
    samples = jnp.linspace(-1.0, 1.0, 11)
    found = cx.sign_changes(1.0 + samples**2, max_crossings=4)
    assert int(found.count) == 0
    assert not np.any(np.asarray(found.valid)) and np.all(np.asarray(found.index) == 0)
    got, count = _all_crossings(lambda v: 1.0 + v**2, samples, 4)
    assert int(count) == 0 and np.all(np.isnan(np.asarray(got)))


def test_tie_rules_zero_is_negative_and_directions_and_validity():
    values = jnp.array([-1.0, 0.0, 2.0, 0.0, -3.0, 5.0])
    # sides: F F T F F T  (an exact zero is on the negative side)
    f = cx.sign_changes(values, max_crossings=5)
    assert int(f.count) == 3 and list(np.asarray(f.index[:3])) == [1, 2, 4]
    up = cx.sign_changes(values, direction=+1, max_crossings=5)
    assert list(np.asarray(up.index[: int(up.count)])) == [1, 4]
    down = cx.sign_changes(values, direction=-1, max_crossings=5)
    assert list(np.asarray(down.index[: int(down.count)])) == [2]
    # a bracket needs both samples valid
    valid = jnp.array([True, True, False, True, True, True])
    g = cx.sign_changes(values, valid, max_crossings=5)
    assert list(np.asarray(g.index[: int(g.count)])) == [4]
    # booleans are sides as they are; numpy in, numpy out
    side = np.array([True, True, False])
    assert np.array_equal(cx.changes(side), np.array([False, True]))
    assert isinstance(cx.changes(np.array([1.0, -1.0])), np.ndarray)


def _loop_bisect(side, lo, hi, iterations, side_lo):
    """The bisection every caller used to write, in plain Python floats."""
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if side(mid) == side_lo:
            lo = mid
        else:
            hi = mid
    return lo, hi


@pytest.mark.parametrize("iterations", [1, 7, 45, 80])
def test_bisect_is_the_plain_loop_bit_for_bit(iterations):
    for lo, hi in ((-2.0, -1.0), (0.15, 0.35), (0.7, 0.8)):
        want = _loop_bisect(lambda v: cubic(v) > 0, lo, hi, iterations, cubic(lo) > 0)
        got = jax.jit(lambda a, b: cx.bisect(lambda v: cubic(v) > 0, a, b, iterations))(lo, hi)
        assert (float(got[0]), float(got[1])) == want


def test_tracking_carries_the_states_of_the_ends():
    # the root x(v) = sqrt(v) of x^2 - v, followed by two Newton steps from the mean of the ends'
    # states; the side: x(v) > 1.3 (crossing at v = 1.69)
    def track(v, guess):
        for _ in range(2):
            guess = guess - (guess * guess - v) / (2 * guess)
        return guess

    def step(mid, x_lo, x_hi):
        x = track(mid, 0.5 * (x_lo + x_hi))
        return x > 1.3, x

    r = jax.jit(lambda: cx.bisect_tracking(step, 1.0, 2.0, 1.0, np.sqrt(2.0), 60, side_lo=False))()
    # the same loop in Python (the step compiled on its own: XLA's arithmetic, e.g. fused multiply-adds,
    # need not round as Python's does)
    one_step = jax.jit(step)
    lo, hi, x_lo, x_hi = 1.0, 2.0, 1.0, np.sqrt(2.0)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        side, x = one_step(mid, x_lo, x_hi)
        if not side:  # the side at lo
            lo, x_lo = mid, float(x)
        else:
            hi, x_hi = mid, float(x)
    assert (float(r.lo), float(r.hi), float(r.state_lo), float(r.state_hi)) == (lo, hi, x_lo, x_hi)
    assert int(r.steps) == 60 and abs(float(r.lo) - 1.69) < 1e-12


def test_a_failing_step_stops_the_bisection_and_keeps_its_bracket():
    # the step "fails" (e.g. Newton does not converge) for v > 0.7: bisecting [0, 1] for the side
    # v > 0.6, the first midpoint 0.5 moves lo, the second (0.75) fails: one step completed
    def step(mid, a, b):
        return mid > 0.6, a, mid <= 0.7

    r = cx.bisect_tracking(step, 0.0, 1.0, 0.0, 0.0, 45, side_lo=False, can_fail=True)
    assert int(r.steps) == 1 and (float(r.lo), float(r.hi)) == (0.5, 1.0)
    never = cx.bisect_tracking(step, 0.0, 0.7, 0.0, 0.0, 45, side_lo=False, can_fail=True)
    assert int(never.steps) == 45 and abs(float(never.lo) - 0.6) < 1e-12


def test_stop_at_ulp_gives_the_same_bracket_in_fewer_steps():
    def step(mid, a, b):
        return cubic(mid) > 0, a

    full = cx.bisect_tracking(step, 0.1, 0.3, 0.0, 0.0, 100, side_lo=True)
    short = cx.bisect_tracking(step, 0.1, 0.3, 0.0, 0.0, 100, side_lo=True, stop_at_ulp=True)
    assert (float(short.lo), float(short.hi)) == (float(full.lo), float(full.hi))
    assert int(full.steps) == 100 and 40 < int(short.steps) < 60


def _crossings_of(roots, samples):
    return _all_crossings(lambda v: cubic(v, roots), samples, 4, iterations=60)


def test_vmapped_over_a_batch_equals_each_item_and_compiles_once():
    samples = jnp.linspace(-2.0, 2.0, 33)
    rng = np.random.default_rng(0)
    batch = jnp.asarray(np.sort(rng.uniform(-1.9, 1.9, (16, 3)), axis=1))
    batch = batch.at[0].set(jnp.array([5.0, 6.0, 7.0]))  # one item without crossings in range

    @jax.jit
    @eqx.debug.assert_max_traces(max_traces=1)
    def batched(roots, samples):
        return jax.vmap(_crossings_of, in_axes=(0, None))(roots, samples)

    got, count = batched(batch, samples)
    got2, _ = batched(batch[::-1], samples)  # a second batch: no retrace (else the assert raises)
    one = jax.jit(_crossings_of)
    for i in range(batch.shape[0]):
        want, n = one(batch[i], samples)
        assert int(n) == int(count[i])
        np.testing.assert_array_equal(np.asarray(got[i]), np.asarray(want))
    np.testing.assert_array_equal(np.asarray(got2), np.asarray(got[::-1]))
    assert int(count[0]) == 0 and np.all(np.isnan(np.asarray(got[0])))
    # every root is found, except pairs closer than a sample spacing (they may cancel)
    for roots, n, found in zip(
        np.asarray(batch[1:]), np.asarray(count[1:]), np.asarray(got[1:]), strict=True
    ):
        if np.min(np.diff(roots)) > samples[1] - samples[0]:
            assert n == 3
            np.testing.assert_allclose(found[:3], roots, rtol=0, atol=1e-14)


# ---- the Illinois method on values ---------------------------------------------------------------

ILLINOIS_CASES = [
    # (g, lo, hi, the change of side, as a closed form)
    (lambda v: jnp.exp(v) - 2.0, 0.0, 1.0, np.log(2.0)),  # convex: plain regula falsi stalls
    (lambda v: 2.0 - jnp.exp(v), 0.0, 1.0, np.log(2.0)),  # falling
    (lambda v: jnp.tanh(50.0 * (v - 0.777)), 0.0, 1.0, 0.777),  # steep
    (jnp.sin, 3.0, 3.5, np.pi),
    (lambda v: v**5 - 30.0, 1.0, 10.0, 30.0**0.2),
    (cubic, 0.1, 0.3, 0.2),
]


@pytest.mark.parametrize("case", range(len(ILLINOIS_CASES)))
def test_illinois_finds_a_simple_root_to_a_few_ulp_in_far_fewer_steps_than_bisection(case):
    g, lo0, hi0, root = ILLINOIS_CASES[case]
    lo, hi, steps = jax.jit(lambda a, b: cx.illinois(g, a, b, g(a), g(b)))(lo0, hi0)
    lo, hi = float(lo), float(hi)
    # the invariant of bisection: lo keeps the side of lo0, hi the other
    assert (float(g(lo)) > 0) == (float(g(lo0)) > 0) != (float(g(hi)) > 0)
    assert abs(hi - lo) <= 4 * np.finfo(float).eps * max(abs(lo), abs(hi))
    assert abs(float(cx.midpoint(lo, hi)) - root) <= 4 * np.spacing(root)
    # bisection to one ulp takes ~ log2((hi0 - lo0) / ulp) >= 50 evaluations here
    assert int(steps) <= 20


def test_illinois_keeps_bisections_guarantee_at_a_kink_and_a_triple_root():
    """Where the chord is no help (a slope ratio of 1e9 across the change, a triple root) the bracket
    still halves at least every third step: 120 steps give 40 halvings at least."""
    for g, root in (
        (lambda v: jnp.where(v > 0.3, 1e-9 * (v - 0.3), 5.0 * (v - 0.3)), 0.3),
        (lambda v: (v - 0.3) ** 3, 0.3),
    ):
        lo, hi, _ = cx.illinois(g, 0.0, 1.0, g(0.0), g(1.0), iterations=120)
        assert float(hi - lo) <= 2.0**-40
        assert float(lo) <= root <= float(hi) or abs(float(cx.midpoint(lo, hi)) - root) < 1e-15


def test_illinois_on_an_empty_bracket_takes_no_step_and_vmaps():
    """An empty bracket (an unused slot of a batch) costs nothing; a batch equals its items."""
    g = lambda v: jnp.exp(v) - 2.0  # noqa: E731
    lo, hi, steps = cx.illinois(g, 0.5, 0.5, g(0.5), g(0.5))
    assert int(steps) == 0 and float(lo) == float(hi) == 0.5
    los = jnp.array([0.0, 0.2, 0.6])
    his = jnp.array([1.0, 0.9, 0.6])
    batch = jax.vmap(lambda a, b: cx.illinois(g, a, b, g(a), g(b)))(los, his)
    for i in range(3):
        one = cx.illinois(g, los[i], his[i], g(los[i]), g(his[i]))
        for x, y in zip(batch, one, strict=True):
            assert float(x[i]) == float(y)
