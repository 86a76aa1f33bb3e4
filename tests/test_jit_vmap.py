"""jit and vmap give the same results as single calls, and new parameter values never recompile."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as ref

from hosejax.models.tube3 import equations as tube3
from hosejax.models.tube3.params import PARAMETER_NAMES, Tube3Params


def _leaves_equal(a, b):
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        np.testing.assert_allclose(
            np.asarray(x), np.asarray(y), rtol=1e-13, atol=1e-13, equal_nan=True
        )


def test_vmap_equals_single_calls(rng):
    pv = ref.random_params(rng, 64)
    batched = jax.vmap(tube3.analyze)(Tube3Params(**pv))
    for i in range(0, 64, 7):
        single = tube3.analyze(Tube3Params(**{k: v[i] for k, v in pv.items()}))
        _leaves_equal(jax.tree.map(lambda leaf, i=i: leaf[i], batched), single)


@pytest.mark.parametrize("name", PARAMETER_NAMES)
def test_vmappable_over_every_parameter(name):
    lo = {"mu0": -1.0, "u0": 0.05}.get(name, 0.5)
    values = jnp.linspace(lo, 2.0, 5)
    fn = jax.vmap(lambda v: tube3.analyze(Tube3Params().replace(**{name: v})).x)
    out = np.asarray(fn(values))
    for i, v in enumerate(np.asarray(values)):
        np.testing.assert_allclose(
            out[i], tube3.analyze(Tube3Params(**{name: float(v)})).x, rtol=1e-14, equal_nan=True
        )


def test_new_parameter_values_do_not_recompile(rng):
    @jax.jit
    @eqx.debug.assert_max_traces(max_traces=1)
    def kernel(p):
        return tube3.analyze(p), tube3.residual(0.3, 0.1, 0.2, p)

    for _ in range(5):
        kernel(Tube3Params(**{k: float(v) for k, v in ref.random_params(rng).items()}))
    # python floats, numpy scalars and jax scalars all become the same float64 leaves
    kernel(Tube3Params(u0=1, xi=np.float32(2.0), rho=jnp.float64(3.0)))
    assert kernel._cache_size() == 1


def test_batched_kernel_compiles_once_per_shape(rng):
    @jax.jit
    @eqx.debug.assert_max_traces(max_traces=1)
    def kernel(p):
        return jax.vmap(tube3.analyze)(p)

    for _ in range(3):
        kernel(Tube3Params(**ref.random_params(rng, 128)))
    assert kernel._cache_size() == 1


def test_gradients_flow_through_the_equilibria():
    # d x_eq / d u0 by autodiff equals the implicit-function value -dp/du0 / dp/dx (a second route)
    p = Tube3Params()
    dx = jax.grad(lambda u: tube3.equilibria(p.replace(u0=u)).x[1])(0.5)
    x0 = float(tube3.equilibria(p).x[1])
    c = lambda u: tube3.cubic_coefficients(p.replace(u0=u))  # noqa: E731
    poly = lambda x, u: jnp.polyval(c(u), x)  # noqa: E731
    implicit = -jax.grad(poly, 1)(x0, 0.5) / jax.grad(poly, 0)(x0, 0.5)
    np.testing.assert_allclose(dx, implicit, rtol=1e-10)
