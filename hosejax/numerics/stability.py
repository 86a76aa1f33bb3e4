r"""Linear stability by automatic differentiation.

For a scalar second-order equation $F(x, x', x''; p) = 0$ with a steady state $F(x_0, 0, 0; p) = 0$,
substituting $x = x_0 + \epsilon e^{r\tau}$ and keeping $O(\epsilon)$ gives the characteristic equation
(3.50)

$$
c_2 r^2 + c_1 r + c_0 = 0, \qquad
c_2 = \partial_{x''}F,\; c_1 = \partial_{x'}F,\; c_0 = \partial_x F \quad\text{at } (x_0, 0, 0).
$$

The coefficients come from `jax.grad` of the residual itself, not from hand formulas (the printed
(3.51)-(3.53) have typos, see the docs: errata). The equilibrium is linearly stable when both roots have
negative real part; by the Routh-Hurwitz criterion for a quadratic that is exactly when $c_0, c_1, c_2$
are nonzero and share one sign.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from hosejax.numerics.polynomial import quadratic_roots

__all__ = [
    "characteristic_coefficients",
    "characteristic_coefficient_terms",
    "characteristic_roots",
    "is_stable",
    "jacobian_eigenvalues",
    "classify",
]


def characteristic_coefficient_terms(residual, x0, args):
    """(c2, c1, c0) of (3.50) as a tuple of scalars: the gradient of `residual(x, xp, xpp, args)` at
    (x0, 0, 0). The unstacked form is the fast one inside batched kernels."""
    x0 = jnp.asarray(x0, jnp.float64)
    zero = jnp.zeros_like(x0)
    dx, dxp, dxpp = jax.grad(residual, argnums=(0, 1, 2))(x0, zero, zero, args)
    return dxpp, dxp, dx


def characteristic_coefficients(residual, x0, args):
    """The coefficients (c2, c1, c0) of (3.50): the gradient of `residual(x, xp, xpp, args)` at (x0, 0, 0).

    Returns an array of shape (3,) ordered as in $c_2 r^2 + c_1 r + c_0$.
    """
    return jnp.stack(characteristic_coefficient_terms(residual, x0, args))


def characteristic_roots(coeffs):
    """The two roots r of c2 r^2 + c1 r + c0 = 0 (complex128, by descending real part)."""
    return quadratic_roots(coeffs[0], coeffs[1], coeffs[2])


def is_stable(roots):
    """True when every root has a strictly negative real part (NaN roots count as not stable)."""
    return jnp.all(jnp.real(roots) < 0, axis=-1)


def jacobian_eigenvalues(vector_field, y0, args):
    """Eigenvalues of the Jacobian of a first-order field `f(t, y, args)` at the state `y0` (complex).

    For (3.38) in first-order form these are the same two roots as `characteristic_roots`; for the
    m-point tube they are the 2(n-1) eigenvalues of the linearization.
    """
    jac = jax.jacfwd(lambda y: vector_field(0.0, y, args))(jnp.asarray(y0, jnp.float64))
    return jnp.linalg.eigvals(jac)


def classify(roots, tol: float = 0.0) -> str:
    """A name for the linear type of an equilibrium from its two characteristic roots (host-side).

    ``saddle`` (real roots of opposite sign), ``stable node`` / ``unstable node`` (real, one sign),
    ``stable focus`` / ``unstable focus`` (complex pair), ``center`` (purely imaginary pair),
    ``degenerate`` (a zero root) or ``singular`` (a root lost at infinity, when c2 = 0).
    """
    r = np.asarray(roots, dtype=complex)
    if not np.all(np.isfinite(r)):
        return "singular"
    re, im = r.real, r.imag
    if np.any(np.abs(im) > 0):
        if abs(re[0]) <= tol:
            return "center"
        return "stable focus" if re[0] < 0 else "unstable focus"
    if np.any(np.abs(re) <= tol):
        return "degenerate"
    if re[0] * re[1] < 0:
        return "saddle"
    return "stable node" if re[0] < 0 else "unstable node"
