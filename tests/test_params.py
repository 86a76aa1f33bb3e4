import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hosejax.models.tube3 import params as hp
from hosejax.models.tube3.params import ParameterError, Tube3Params


def test_defaults_are_the_thesis_parameters():
    # (3.49) and u0 = 0.5 from (3.40)
    p = Tube3Params()
    expected = dict(h=0.1, T=1.0, mu0=1.0, rho=11.0, F1=2.0, alpha=1.0, beta=3.0, xi=1.0, u0=0.5)
    assert p.to_dict() == expected
    assert all(getattr(p, k).dtype == jnp.float64 for k in expected)


@pytest.mark.parametrize(
    "name,value",
    [
        ("h", 0.0),
        ("h", -0.1),
        ("T", 0.0),
        ("rho", -1.0),
        ("F1", 0.0),
        ("beta", 0.0),
        ("alpha", -1e-9),
        ("xi", -2.0),
        ("u0", float("nan")),
        ("mu0", float("inf")),
        ("xi", float("nan")),
        ("h", float("inf")),
    ],
)
def test_out_of_range_values_are_rejected_with_the_name(name, value):
    with pytest.raises(ParameterError, match=rf"^{name} \(") as err:
        Tube3Params(**{name: value})
    assert "must be" in str(err.value)


@pytest.mark.parametrize("name,value", [("alpha", 0.0), ("xi", 0.0), ("u0", -1.0), ("mu0", -5.0)])
def test_boundary_values_that_are_allowed(name, value):
    assert float(getattr(Tube3Params(**{name: value}), name)) == value


def test_arrays_are_checked_everywhere():
    with pytest.raises(ParameterError, match=r"rho .*got -3 \(at index \(2,\)\)"):
        Tube3Params(rho=np.array([1.0, 2.0, -3.0]))


def test_non_numbers_and_unknown_names():
    with pytest.raises(ParameterError, match="not a number"):
        Tube3Params(xi="stiff")
    with pytest.raises(ParameterError, match="unknown parameter.*'gamma'"):
        Tube3Params.from_dict({"gamma": 1.0})
    with pytest.raises(ParameterError, match="unknown parameter"):
        Tube3Params().replace(u1=2.0)
    with pytest.raises(ParameterError, match="beta"):
        Tube3Params().replace(beta=-1.0)


def test_validation_never_runs_inside_jit():
    # inside jitted code a bad value is data, not an exception
    out = jax.jit(lambda h: Tube3Params(h=h).h)(-1.0)
    assert float(out) == -1.0


def test_derived_groups_match_their_definitions(rng):
    v = {k: rng.uniform(0.5, 3.0) for k in hp.PARAMETER_NAMES}
    p = Tube3Params(**v)
    h, T, mu0, rho, F1, alpha, beta, xi, u0 = (v[k] for k in hp.PARAMETER_NAMES)
    V0 = u0 * T / h
    Z = h**2 / F1
    np.testing.assert_allclose(hp.A(p), alpha / (rho * F1), rtol=1e-15)
    np.testing.assert_allclose(hp.Z(p), Z, rtol=1e-15)
    np.testing.assert_allclose(hp.V0(p), V0, rtol=1e-15)
    np.testing.assert_allclose(hp.P(p), xi * T**2 / (rho * h**2 * F1), rtol=1e-15)
    np.testing.assert_allclose(hp.Z_tilde(p), 0.5 * V0**2 * beta * Z, rtol=1e-15)
    np.testing.assert_allclose(hp.M0(p), mu0 * beta * T**2 / (rho * F1), rtol=1e-15)


def test_broadcast_makes_every_field_one_shape():
    p = Tube3Params(u0=jnp.linspace(0.1, 1.0, 5)).broadcast()
    assert all(jnp.shape(getattr(p, k)) == (5,) for k in hp.PARAMETER_NAMES)
    assert np.all(np.asarray(p.rho) == 11.0)
