r"""The m-point stretching tube of thesis §4, for any number of segments n >= 2.

Written by hand: only the discrete Lagrangian (2.46) in 1-D without rotation, the kinematics (4.1)-(4.4)
and the closures. Everything else is automatic differentiation.

**Kinematics** (4.1)-(4.4). Points $r_0 = 0$, $r_i = ih + h\sum_{j\le i} x_j$ ($i < n$),
$r_n = r_{n-1} + h$: dofs $x_1, \dots, x_{n-1}$, the last segment rigid. Segment $i = 0..n-1$ has
$\kappa_i = r_{i+1} - r_i = h(1 + x_{i+1})$ ($\kappa_{n-1} = h$), the velocity of its left point
$\gamma_i = h\sum_{j \le i}\dot x_j$ ($\gamma_0 = 0$) and the area $F_i = F_1 - \tfrac\beta2(\kappa_i - h)^2$
(4.4) ($F_a$ of (3.13) is the parameter `F1`).

**Lagrangian** (2.46) with $\omega = 0$, $\lambda = \mathrm{Id}$ (the $\mathbb J$ term is a constant):
$$\ell = \sum_{i=0}^{n-1} \tfrac12\Big(\alpha\gamma_i^2 + \rho F_i\big(\gamma_i + \tfrac{\kappa_i}{h}u_i\big)^2
  - \xi\big(\tfrac{\kappa_i}{h} - 1\big)^2\Big)\tfrac{\kappa_i}{h}.$$
As in (3.38) the factor $|\kappa_i/h|$ is taken as $\kappa_i/h$ (the thesis's $1 + x$), so the equations
are the analytic continuation through $x_i < -1$ that (3.38) is.

**Inflow closure** (2.39)/(4.7): the flux $q_i = F_i u_i$ obeys $q_{i+1} = q_i - h\,\dot F_i$, so
$u_i = (F_0 u_0 - h\sum_{j<i}\dot F_j)/F_i$ with $u_0$ the inflow speed ($\dot F_j$ by autodiff).

**Pressure multipliers**: `uniform`, $\mu_i = \mu_0$ for all $i$ (the literal reading of (4.9)); or
`momentum`, $\mu_i$ from the discrete fluid momentum law (2.50),
$\tfrac{d}{dt}\big(\tfrac{\Pi_i}{F_i}\big) + \tfrac1h\big(\tfrac{u_i}{F_i}\Pi_i - \tfrac{u_{i-1}}{F_{i-1}}\Pi_{i-1}
+ \mu_i - \mu_{i-1}\big) = 0$ with $\Pi_i = \partial\ell/\partial u_i$, i.e.
$\mu_i = \mu_0 + \tfrac{u_0}{F_0}\Pi_0 - \tfrac{u_i}{F_i}\Pi_i - h\sum_{j=1}^{i}\tfrac{d}{dt}\tfrac{\Pi_j}{F_j}$.

**Point equations** (4.9), $i = 1..n-1$:
$$\frac{d}{dt}\frac{\partial\ell}{\partial\gamma_i} + E_i - E_{i-1} = 0,\qquad
  E_i = \frac{\partial\ell}{\partial\kappa_i} - \mu_i\frac{\partial F_i}{\partial\kappa_i},$$
with the partial derivatives of $\ell$ by `jax.grad` and the time derivative by a JVP along
$(\dot x, \ddot x)$. Scaled as (3.38): $\tau = t/T$, divided by $\rho F_1 h$. The residual is affine in
$x''$, so $M(x, x')x'' = f(x, x')$ with $M = \partial R/\partial x''$. For n = 2 this is exactly (3.38).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from hosejax.models.tube3.params import Tube3Params
from hosejax.numerics import linear

__all__ = [
    "MPoint",
    "CLOSURES",
    "kinematics",
    "area",
    "lagrangian",
    "inflow",
    "residual",
    "mass_matrix",
    "vector_field",
    "steady_residual",
    "steady_jacobian",
    "linearization",
    "leading_eigenvalue",
    "analyze",
    "analyze_batch",
]

CLOSURES = ("uniform", "momentum")


@dataclasses.dataclass(frozen=True)
class MPoint:
    """The structure of the model (static: changing it recompiles): segments and the multiplier closure."""

    n_segments: int
    mu_closure: str = "uniform"

    def __post_init__(self):
        if not isinstance(self.n_segments, int) or self.n_segments < 2:
            raise ValueError(f"n_segments must be a whole number >= 2, got {self.n_segments!r}")
        if self.mu_closure not in CLOSURES:
            raise ValueError(
                f"mu_closure must be one of {', '.join(CLOSURES)}, got {self.mu_closure!r}"
            )

    @property
    def dof(self) -> int:
        return self.n_segments - 1


def kinematics(x, xd, p: Tube3Params):
    """(gamma, kappa) of the n segments from the dofs x (n-1,) and their velocities (4.1)-(4.3)."""
    gamma = p.h * jnp.concatenate([jnp.zeros(1), jnp.cumsum(xd)])
    kappa = p.h * (1.0 + jnp.concatenate([x, jnp.zeros(1)]))
    return gamma, kappa


def area(kappa, p: Tube3Params):
    r"""$F_i = F_1 - \tfrac\beta2(\kappa_i - h)^2$ (3.13)/(4.4), elementwise."""
    return p.F1 - 0.5 * p.beta * (kappa - p.h) ** 2


def lagrangian(gamma, kappa, u, p: Tube3Params):
    """The discrete Lagrangian (2.46) in 1-D without rotation (the only energy written by hand)."""
    stretch = kappa / p.h
    density = 0.5 * (
        p.alpha * gamma**2
        + p.rho * area(kappa, p) * (gamma + stretch * u) ** 2
        - p.xi * (stretch - 1.0) ** 2
    )
    return jnp.sum(density * stretch)


def inflow(x, xd, p: Tube3Params):
    r"""Fluid speeds $u_i$ of the segments from the volume law (2.39): $F_i u_i = F_0u_0 - h\sum_{j<i}\dot F_j$."""
    _, kappa = kinematics(x, xd, p)
    F, F_dot = jax.jvp(lambda x_: area(kinematics(x_, xd, p)[1], p), (x,), (xd,))
    flux = F[0] * p.u0 - p.h * jnp.concatenate([jnp.zeros(1), jnp.cumsum(F_dot[:-1])])
    return flux / F


def _residual_physical(model: MPoint, x, xd, xdd, p: Tube3Params):
    """(4.9) for i = 1..n-1 in physical time, not yet scaled."""

    def state(x_, xd_):
        gamma, kappa = kinematics(x_, xd_, p)
        return gamma, kappa, inflow(x_, xd_, p)

    def momentum(x_, xd_):  # dl/dgamma_i along the motion
        return jax.grad(lagrangian, argnums=0)(*state(x_, xd_), p)

    _, d_momentum = jax.jvp(momentum, (x, xd), (xd, xdd))
    gamma, kappa, u = state(x, xd)
    dl_dkappa = jax.grad(lagrangian, argnums=1)(gamma, kappa, u, p)
    dF_dkappa = jax.grad(lambda k: jnp.sum(area(k, p)))(kappa)
    if model.mu_closure == "uniform":
        mu = jnp.full_like(kappa, p.mu0)
    else:  # (2.50), summed from mu_0 = mu0

        def pi_over_F(x_, xd_):
            g_, k_, u_ = state(x_, xd_)
            return jax.grad(lagrangian, argnums=2)(g_, k_, u_, p) / area(k_, p)

        ratio, d_ratio = jax.jvp(pi_over_F, (x, xd), (xd, xdd))  # Pi_i / F_i and its rate
        flux_term = u * ratio  # (u_i / F_i) Pi_i
        mu = (
            p.mu0
            + flux_term[0]
            - flux_term
            - p.h * jnp.concatenate([jnp.zeros(1), jnp.cumsum(d_ratio[1:])])
        )
    E = dl_dkappa - mu * dF_dkappa
    return d_momentum[1:] + E[1:] - E[:-1]


def residual(model: MPoint, x, xp, xpp, p: Tube3Params):
    """The point equations (4.9) for the dofs x (n-1,), scaled like (3.38): tau = t/T, / (rho F1 h)."""
    x, xp, xpp = (jnp.asarray(v, jnp.float64) for v in (x, xp, xpp))
    r = _residual_physical(model, x, xp / p.T, xpp / p.T**2, p)
    return r * p.T**2 / (p.rho * p.F1 * p.h)


def mass_matrix(model: MPoint, x, xp, p: Tube3Params):
    r"""$M = \partial R/\partial x''$ (the residual is affine in $x''$)."""
    zero = jnp.zeros_like(jnp.asarray(x, jnp.float64))
    return jax.jacfwd(lambda a: residual(model, x, xp, a, p))(zero)


def vector_field(model: MPoint, t, y, p: Tube3Params):
    """First-order form, y = [x (n-1), x' (n-1)] -> [x', x''] with M x'' = -R(x, x', 0)."""
    del t
    d = model.dof
    x, xp = y[:d], y[d:]
    zero = jnp.zeros(d)
    f = -residual(model, x, xp, zero, p)
    xpp = jnp.linalg.solve(mass_matrix(model, x, xp, p), f)
    return jnp.concatenate([xp, xpp])


def steady_residual(model: MPoint, x, p: Tube3Params):
    """R(x, 0, 0): zero at the equilibria. At rest the time derivatives in (4.9), (4.7) and (2.50)
    vanish, so this evaluates (4.9) without them (the same function as `residual(model, x, 0, 0, p)`,
    which the tests check, at a fraction of the cost of the Newton iterations' Jacobians):
    E_i - E_{i-1} with gamma = 0, u_i = F_0 u_0 / F_i and, for `momentum`, mu_i = mu0 + (u_0/F_0) Pi_0
    - (u_i/F_i) Pi_i."""
    x = jnp.asarray(x, jnp.float64)
    zero = jnp.zeros_like(x)
    gamma, kappa = kinematics(x, zero, p)
    F = area(kappa, p)
    u = F[0] * p.u0 / F
    dl_dkappa = jax.grad(lagrangian, argnums=1)(gamma, kappa, u, p)
    dF_dkappa = jax.grad(lambda k: jnp.sum(area(k, p)))(kappa)
    if model.mu_closure == "uniform":
        mu = jnp.full_like(kappa, p.mu0)
    else:
        flux_term = u * jax.grad(lagrangian, argnums=2)(gamma, kappa, u, p) / F
        mu = p.mu0 + flux_term[0] - flux_term
    E = dl_dkappa - mu * dF_dkappa
    return (E[1:] - E[:-1]) * p.T**2 / (p.rho * p.F1 * p.h)


def _steady_pattern(d: int):
    r"""(colour of each column, the structural nonzeros (d, d)) of the Jacobian of `steady_residual`.

    At rest $E_i$ depends on $\kappa_i$ (dof $x_i$, 0-based) and, through $u_i = F_0u_0/F_i$ (and for
    `momentum` $\mu_i$, through $\Pi_0$), on $\kappa_0$ (dof $x_0$) only, so row $k$ of
    $\partial(E_{k+1} - E_k)/\partial x$ is nonzero in columns $0, k, k+1$ alone: column 0 is one colour,
    the odd and the even columns $\ge 1$ two more (no row meets two columns of one colour)."""
    j = np.arange(d)
    colour = np.where(j == 0, 0, np.where(j % 2 == 1, 1, 2))
    k = j[:, None]
    pattern = (j[None, :] == 0) | (j[None, :] == k) | (j[None, :] == k + 1)
    return colour, pattern


def steady_jacobian(model: MPoint, x, p: Tube3Params):
    r"""$\partial R(x, 0, 0)/\partial x$ from three JVPs of `steady_residual` (a coloured Jacobian: the
    sparsity of (4.9) at rest, see `_steady_pattern`), instead of the d of `jax.jacfwd`. The same numbers
    as `jax.jacfwd` (the other columns of a colour contribute exact zeros; the tests check)."""
    x = jnp.asarray(x, jnp.float64)
    d = x.shape[0]
    colour, pattern = _steady_pattern(d)
    if d < 3:
        return jax.jacfwd(lambda z: steady_residual(model, z, p))(x)
    masks = np.stack([colour == c for c in range(3)])  # (3, d): the tangents
    fn = lambda z: steady_residual(model, z, p)  # noqa: E731
    # row c of the compressed Jacobian is J @ t_c; entry (k, j) of J is its entry k, c = colour(j)
    compressed = jax.vmap(lambda t: jax.jvp(fn, (x,), (t,))[1])(jnp.asarray(masks, jnp.float64))
    spread = jnp.asarray(pattern[None] & masks[:, None, :], jnp.float64)  # (3, d, d)
    return jnp.sum(compressed[:, :, None] * spread, axis=0)


# ---- equilibria and their stability ------------------------------------------------------------


def linearization(model: MPoint, x, p: Tube3Params):
    r"""The Jacobian of the first-order system at an equilibrium x (where R(x, 0, 0) = 0):
    $\begin{pmatrix}0 & I\\ -M^{-1}K & -M^{-1}C\end{pmatrix}$ with $K = \partial R/\partial x$,
    $C = \partial R/\partial x'$, $M = \partial R/\partial x''$ at (x, 0, 0): C and M from one `jacfwd`
    of the residual (4.9) in (x', x'') (the derivative of M multiplies R = 0), K from the coloured
    `steady_jacobian` (R(x, 0, 0) is `steady_residual`). Equal to `jax.jacfwd` of `vector_field` there,
    at a fraction of its cost."""
    d = model.dof
    x = jnp.asarray(x, jnp.float64)
    jac = jax.jacfwd(lambda v: residual(model, x, v[:d], v[d:], p))(jnp.zeros(2 * d))
    return linear.first_order(jac[:, d:], jac[:, :d], steady_jacobian(model, x, p))


def leading_eigenvalue(model: MPoint, x, p: Tube3Params):
    """(Re, Im) of the eigenvalue with the largest real part of the linearization at the equilibrium x."""
    return linear.leading(jnp.linalg.eigvals(linearization(model, x, p)))


def _stability(model: MPoint, roots, p: Tube3Params) -> dict:
    """The `analyze` dict of one point from its Roots: eigenvalues of `linearization` at every slot."""
    found = jnp.isfinite(roots.x[:, 0])

    def eigen(x):
        ev = jnp.linalg.eigvals(linearization(model, jnp.where(jnp.isfinite(x), x, 0.0), p))
        order = jnp.lexsort((-jnp.imag(ev), -jnp.real(ev)))
        return jnp.real(ev)[order], jnp.imag(ev)[order]

    re, im = jax.vmap(eigen)(roots.x)
    re = jnp.where(found[:, None], re, jnp.nan)
    im = jnp.where(found[:, None], im, jnp.nan)
    stable = jnp.where(found, jnp.all(re < 0, axis=1).astype(jnp.int8), jnp.int8(-1))
    return {
        "x": roots.x,
        "residual": roots.residual,
        "eig_re": re,
        "eig_im": im,
        "stable": stable,
        "count": roots.count,
        "converged": roots.converged,
    }


def analyze(model: MPoint, p: Tube3Params, starts, search) -> dict:
    """Every real equilibrium in the search box and its linear stability, at one parameter point.

    Returns a dict of fixed-size arrays (pad: NaN, or -1 for `stable`): `x` (max_roots, n-1), `residual`
    (max_roots,), `eig_re`, `eig_im` (max_roots, 2(n-1)) the eigenvalues of the autodiff Jacobian of
    the first-order system by descending real part, `stable` (max_roots,) int8 (1 if every Re < 0),
    `count` (distinct equilibria found) and `converged` (starts that converged). x = 0 is always
    branch 0. Pure: vmap it over parameter points (for many points `analyze_batch` is faster).
    """
    from hosejax.numerics.roots import find_roots

    d = model.dof
    roots = find_roots(
        lambda x: steady_residual(model, x, p),
        starts,
        search,
        first=jnp.zeros(d),
        jacobian=lambda x: steady_jacobian(model, x, p),
    )
    return _stability(model, roots, p)


def analyze_batch(model: MPoint, points: Tube3Params, starts, search, lanes: int = 256) -> dict:
    """`analyze` at P parameter points at once (`points`: every field of shape (P,)); every output gets
    a leading axis (P,). The P x S Newton runs share one queue (`roots.find_roots_batch`): a converged
    start stops instead of running all `max_iterations`. The same equilibria and eigenvalues as
    `vmap(analyze)` to rounding."""
    from hosejax.numerics.roots import find_roots_batch

    d = model.dof
    roots = find_roots_batch(
        lambda x, p: steady_residual(model, x, p),
        points,
        starts,
        search,
        first=jnp.zeros(d),
        jacobian=lambda x, p: steady_jacobian(model, x, p),
        lanes=lanes,
    )
    return jax.vmap(lambda r, p: _stability(model, r, p))(roots, points)


def singular_indicator(model: MPoint, x, p: Tube3Params):
    r"""$\min_i M_{ii}(x)/M_{ii}(0)$: 1 at rest, 0 where the mass matrix (lower triangular: $\gamma_i$
    and $u_i$ depend on $\dot x_{1..i}$ only) becomes singular."""
    d = model.dof
    diag = jnp.diagonal(mass_matrix(model, x, jnp.zeros(d), p))
    rest = jnp.diagonal(mass_matrix(model, jnp.zeros(d), jnp.zeros(d), p))
    return jnp.min(diag / rest)


def system(model: MPoint, starts, search):
    """The model as a `hosejax.integrate.trajectories.System` (equilibria from the same search)."""
    from hosejax.integrate.trajectories import System
    from hosejax.numerics.roots import find_roots

    def equilibria(p):
        return find_roots(
            lambda x: steady_residual(model, x, p), starts, search, first=jnp.zeros(model.dof)
        ).x

    return System(
        dof=model.dof,
        field=lambda t, y, p: vector_field(model, t, y, p),
        singular=lambda x, p: singular_indicator(model, x, p),
        equilibria=equilibria,
    )
