"""The multi-start Newton search (hosejax.numerics.roots): the queue of `newton_queue` / `find_roots_batch`
against the fixed-length `newton` / `find_roots`, on equations with closed-form roots."""

import jax
import jax.numpy as jnp
import numpy as np

from hosejax.numerics.roots import Search, find_roots, find_roots_batch, newton, newton_queue


def cubic(x, p):
    """x_i^3 - a x_i = 0 with a = p["a"] (roots 0, +-sqrt(a)) coupled by a small linear term."""
    return x**3 - p["a"] * x + 0.1 * (jnp.roll(x, 1) - x)


def test_queue_gives_the_fixed_length_newton_ends_and_fewer_steps():
    rng = np.random.default_rng(0)
    params = {"a": jnp.asarray([1.0, 2.0, 3.0])}
    x0 = rng.uniform(-3.0, 3.0, (30, 2))
    owner = np.repeat(np.arange(3), 10)
    # 7 slots for 30 tasks: most tasks are started by a slot another task left
    xs, res, steps = jax.jit(
        lambda p: newton_queue(cubic, p, jnp.asarray(x0), jnp.asarray(owner), 40, 1e-10, lanes=7)
    )(params)
    for t in range(30):
        p = {"a": params["a"][owner[t]]}
        x_ref, r_ref = newton(lambda z, p=p: cubic(z, p), jnp.asarray(x0[t]), 40)
        if r_ref <= 1e-10:
            np.testing.assert_allclose(xs[t], x_ref, atol=1e-9)
            assert res[t] <= 1e-10
            assert 1 <= steps[t] < 40
        # the residual returned is that of the returned x
        np.testing.assert_allclose(res[t], np.max(np.abs(cubic(xs[t], p))), rtol=1e-12, atol=1e-14)


def test_find_roots_batch_is_find_roots_at_every_point():
    search = Search(box=3.0, starts=32, max_roots=12)
    starts = search.start_points(2)
    a = jnp.asarray([0.5, 1.0, 2.5, 4.0])
    batch = jax.jit(
        lambda a: find_roots_batch(cubic, {"a": a}, starts, search, first=jnp.zeros(2), lanes=16)
    )(a)
    for i in range(len(a)):
        one = find_roots(lambda x, i=i: cubic(x, {"a": a[i]}), starts, search, first=jnp.zeros(2))
        assert int(batch.count[i]) == int(one.count)
        assert int(batch.converged[i]) == int(one.converged)
        found = np.asarray(batch.x[i])[np.isfinite(batch.x[i][:, 0])]
        ref = np.asarray(one.x)[np.isfinite(one.x[:, 0])]
        np.testing.assert_array_equal(found[0], 0.0)  # the given first root leads
        # the same set (roots with equal mean x may come in either order)
        assert np.max(np.min(np.max(np.abs(found[:, None] - ref[None]), axis=2), axis=1)) <= 1e-9
        for x in found:  # an independent check: the equation itself
            assert np.max(np.abs(np.asarray(cubic(x, {"a": a[i]})))) <= search.ftol
