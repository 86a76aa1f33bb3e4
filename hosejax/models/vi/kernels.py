"""Sweep kernels for the §1 models (`model: oscillator`, `model: circle`): every scheme of the config from
one initial condition, per parameter point, batched with `vmap` like the tube kernels.

Per scheme and kept step the kernel returns the position (x, and y for the circle), the velocity (the
state's for one-step schemes, the forward difference $(q_{n+1} - q_n)/h$ for two-step ones, so NaN at the
last step), the total energy from them, the constraint $x^2 + y^2 - 1$ (circle) and one status per scheme.

Status codes (`vi_status`): 0 ok; 1 a step failed (the general stepper's Newton iteration did not
converge, or the polar scheme's arcsin argument left [-1, 1]); 2 the state became non-finite (a blow-up,
e.g. explicit Euler on the circle); 3 the polar scheme folded a step (|Δθ| reached π/2).

Schemes (names as in configs):

| model      | scheme        | what                                                                  |
|------------|---------------|-----------------------------------------------------------------------|
| oscillator | `variational` | (1.23), from x_1 = x_0 + h v_0                                        |
| oscillator | `euler`       | forward Euler (1.20)                                                  |
| oscillator | `rk4`         | RK4 (1.41)-(1.45) on (1.18)-(1.19)                                    |
| oscillator | `del`         | the general DEL stepper on the thesis's L_d (1.21) (same start)       |
| both       | `midpoint`, `trapezoid` | the general stepper on the midpoint / trapezoid rule of L    |
| circle     | `polar`       | the polar scheme (1.71)-(1.72), from θ_1 = θ_0 + h ω_0               |
| circle     | `euler`, `rk4`| explicit Euler (1.40) and RK4 (1.41) on the field (1.39) (any L)      |
| circle     | `del`         | the general stepper on (1.46) with the constraint (1.47) (same start) |

The oscillator's midpoint and trapezoid rules start from the discrete Legendre transform of v_0
(second order); the circle's general-stepper schemes all start from θ_1 like the polar scheme.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from hosejax.integrate import rules
from hosejax.integrate import variational as vi
from hosejax.models.vi import circle, discrete, oscillator
from hosejax.models.vi import schemes as sch
from hosejax.spec import SweepConfig

OK, FAILED_STEP, NON_FINITE, FOLDED = 0, 1, 2, 3
STATUS_NAMES = {OK: "ok", FAILED_STEP: "failed step", NON_FINITE: "blew up", FOLDED: "folded step"}


def variables(cfg: SweepConfig):
    from hosejax.model import Variable

    f8, i1 = np.dtype("f8"), np.dtype("i1")
    out = [
        Variable(
            "vi_x",
            ("scheme", "step"),
            f8,
            "position x",
            "m",
            comment="position x at the kept steps",
        )
    ]
    if cfg.model == "circle":
        out.append(
            Variable(
                "vi_y",
                ("scheme", "step"),
                f8,
                "position y",
                "m",
                comment="position y at the kept steps",
            )
        )
    out.append(
        Variable(
            "vi_vx",
            ("scheme", "step"),
            f8,
            "velocity dx/dt",
            "m/s",
            comment="velocity dx/dt (one-step schemes: the state; two-step: forward difference)",
        )
    )
    if cfg.model == "circle":
        out.append(
            Variable(
                "vi_vy",
                ("scheme", "step"),
                f8,
                "velocity dy/dt",
                "m/s",
                comment="velocity dy/dt (as vi_vx)",
            )
        )
        out.append(
            Variable(
                "vi_constraint",
                ("scheme", "step"),
                f8,
                "constraint residual",
                "m^2",
                comment="x^2 + y^2 - 1 (1.47)",
            )
        )
    out.append(
        Variable(
            "vi_energy",
            ("scheme", "step"),
            f8,
            "total energy",
            "J",
            comment="total energy m|v|^2/2 + U",
        )
    )
    out.append(
        Variable(
            "vi_status",
            ("scheme",),
            i1,
            "integration status",
            flags=(
                (OK, "ok"),
                (FAILED_STEP, "failed_step"),
                (NON_FINITE, "blew_up"),
                (FOLDED, "folded_step"),
            ),
            comment="0 ok, 1 failed step, 2 blew up (non-finite), 3 folded step (polar scheme)",
        )
    )
    return tuple(out)


def _status_from_state(*arrays):
    finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(a)) for a in arrays]))
    return jnp.where(finite, OK, NON_FINITE).astype(jnp.int8)


def _forward_velocity(q, h):
    v = (q[1:] - q[:-1]) / h
    return jnp.concatenate([v, jnp.full((1,) + q.shape[1:], jnp.nan)])


def _general_status(traj):
    worst = jnp.max(traj.status)
    return jnp.where(worst == 0, OK, jnp.where(worst == 1, FAILED_STEP, NON_FINITE)).astype(
        jnp.int8
    )


def _oscillator(scheme: str, p, spec):
    h, n = spec.h, spec.steps
    x0, v0 = jnp.float64(spec.x0), jnp.float64(spec.v0)
    if scheme == "variational":
        x = sch.oscillator_vi(x0, sch.euler_start(x0, v0, h), h, n, p)
        v, status = _forward_velocity(x, h), _status_from_state(x)
    elif scheme in ("euler", "rk4"):
        step = sch.explicit_euler if scheme == "euler" else sch.rk4
        y = step(oscillator.field, jnp.stack([x0, v0]), h, n, p)
        x, v, status = y[:, 0], y[:, 1], _status_from_state(y)
    else:
        if scheme == "del":
            L_d, start = discrete.thesis_oscillator(p), "euler"
        else:
            rule = rules.midpoint if scheme == "midpoint" else rules.trapezoid
            L_d, start = rule(oscillator.lagrangian), "legendre"
        traj = vi.integrate(
            L_d,
            x0,
            v0,
            h,
            n,
            p,
            start=start,
            lagrangian=oscillator.lagrangian,
            tol=spec.tol,
            max_iterations=spec.max_iterations,
        )
        x = traj.q
        v = _forward_velocity(x, h)
        status = jnp.maximum(_general_status(traj), _status_from_state(x))
    energy = oscillator.energy(x, v, p)
    return {"vi_x": x, "vi_vx": v, "vi_energy": energy, "vi_status": status}


def _circle(scheme: str, p, spec):
    h, n = spec.h, spec.steps
    th0 = jnp.float64(spec.theta0)
    w0 = jnp.float64(spec.omega0)
    th1 = th0 + h * w0  # the thesis's start for the two-step schemes
    if scheme == "polar":
        traj = sch.polar_vi(th0, th1, h, n, p)
        q = circle.polar_to_xy(traj.theta)
        worst = jnp.max(traj.status)
        status = jnp.where(
            worst == sch.POLAR_UNDEFINED,
            FAILED_STEP,
            jnp.where(worst == sch.POLAR_FOLDED, FOLDED, OK),
        ).astype(jnp.int8)
        v = _forward_velocity(q, h)
    elif scheme in ("euler", "rk4"):
        step = sch.explicit_euler if scheme == "euler" else sch.rk4
        Y0 = jnp.stack([jnp.cos(th0), jnp.sin(th0), -w0 * jnp.sin(th0), w0 * jnp.cos(th0)])
        Y = step(circle.field, Y0, h, n, p)
        q, v, status = Y[:, :2], Y[:, 2:], _status_from_state(Y)
    else:
        if scheme == "del":
            L_d = discrete.thesis_circle(p)
        else:
            rule = rules.midpoint if scheme == "midpoint" else rules.trapezoid
            L_d = rule(circle.lagrangian)
        traj = vi.integrate_pair(
            L_d,
            circle.polar_to_xy(th0),
            circle.polar_to_xy(th1),
            h,
            n,
            p,
            constraint=circle.constraint,
            tol=spec.tol,
            max_iterations=spec.max_iterations,
        )
        q = traj.q
        v = _forward_velocity(q, h)
        status = jnp.maximum(_general_status(traj), _status_from_state(q))
    energy = 0.5 * p.m * jnp.sum(v**2, axis=-1) + circle.potential(q, p)
    return {
        "vi_x": q[:, 0],
        "vi_y": q[:, 1],
        "vi_vx": v[:, 0],
        "vi_vy": v[:, 1],
        "vi_constraint": q[:, 0] ** 2 + q[:, 1] ** 2 - 1.0,
        "vi_energy": energy,
        "vi_status": status,
    }


def make_kernel(cfg: SweepConfig):
    """`kernel(points (B, n_axes), fixed) -> {name: (B, scheme, step) or (B, scheme)}`."""
    from hosejax.models.shared import with_values as _with_values

    names = cfg.axis_names
    spec = cfg.integrate
    run = _oscillator if cfg.model == "oscillator" else _circle
    every = spec.save_every

    def one(values, fixed):
        p = _with_values(fixed, names, values)
        per_scheme = [run(s, p, spec) for s in spec.schemes]
        out = {}
        for key in per_scheme[0]:
            stacked = jnp.stack([r[key] for r in per_scheme])
            out[key] = stacked if key == "vi_status" else stacked[:, ::every]
        return out

    return jax.vmap(one, in_axes=(0, None))


def per_task(cfg: SweepConfig) -> int:
    """Parameter points per kernel call: bounded so a chunk holds at most ~2^24 saved values."""
    spec = cfg.integrate
    work = len(spec.schemes) * (spec.steps + 1) * 8
    return int(max(1, min(cfg.size, cfg.chunk, (1 << 24) // work)))
