r"""The thesis's §1 schemes exactly as written, and their energy diagnostics.

* (1.23), the variational integrator of the oscillator: $x_{i+1} = (2 - kh^2/m)\,x_i - x_{i-1}$;
* (1.20), forward Euler on the oscillator's field (1.18)-(1.19): `explicit_euler(oscillator.field, ...)`;
* (1.39), the field of the particle on the circle for $L = 0$ (`circle_field`; any $L$:
  `hosejax.models.vi.circle.field`), with explicit Euler (1.40) and RK4 (1.41)-(1.45) for any field;
* (1.71)-(1.72), the polar variational scheme
  $\theta_{i+1} = \theta_i + \arcsin\big(\sin(\theta_i - \theta_{i-1}) - \tfrac{h^2 kL}{m}\sin\theta_i\big)$,
  with a per-step status: the arcsin is undefined when its argument leaves $[-1, 1]$, and it can only
  return steps in $[-\pi/2, \pi/2]$, so a step that should exceed $\pi/2$ comes back folded.

Every scheme is one trajectory in a `lax.scan` (jitted; `jax.vmap` for a batch); trajectories keep every
`save_every`-th state ($x_0, x_s, \dots, x_N$; `save_every` must divide `n_steps`). Parameters are pytrees,
so new values never recompile; the step count and the field are static.

Energy diagnostics: the oscillator energy (1.16), the discrete energy $E_d$ that (1.23) conserves exactly,
the circle's energy, the angular momentum $\ell$ that explicit Euler on (1.39) inflates, the polar scheme's
energy, and the rolling mean of Fig 1.6b.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from hosejax.integrate.variational import _blocked_scan, _check_steps
from hosejax.models.vi import circle, oscillator

__all__ = [
    "POLAR_OK",
    "POLAR_UNDEFINED",
    "POLAR_FOLDED",
    "POLAR_STATUS_NAMES",
    "FOLD_TOL",
    "euler_start",
    "oscillator_vi",
    "explicit_euler",
    "rk4",
    "circle_field",
    "PolarTrajectory",
    "polar_vi",
    "oscillator_energy",
    "discrete_energy",
    "circle_energy",
    "angular_momentum",
    "polar_energy",
    "rolling_mean",
]

POLAR_OK, POLAR_UNDEFINED, POLAR_FOLDED = 0, 1, 2
POLAR_STATUS_NAMES = {POLAR_OK: "ok", POLAR_UNDEFINED: "undefined", POLAR_FOLDED: "folded"}
#: an arcsin argument with |a| >= 1 - FOLD_TOL is a step of |Δθ| = π/2 (to rounding): flagged folded
FOLD_TOL = 1e-12


def _stack_start(first, ys, save_every):
    """Prepend the states the caller already has (first = [x_0] or [x_0, x_1]) to the kept ones."""
    head = first if save_every == 1 else first[:1]
    parts = [jnp.stack(head)] + ([] if ys is None else [ys])
    return jnp.concatenate(parts, axis=0)


def euler_start(x0, v0, h):
    r"""The thesis's start for two-step schemes: $x_1 = x_0 + h v_0$ ($x_0 = 0$, $v_0 = 1$, $h = 0.5$
    gives $x_1 = 0.5$)."""
    return x0 + h * v0


@functools.partial(jax.jit, static_argnames=("n_steps", "save_every"))
def oscillator_vi(x0, x1, h, n_steps: int, p: oscillator.OscillatorParams, *, save_every: int = 1):
    r"""The variational scheme (1.23) $x_{i+1} = (2 - kh^2/m)x_i - x_{i-1}$ from $x_0, x_1$.

    Returns $x_0, x_s, \dots, x_N$ (shape (N/s + 1,), $N$ = `n_steps` steps counting $x_0 \to x_1$).
    Stable iff $0 < \omega h < 2$; then $x_n = A\cos(n\vartheta) + B\sin(n\vartheta)$ with
    $\vartheta = 2\arcsin(\omega h/2)$.
    """
    _check_steps(n_steps, save_every)
    x0 = jnp.asarray(x0, jnp.float64)
    x1 = jnp.asarray(x1, jnp.float64)
    c = 2.0 - p.k * h**2 / p.m  # (1.23)

    def step(carry):
        x_prev, x_cur = carry
        x_next = c * x_cur - x_prev
        return (x_cur, x_next), (x_next, ())

    _, ys, _ = _blocked_scan(step, (x0, x1), n_steps - 1, save_every, 1)
    return _stack_start([x0, x1], ys, save_every)


def _one_step_scheme(update, y0, n_steps, save_every):
    y0 = jnp.asarray(y0, jnp.float64)

    def step(y):
        y = update(y)
        return y, (y, ())

    _, ys, _ = _blocked_scan(step, y0, n_steps, save_every)
    return jnp.concatenate([y0[None], ys], axis=0)


@functools.partial(jax.jit, static_argnames=("field", "n_steps", "save_every"))
def explicit_euler(field: Callable, y0, h, n_steps: int, args=None, *, save_every: int = 1):
    r"""Explicit (forward) Euler $Y^{n+1} = Y^n + hF(Y^n)$ (1.40) for `field(Y, args)`.

    With `oscillator.field` and $Y = (x, v)$ this is (1.20). Returns (N/s + 1, d).
    """
    _check_steps(n_steps, save_every)
    return _one_step_scheme(lambda y: y + h * field(y, args), y0, n_steps, save_every)


@functools.partial(jax.jit, static_argnames=("field", "n_steps", "save_every"))
def rk4(field: Callable, y0, h, n_steps: int, args=None, *, save_every: int = 1):
    r"""The classical 4th-order Runge-Kutta method (1.41)-(1.45) for `field(Y, args)`:
    $Y^{n+1} = Y^n + \tfrac h6(k_1 + 2k_2 + 2k_3 + k_4)$, $k_1 = F(Y^n)$, $k_2 = F(Y^n + \tfrac h2k_1)$,
    $k_3 = F(Y^n + \tfrac h2k_2)$, $k_4 = F(Y^n + hk_3)$. Returns (N/s + 1, d)."""
    _check_steps(n_steps, save_every)

    def update(y):
        k1 = field(y, args)  # (1.42)
        k2 = field(y + 0.5 * h * k1, args)  # (1.43)
        k3 = field(y + 0.5 * h * k2, args)  # (1.44)
        k4 = field(y + h * k3, args)  # (1.45)
        return y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)  # (1.41)

    return _one_step_scheme(update, y0, n_steps, save_every)


def circle_field(Y, args=None):
    r"""$F(Y) = (Y_3, Y_4, -Y_1(Y_3^2 + Y_4^2), -Y_2(Y_3^2 + Y_4^2))$, (1.39) as printed (the potential
    centred at the origin, $L = 0$; there $m$ and $k$ cancel). `args` is ignored."""
    v2 = Y[..., 2] ** 2 + Y[..., 3] ** 2
    return jnp.stack([Y[..., 2], Y[..., 3], -Y[..., 0] * v2, -Y[..., 1] * v2], axis=-1)


class PolarTrajectory(NamedTuple):
    r"""The polar scheme's angles and per-step status.

    - `theta`: $\theta_0, \theta_s, \dots, \theta_N$ (N/s + 1,); NaN from the first undefined step on;
    - `status`: (N/s,) int8, the worst over the s steps ending at each kept angle: 0 ok; 1 undefined
      (the arcsin argument left $[-1, 1]$, or an earlier step was undefined); 2 folded (the step reached
      $|\Delta\theta| = \pi/2$, i.e. $|\text{argument}| \ge 1 - $ `FOLD_TOL`, or the previous step had
      $\cos(\theta_i - \theta_{i-1}) < 0$: a step beyond $\pi/2$, which the arcsin can only return
      folded back into $[-\pi/2, \pi/2]$). The given step $\theta_0 \to \theta_1$ is 0 (1 if not finite).
    """

    theta: jax.Array
    status: jax.Array


@functools.partial(jax.jit, static_argnames=("n_steps", "save_every", "force"))
def polar_vi(
    theta0,
    theta1,
    h,
    n_steps: int,
    p: circle.CircleParams,
    *,
    save_every: int = 1,
    force: Callable = circle.polar_force,
) -> PolarTrajectory:
    r"""The polar variational scheme (1.71) $\theta_{i+1} = \theta_i + \arcsin\big(\sin(\theta_i -
    \theta_{i-1}) - \tfrac{h^2}{m}\,\partial U/\partial\theta(\theta_i)\big)$ from $\theta_0, \theta_1$.

    With the default `force(theta, p)` $= kL\sin\theta$ this is (1.72); for $L = 0$ it is (1.73),
    $\theta_{i+1} = 2\theta_i - \theta_{i-1}$ (while $|\theta_1 - \theta_0| < \pi/2$). Returns a
    `PolarTrajectory` with per-step status (see there); $N$ = `n_steps` counts $\theta_0 \to \theta_1$.
    """
    _check_steps(n_steps, save_every)
    t0 = jnp.asarray(theta0, jnp.float64)
    t1 = jnp.asarray(theta1, jnp.float64)
    scale = h**2 / p.m

    def step(carry):
        t_prev, t_cur = carry
        d = t_cur - t_prev
        arg = jnp.sin(d) - scale * force(t_cur, p)  # (1.71)/(1.72)
        undefined = ~(jnp.abs(arg) <= 1.0)  # also NaN
        folded = (jnp.abs(arg) >= 1.0 - FOLD_TOL) | (jnp.cos(d) < 0.0)
        status = jnp.where(undefined, POLAR_UNDEFINED, jnp.where(folded, POLAR_FOLDED, POLAR_OK))
        t_next = jnp.where(undefined, jnp.nan, t_cur + jnp.arcsin(jnp.clip(arg, -1.0, 1.0)))
        return (t_cur, t_next), (t_next, status.astype(jnp.int8))

    ok = jnp.isfinite(t0) & jnp.isfinite(t1)
    status1 = jnp.where(ok, POLAR_OK, POLAR_UNDEFINED).astype(jnp.int8)
    _, ys, ds = _blocked_scan(step, (t0, t1), n_steps - 1, save_every, 1, status1)
    theta = _stack_start([t0, t1], ys, save_every)
    parts = ([status1[None]] if save_every == 1 else []) + ([] if ds is None else [ds])
    return PolarTrajectory(theta, jnp.concatenate(parts, axis=0))


# --- energy diagnostics ------------------------------------------------------------------------------


def oscillator_energy(x, v, p: oscillator.OscillatorParams):
    r"""$E = \tfrac12 mv^2 + \tfrac12 kx^2$ (elementwise). Forward Euler (1.20) multiplies it by exactly
    $1 + \omega^2h^2$ per step, RK4 by exactly $1 - (\omega h)^6/72 + (\omega h)^8/576$."""
    return oscillator.energy(x, v, p)


def discrete_energy(x_n, x_n1, h, p: oscillator.OscillatorParams):
    r"""$E_d = \tfrac12 m\big(\tfrac{x_{n+1} - x_n}{h}\big)^2 + \tfrac12 k\,x_n x_{n+1}$, exactly conserved
    by (1.23): it equals $\tfrac{m}{2h^2}(x_n^2 + x_{n+1}^2 - c\,x_nx_{n+1})$, $c = 2 - kh^2/m$, a quadratic
    form invariant under $(x_n, x_{n+1}) \mapsto (x_{n+1}, cx_{n+1} - x_n)$. Use
    `discrete_energy(x[:-1], x[1:], h, p)` on a trajectory kept at every step."""
    return 0.5 * p.m * ((x_n1 - x_n) / h) ** 2 + 0.5 * p.k * x_n * x_n1


def circle_energy(Y, p: circle.CircleParams):
    r"""$E = \tfrac m2(Y_3^2 + Y_4^2) + U(Y_1, Y_2)$, see `hosejax.models.vi.circle.energy`."""
    return circle.energy(Y, p)


def angular_momentum(Y):
    r"""$\ell = Y_1Y_4 - Y_2Y_3$. Explicit Euler (1.40) on (1.39) multiplies it by exactly
    $1 + h^2(Y_3^2 + Y_4^2)$ per step (and $|r|$ grows with it)."""
    return Y[..., 0] * Y[..., 3] - Y[..., 1] * Y[..., 2]


def polar_energy(theta_n, theta_n1, h, p: circle.CircleParams):
    r"""Energy of the polar scheme, $\tfrac m2\big(\tfrac{\theta_{n+1} - \theta_n}{h}\big)^2 + U(\theta_n)$:
    the forward-difference velocity and left-point potential of (1.46) (the thesis does not say which
    velocity its Fig 1.6b uses). It oscillates (by $O(h)$) without drift."""
    return 0.5 * p.m * ((theta_n1 - theta_n) / h) ** 2 + circle.polar_potential(theta_n, p)


@functools.partial(jax.jit, static_argnames=("window",))
def rolling_mean(e, window: int = 100):
    r"""Rolling mean over `window` consecutive samples of a 1-D series (Fig 1.6b uses 100 time steps).

    'valid' mode: the result has length `len(e) - window + 1` and entry $j$ is
    $\tfrac1w\sum_{i=j}^{j+w-1} e_i$ (direct sums, no cumulative-sum cancellation). As a *trailing*
    mean it belongs to sample $j + w - 1$, as a *centred* one to time index $j + (w-1)/2$; the thesis does
    not say which it plotted. Use `jax.vmap` for a batch of series.
    """
    e = jnp.asarray(e, jnp.float64)
    if e.ndim != 1 or not 1 <= window <= e.shape[0]:
        raise ValueError(f"need a 1-D series of length >= window={window}, got shape {e.shape}")
    sums = lax.reduce_window(e, 0.0, lax.add, (window,), (1,), "VALID")
    return sums / window
