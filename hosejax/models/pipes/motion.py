"""The articulated pipe in motion, as cameras would film it: the nonlinear equations integrated past
the flutter boundary and turned into centrelines in image coordinates (`hosejax synth --pipe` renders
them with `hosejax.camera.synth`)."""

from __future__ import annotations

import logging

import numpy as np

from hosejax.errors import UserError
from hosejax.models.pipes import articulated as ar

__all__ = ["MotionError", "flapping_pipe"]

LOGGER = logging.getLogger(__name__)


class MotionError(UserError, ValueError):
    """A motion that cannot be filmed as asked (a failed solve, a pipe folding back on itself)."""


def flapping_pipe(
    model,
    par,
    n_frames: int = 120,
    dt: float = 0.025,
    settle: float = 200.0,
    length_px: int = 400,
    plane_deg: float = 30.0,
    amplitude0: float = 1e-3,
    rtol: float = 1e-9,
    *,
    height: int | None = None,
) -> dict:
    r"""True centrelines of the articulated pipe (`hosejax.models.pipes.articulated`) flapping past its
    flutter boundary, as the cameras would see them: the format of `rigid_rotation`.

    The full nonlinear equations are integrated from near the straight state (every joint at
    `amplitude0`) for `settle` time units (τ) and then filmed: `n_frames` frames `dt` apart. The pipe
    hangs from row 0 (its clamp) down the image, L = `length_px` − 1 pixels long; it moves in a vertical
    plane at `plane_deg` to the right camera's image plane, so that x = Y cos φ and y = Y sin φ with
    Y(X) the lateral position of the pipe at depth X (interpolated along the pipe; rows below its free
    end are NaN). Also returned: `omega`, the pipe's own frequency over the filmed window, from the
    upward zero crossings of its free end (2π(n − 1)/(t_n − t_1)), `tip` (F,) Y_L and `u`, `beta`,
    `gamma`.
    """
    import diffrax
    import jax.numpy as jnp

    length_px = int(length_px)
    if length_px < 2:
        raise MotionError(f"length_px must be at least 2 rows, got {length_px}")
    if n_frames < 3 or not dt > 0 or settle < 0:
        raise MotionError("need n_frames >= 3, dt > 0 and settle >= 0")
    H = int(round(1.1 * length_px)) if height is None else int(height)
    fine = 8  # samples per frame interval, for the zero crossings
    t = settle + dt * np.arange(int(n_frames), dtype=np.float64)
    ts = settle + (dt / fine) * np.arange(fine * (int(n_frames) - 1) + 1)
    y0 = jnp.concatenate([jnp.full(model.dof, amplitude0), jnp.zeros(model.dof)])
    LOGGER.info(
        "integrating the nonlinear motion at u = %g to t = %g (%g to settle, then %d frames)",
        float(par.u),
        float(ts[-1]),
        settle,
        int(n_frames),
    )
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(lambda _t, y, a: ar.vector_field(model, _t, y, a)),
        diffrax.Tsit5(),
        0.0,
        float(ts[-1]),
        1e-3,
        y0,
        args=par,
        saveat=diffrax.SaveAt(ts=jnp.asarray(ts)),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=rtol * 1e-2),
        max_steps=8_000_000,
        throw=False,
    )
    if sol.result != diffrax.RESULTS.successful:
        raise MotionError("the pipe's nonlinear solve failed; lower u or settle")
    q = np.asarray(sol.ys)[:, : model.dof]
    tip_fine = np.array([ar.shape(model, qk)[-1, 1] for qk in q])
    up = np.flatnonzero((tip_fine[:-1] < 0) & (tip_fine[1:] >= 0))
    tc = ts[up] - tip_fine[up] * (ts[up + 1] - ts[up]) / (tip_fine[up + 1] - tip_fine[up])
    omega = 2 * np.pi * (len(tc) - 1) / (tc[-1] - tc[0]) if len(tc) >= 3 else np.nan
    scale = length_px - 1.0  # pixels per L
    z = np.arange(H, dtype=np.float64)
    frames = q[::fine]
    lateral = np.full((len(frames), H), np.nan)
    for k, qk in enumerate(frames):
        pts = ar.shape(model, qk, points_per_tube=32) * scale
        X, Y = pts[:, 0], pts[:, 1]
        if np.any(np.diff(X) <= 0):
            raise MotionError(
                "the pipe folds back on itself in a frame (|angle| > 90 degrees): one row would "
                "cut it twice; lower u"
            )
        rows = z <= X[-1]
        lateral[k, rows] = np.interp(z[rows], X, Y)
    phi = np.deg2rad(plane_deg)
    return {
        "x": lateral * np.cos(phi),
        "y": lateral * np.sin(phi),
        "z": z,
        "t": t,
        "tube_rows": z <= scale,
        "omega": float(omega),
        "nodes": 0,
        "amplitude": float(np.nanmax(np.abs(lateral))),
        "length_px": length_px,
        "dt": float(dt),
        "tip": tip_fine[::fine] * scale,
        "u": float(par.u),
        "beta": float(par.beta),
        "gamma": float(par.gamma),
    }
