r"""General variational integrators: discrete Euler-Lagrange equations with holonomic constraints (§1.1).

A **discrete Lagrangian** $L_d(q_k, q_{k+1}, h, \text{args})$ approximates the action over one step,
$\int_{t_k}^{t_{k+1}} L\,dt$ ((1.13)-(1.15)); the discrete action is $S_d = \sum_k L_d(q_k, q_{k+1})$.
Requiring $S_d$ to be stationary for variations of the interior points that keep the holonomic
constraints $g(q) = 0$ ($g: Q \to \mathbb R^c$, $G = \partial g/\partial q$) gives the discrete
Euler-Lagrange equations in SHAKE form

$$
D_2 L_d(q_{k-1}, q_k) + D_1 L_d(q_k, q_{k+1}) + G(q_k)^{\mathsf T}\lambda_k = 0, \qquad g(q_{k+1}) = 0,
$$

one implicit equation per step for $(q_{k+1}, \lambda_k)$ ($n + c$ unknowns). The thesis's (1.22) and
(1.48)-(1.51) are instances: (1.21) times $h$ gives (1.22)-(1.23), and (1.46) gives (1.48)-(1.49) with the
multiplier rescaled, $\lambda^{\text{thesis}}_i = -\lambda_i / h$.

Each step is solved by Newton's method on $z = (q_{k+1}, \lambda_k)$, with the Jacobian from `jax.jacfwd`
(no hand derivatives), starting from $q_{k+1} = 2q_k - q_{k-1}$ and the previous $\lambda$, in a
`lax.while_loop` that stops when every component of the Newton step satisfies
$|\Delta z_i| \le \text{tol}\,(1 + |z_i|)$, or after `max_iterations`. The steps run in `lax.scan`.
Failures are data: per step an int8 status `CONVERGED` (0), `MAX_ITERATIONS` (1) or `NONFINITE` (2), the
residual's max-norm at the returned iterate and the iteration count.

**Starting.** The recursion needs $q_0$ and $q_1$. From a position and velocity $(q_0, v_0)$:

* `start="euler"`: $q_1 = q_0 + h v_0$, as the thesis does ($x_0 = 0$, $v_0 = 1$, $h = 0.5$ gives
  $x_1 = 0.5$). With constraints, $q_1$ is projected along the constraint normals at $q_0$:
  $q_1 = q_0 + h v_0 - G(q_0)^{\mathsf T}\mu$ with $g(q_1) = 0$. This start has an $O(h^2)$ local error
  and so limits the global accuracy to $O(h)$ (unless, as in the thesis's example, $q_0 = 0$ for a linear
  force);
* `start="legendre"`: the discrete Legendre transform, $p_0 + D_1 L_d(q_0, q_1) + G(q_0)^{\mathsf T}
  \lambda_0 = 0$, $g(q_1) = 0$, with $p_0 = \partial L/\partial\dot q(q_0, v_0)$ the continuous momentum;
  this keeps the order of a symmetric $L_d$ (2 for `midpoint` and `trapezoid`). The thesis's (1.21) and
  (1.46) are left-rectangle rules: their DEL recursion is the trapezoid rule's (Störmer-Verlet, order
  2), but their Legendre transform, $q_1 = q_0 + hv_0 - h^2 M^{-1}\nabla U(q_0)$, is only first order,
  so from $(q_0, v_0)$ they give $O(h)$ trajectories with either start.

Positions may be any pytree (flattened with `jax.flatten_util.ravel_pytree`); `L_d` and `g` receive and
the trajectory returns the same structure. Everything is jittable and vmappable over initial conditions,
`h` and `args` (write for one trajectory, `jax.vmap` for a batch); the public functions are jitted with
`equinox.filter_jit` after turning `h`, `tol`, `max_iterations` and Python floats in `args` into arrays,
so new values never recompile. Callables (`L_d`'s functions, `constraint`, `lagrangian`) are static.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import lax
from jax.flatten_util import ravel_pytree

__all__ = [
    "CONVERGED",
    "MAX_ITERATIONS",
    "NONFINITE",
    "STATUS_NAMES",
    "Trajectory",
    "Start",
    "integrate",
    "integrate_pair",
    "start_step",
    "discrete_momentum",
    "del_residual",
]

CONVERGED, MAX_ITERATIONS, NONFINITE = 0, 1, 2
STATUS_NAMES = {CONVERGED: "converged", MAX_ITERATIONS: "max iterations", NONFINITE: "non-finite"}


class Trajectory(NamedTuple):
    """A discrete trajectory (leading axis: saved states; leading batch axes under vmap).

    - `q`: the positions $q_0, q_s, q_{2s}, \\dots, q_N$ ($s$ = `save_every`, $N$ = `n_steps`), a pytree
      like the initial position with a leading axis of length N/s + 1;
    - `multipliers`: (N/s, c) the multiplier of the solve that produced each saved state after $q_0$
      ($\\lambda_k$ of the DEL step; for the first step the start's: $\\lambda_0$ for `legendre`, the
      projection $\\mu$ for `euler`, NaN for a given $q_1$), or None without constraints;
    - `status`: (N/s,) int8, the worst (largest) status over the s steps ending at each saved state:
      0 converged, 1 max iterations reached, 2 non-finite;
    - `residual`: (N/s,) the largest residual max-norm over those steps;
    - `iterations`: (N/s,) int32, the largest Newton iteration count over those steps.
    """

    q: Any
    multipliers: jax.Array | None
    status: jax.Array
    residual: jax.Array
    iterations: jax.Array


class Start(NamedTuple):
    """The first step $q_0 \\to q_1$: `q1` (a pytree like $q_0$), `multiplier` ((c,) or None), int8
    `status`, `residual` (max-norm) and `iterations`, as in `Trajectory`."""

    q1: Any
    multiplier: jax.Array | None
    status: jax.Array
    residual: jax.Array
    iterations: jax.Array


# the ready-made discrete Lagrangians: `hosejax.integrate.rules` (midpoint, trapezoid)


# --- Newton's method -------------------------------------------------------------------------------


def _newton(residual, z0, tol, max_iterations):
    r"""Solve `residual(z) = 0` for flat `z` by Newton's method from `z0`.

    Stops when $|\Delta z_i| \le \text{tol}(1 + |z_i|)$ for every $i$, when an iterate is not finite, or
    after `max_iterations`. Returns (z, status int8, residual max-norm at z, iterations int32).
    """

    def value_and_jacobian(z):
        def f(w):
            r = residual(w)
            return r, r

        jac, r = jax.jacfwd(f, has_aux=True)(z)
        return r, jac

    def newton_step(jac, r):
        if z0.shape[0] == 1:
            return -r / jac[0, 0]
        return -jnp.linalg.solve(jac, r)

    def cond(state):
        _, small, finite, it = state
        return (it < max_iterations) & ~small & finite

    def body(state):
        z, _, _, it = state
        r, jac = value_and_jacobian(z)
        dz = newton_step(jac, r)
        z = z + dz
        small = jnp.all(jnp.abs(dz) <= tol * (1.0 + jnp.abs(z)))
        return z, small, jnp.all(jnp.isfinite(z)), it + 1

    init = (z0, jnp.array(False), jnp.all(jnp.isfinite(z0)), jnp.array(0, jnp.int32))
    z, small, finite, it = lax.while_loop(cond, body, init)
    r = residual(z)
    norm = jnp.max(jnp.abs(r))
    finite = finite & jnp.isfinite(norm)
    status = jnp.where(finite, jnp.where(small, CONVERGED, MAX_ITERATIONS), NONFINITE)
    return z, status.astype(jnp.int8), norm, it


# --- the strided scan (shared with hosejax.models.vi.schemes) -------------------------------------


def _tree_zeros(shapes):
    return jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), shapes)


def _blocked_scan(step, carry, length: int, every: int, done: int = 0, diag0=None):
    """Apply `step(carry) -> (carry, (y, d))` `length` times, keeping y every `every`-th state.

    Step j = 1..length produces state number `done + j`; the y of the states whose number is a multiple
    of `every` are stacked, and each comes with the elementwise max of `d` (a pytree of non-negative
    scalars: status, residual, iterations) over the steps since the previous kept state. `diag0` is the
    running max of the `done % every` steps already taken in the current block (zeros if None).
    Requires (done + length) % every == 0. Returns (carry, ys, ds); with nothing kept, ys = ds = None.
    """
    if (done + length) % every:
        raise ValueError(f"{done} + {length} steps is not a multiple of save_every={every}")
    out_shapes = jax.eval_shape(lambda c: step(c)[1], carry)
    y_zero, d_zero = _tree_zeros(out_shapes[0]), _tree_zeros(out_shapes[1])

    def block(carry, count, d_init):
        def inner(state, _):
            c, _, acc = state
            c, (y, d) = step(c)
            return (c, y, jax.tree.map(jnp.maximum, acc, d)), None

        (carry, y, d), _ = lax.scan(inner, (carry, y_zero, d_init), None, length=count)
        return carry, (y, d)

    pieces = []
    r = done % every
    if r:
        first = every - r
        carry, yd = block(carry, first, d_zero if diag0 is None else diag0)
        pieces.append(jax.tree.map(lambda a: a[None], yd))
        length -= first
    n_blocks = length // every
    if n_blocks:
        if every == 1:
            carry, yd = lax.scan(lambda c, _: step(c), carry, None, length=n_blocks)
        else:
            carry, yd = lax.scan(lambda c, _: block(c, every, d_zero), carry, None, length=n_blocks)
        pieces.append(yd)
    if not pieces:
        return carry, None, None
    ys, ds = jax.tree.map(lambda *a: jnp.concatenate(a, axis=0), *pieces)
    return carry, ys, ds


# --- the integrator --------------------------------------------------------------------------------


class _Flat(NamedTuple):
    Ld: Callable  # Ld(x0, x1) -> scalar, flat positions
    g: Callable | None  # g(x) -> (c,)
    unravel: Callable
    n: int
    c: int


def _flatten(L_d, constraint, q0, h, args) -> tuple[jax.Array, _Flat]:
    x0, unravel = ravel_pytree(q0)
    x0 = x0.astype(jnp.float64)

    def Ld(a, b):
        return jnp.asarray(L_d(unravel(a), unravel(b), h, args)).reshape(())

    if constraint is None:
        return x0, _Flat(Ld, None, unravel, x0.shape[0], 0)

    def g(a):
        return jnp.asarray(constraint(unravel(a)), jnp.float64).reshape(-1)

    c = jax.eval_shape(g, x0).shape[0]
    return x0, _Flat(Ld, g, unravel, x0.shape[0], c)


def _solve_step(f: _Flat, x_k, p_in, guess, lam_guess, tol, max_iterations):
    r"""Solve $p_{in} + D_1 L_d(x_k, x) + G(x_k)^{\mathsf T}\lambda = 0$, $g(x) = 0$ for $(x, \lambda)$."""
    D1 = jax.grad(f.Ld, argnums=0)
    if f.g is None:
        z, status, norm, it = _newton(lambda x: p_in + D1(x_k, x), guess, tol, max_iterations)
        return z, None, status, norm, it
    GkT = jax.jacfwd(f.g)(x_k).T

    def residual(z):
        x, lam = z[: f.n], z[f.n :]
        return jnp.concatenate([p_in + D1(x_k, x) + GkT @ lam, f.g(x)])

    z0 = jnp.concatenate([guess, lam_guess])
    z, status, norm, it = _newton(residual, z0, tol, max_iterations)
    return z[: f.n], z[f.n :], status, norm, it


def _start(f: _Flat, x0, v0, h, args, method, lagrangian, tol, max_iterations):
    guess = x0 + h * v0
    lam0 = jnp.zeros((f.c,), jnp.float64)
    if method == "legendre":

        def L_flat(v):
            return jnp.asarray(lagrangian(f.unravel(x0), f.unravel(v), args)).reshape(())

        p0 = jax.grad(L_flat)(v0)
        return _solve_step(f, x0, p0, guess, lam0, tol, max_iterations)
    # euler
    if f.g is None:
        zero = jnp.zeros((), jnp.float64)
        ok = jnp.all(jnp.isfinite(guess))
        status = jnp.where(ok, CONVERGED, NONFINITE).astype(jnp.int8)
        return guess, None, status, zero, jnp.array(0, jnp.int32)
    G0T = jax.jacfwd(f.g)(x0).T

    def residual(z):
        x, mu = z[: f.n], z[f.n :]
        return jnp.concatenate([x - guess + G0T @ mu, f.g(x)])

    z, status, norm, it = _newton(residual, jnp.concatenate([guess, lam0]), tol, max_iterations)
    return z[: f.n], z[f.n :], status, norm, it


def _run(f: _Flat, x0, x1, lam1, diag1, n_steps, save_every, tol, max_iterations):
    """DEL steps from (x0, x1): returns the assembled Trajectory."""
    D2 = jax.grad(f.Ld, argnums=1)
    constrained = f.g is not None

    def step(carry):
        x_prev, x_cur, lam_prev = carry
        p_in = D2(x_prev, x_cur)
        guess = 2.0 * x_cur - x_prev
        x_next, lam, status, norm, it = _solve_step(
            f, x_cur, p_in, guess, lam_prev, tol, max_iterations
        )
        lam_out = lam if constrained else lam_prev
        return (x_cur, x_next, lam_out), ((x_next, lam_out), (status, norm, it))

    lam_guess = jnp.where(jnp.isfinite(lam1), lam1, 0.0)  # a given q_1 has no multiplier (NaN)
    _, ys, ds = _blocked_scan(step, (x0, x1, lam_guess), n_steps - 1, save_every, 1, diag1)
    diag1_stacked = jax.tree.map(lambda a: a[None], diag1)
    if save_every == 1:
        xs = [x0[None], x1[None]]
        lams = [lam1[None]]
        diags = [diag1_stacked]
    else:
        xs, lams, diags = [x0[None]], [], []
    if ys is not None:
        xs.append(ys[0])
        lams.append(ys[1])
        diags.append(ds)
    x_all = jnp.concatenate(xs, axis=0)
    status, residual, iterations = jax.tree.map(lambda *a: jnp.concatenate(a, axis=0), *diags)
    q = jax.vmap(f.unravel)(x_all)
    multipliers = jnp.concatenate(lams, axis=0) if constrained else None
    return Trajectory(q, multipliers, status, residual, iterations)


def _check_steps(n_steps, save_every):
    if not isinstance(n_steps, int) or n_steps < 1:
        raise ValueError(f"n_steps must be a whole number >= 1, got {n_steps!r}")
    if not isinstance(save_every, int) or save_every < 1 or n_steps % save_every:
        raise ValueError(
            f"save_every must be a whole number >= 1 that divides n_steps={n_steps}, "
            f"got {save_every!r}"
        )


def _arrays(tree):
    """Python floats and array-likes in a pytree as float64 JAX arrays (so that filter_jit traces them)."""

    def conv(a):
        if isinstance(a, float | complex) or (
            hasattr(a, "dtype") and jnp.issubdtype(a.dtype, jnp.floating)
        ):
            return jnp.asarray(a, jnp.float64)
        return a

    return jax.tree.map(conv, tree)


def _positions(tree):
    return jax.tree.map(lambda a: jnp.asarray(a, jnp.float64), tree)


def _continuous(L_d, lagrangian):
    lagrangian = lagrangian if lagrangian is not None else getattr(L_d, "continuous", None)
    if lagrangian is None:
        raise ValueError(
            'start="legendre" needs the continuous Lagrangian: pass lagrangian=L(q, qdot, args) '
            "or a discrete Lagrangian with a .continuous method (midpoint, trapezoid, thesis_*)"
        )
    return lagrangian


@eqx.filter_jit
def _integrate(L_d, q0, v0, h, n_steps, args, constraint, start, lagrangian, tol, max_iter, every):
    x0, f = _flatten(L_d, constraint, q0, h, args)
    v0x = ravel_pytree(v0)[0].astype(jnp.float64)
    x1, lam1, status, norm, it = _start(f, x0, v0x, h, args, start, lagrangian, tol, max_iter)
    lam1 = lam1 if lam1 is not None else jnp.zeros((0,), jnp.float64)
    return _run(f, x0, x1, lam1, (status, norm, it), n_steps, every, tol, max_iter)


@eqx.filter_jit
def _integrate_pair(L_d, q0, q1, h, n_steps, args, constraint, tol, max_iter, every):
    x0, f = _flatten(L_d, constraint, q0, h, args)
    x1 = ravel_pytree(q1)[0].astype(jnp.float64)
    lam1 = jnp.full((f.c,), jnp.nan)
    ok = jnp.all(jnp.isfinite(x0)) & jnp.all(jnp.isfinite(x1))
    diag1 = (
        jnp.where(ok, CONVERGED, NONFINITE).astype(jnp.int8),
        jnp.zeros((), jnp.float64),
        jnp.array(0, jnp.int32),
    )
    return _run(f, x0, x1, lam1, diag1, n_steps, every, tol, max_iter)


def integrate(
    L_d: Callable,
    q0,
    v0,
    h,
    n_steps: int,
    args=None,
    *,
    constraint: Callable | None = None,
    start: str = "euler",
    lagrangian: Callable | None = None,
    tol=1e-12,
    max_iterations=20,
    save_every: int = 1,
) -> Trajectory:
    r"""Integrate the DEL equations of `L_d` for `n_steps` steps from position `q0` and velocity `v0`.

    `L_d(q_k, q_{k+1}, h, args)` is a scalar JAX function of two positions (any pytree, the structure of
    `q0`; `v0` has the same structure); `constraint(q) -> (c,)` optional holonomic constraints
    $g(q) = 0$ ($q_0$ should satisfy them). The first step is `start` ("euler" or "legendre", see the
    module docstring; "legendre" uses `lagrangian(q, qdot, args)` or `L_d.continuous`), then each step
    solves $D_2L_d(q_{k-1}, q_k) + D_1L_d(q_k, q_{k+1}) + G(q_k)^{\mathsf T}\lambda_k = 0$,
    $g(q_{k+1}) = 0$ by Newton's method (`tol`, `max_iterations`). Keeps every `save_every`-th state
    (it must divide `n_steps`). Returns a `Trajectory`; failures are reported in its `status`, never
    raised. Jitted; vmappable over `q0`, `v0`, `h` and `args`.
    """
    _check_steps(n_steps, save_every)
    if start not in ("euler", "legendre"):
        raise ValueError(f'start must be "euler" or "legendre", got {start!r}')
    lag = _continuous(L_d, lagrangian) if start == "legendre" else None
    return _integrate(
        L_d,
        _positions(q0),
        _positions(v0),
        jnp.asarray(h, jnp.float64),
        n_steps,
        _arrays(args),
        constraint,
        start,
        lag,
        jnp.asarray(tol, jnp.float64),
        jnp.asarray(max_iterations, jnp.int32),
        save_every,
    )


def integrate_pair(
    L_d: Callable,
    q0,
    q1,
    h,
    n_steps: int,
    args=None,
    *,
    constraint: Callable | None = None,
    tol=1e-12,
    max_iterations=20,
    save_every: int = 1,
) -> Trajectory:
    r"""Like `integrate`, but from two given positions $q_0, q_1$ (the first step is not solved: its
    status is 0 when both are finite, its multiplier NaN). `n_steps` counts the step $q_0 \to q_1$."""
    _check_steps(n_steps, save_every)
    return _integrate_pair(
        L_d,
        _positions(q0),
        _positions(q1),
        jnp.asarray(h, jnp.float64),
        n_steps,
        _arrays(args),
        constraint,
        jnp.asarray(tol, jnp.float64),
        jnp.asarray(max_iterations, jnp.int32),
        save_every,
    )


@eqx.filter_jit
def _start_step(L_d, q0, v0, h, args, constraint, method, lagrangian, tol, max_iter):
    x0, f = _flatten(L_d, constraint, q0, h, args)
    v0x = ravel_pytree(v0)[0].astype(jnp.float64)
    x1, lam, status, norm, it = _start(f, x0, v0x, h, args, method, lagrangian, tol, max_iter)
    return Start(f.unravel(x1), lam, status, norm, it)


def start_step(
    L_d: Callable,
    q0,
    v0,
    h,
    args=None,
    *,
    constraint: Callable | None = None,
    method: str = "euler",
    lagrangian: Callable | None = None,
    tol=1e-12,
    max_iterations=20,
) -> Start:
    r"""The first position $q_1$ from $(q_0, v_0)$: `method="euler"` ($q_1 = q_0 + hv_0$, projected onto
    $g = 0$ along $G(q_0)^{\mathsf T}$) or `"legendre"` ($p_0 = -D_1L_d(q_0, q_1) - G(q_0)^{\mathsf T}
    \lambda_0$, $g(q_1) = 0$, $p_0 = \partial L/\partial\dot q(q_0, v_0)$). Returns a `Start`."""
    if method not in ("euler", "legendre"):
        raise ValueError(f'method must be "euler" or "legendre", got {method!r}')
    lag = _continuous(L_d, lagrangian) if method == "legendre" else None
    return _start_step(
        L_d,
        _positions(q0),
        _positions(v0),
        jnp.asarray(h, jnp.float64),
        _arrays(args),
        constraint,
        method,
        lag,
        jnp.asarray(tol, jnp.float64),
        jnp.asarray(max_iterations, jnp.int32),
    )


def discrete_momentum(L_d: Callable, q0, q1, h, args=None):
    r"""The discrete momentum at $q_1$, $p_1 = D_2 L_d(q_0, q_1)$ (a pytree like $q_1$); by the DEL
    equations it also equals $-D_1L_d(q_1, q_2) - G(q_1)^{\mathsf T}\lambda_1$."""
    return jax.grad(lambda b: L_d(q0, b, h, args))(q1)


def del_residual(L_d: Callable, q_prev, q, q_next, h, args=None):
    r"""$D_2L_d(q_{k-1}, q_k) + D_1L_d(q_k, q_{k+1})$ (a pytree like $q_k$): zero on an unconstrained
    discrete trajectory, and in the span of $G(q_k)^{\mathsf T}$ on a constrained one."""
    d2 = jax.grad(lambda b: L_d(q_prev, b, h, args))(q)
    d1 = jax.grad(lambda a: L_d(a, q_next, h, args))(q)
    return jax.tree.map(jnp.add, d2, d1)
