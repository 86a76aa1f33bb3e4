r"""Reading a DMD result (`hosejax.koopman.dmd`): continuous-time rates of its eigenvalues (5.26), the
mean mode (§5.5.2), the reconstruction $x_k \approx \sum_j b_j \lambda_j^k \phi_j$, and `warnings_for`,
which says when a result is not to be trusted and what to do about it."""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from hosejax.koopman.dmd import DMDSettings, _powers

__all__ = [
    "KEPT_SPREAD_LIMIT",
    "frequencies",
    "mean_mode",
    "reconstruct",
    "warnings_for",
    "COMPANION_COND_LIMIT",
]

_EPS = float(np.finfo(np.float64).eps)
#: `warnings_for` flags the companion method when cond(K)**2 * eps exceeds this (cond > ~6.7e4):
#: the normal equations (5.22) then lose more than 6 of the 16 digits
COMPANION_COND_LIMIT = 1e-6
#: `warnings_for` flags untruncated svd/exact DMD that keeps singular values below s_1 / this
KEPT_SPREAD_LIMIT = 1e8


def frequencies(eigenvalues, dt) -> dict:
    r"""Continuous-time rates of DMD eigenvalues sampled every `dt` (s), with $\log$ the principal branch.

    - `omega` = $\mathrm{Im}\log\lambda/\Delta t$ (5.26), rad/s, in $(-\pi/\Delta t, \pi/\Delta t]$;
    - `hz` = omega/(2 pi), Hz (PyDMD's `.frequency`); the Nyquist frequency is $1/(2\Delta t)$;
    - `growth` = $\mathrm{Re}\log\lambda/\Delta t = \log|\lambda|/\Delta t$, 1/s (PyDMD's
      `.growth_rate` is $\mathrm{Re}\,\lambda/\Delta t$, a different quantity).

    So $\lambda = e^{(g + i\omega)\Delta t}$. NaN (padding) stays NaN. Works on any shape.
    """
    if isinstance(dt, int | float) and not dt > 0:
        raise ValueError(f"the sampling interval dt must be > 0, got {dt}")
    return _frequencies(jnp.asarray(eigenvalues, jnp.complex128), dt)


@jax.jit
def _frequencies(eigenvalues, dt):
    log = jnp.log(eigenvalues)
    omega = log.imag / dt
    return {"omega": omega, "hz": omega / (2 * jnp.pi), "growth": log.real / dt}


def mean_mode(eigenvalues):
    """Index (along the last axis) of the eigenvalue closest to 1: the time-averaged mean (§5.5.2).

    NaN padding is ignored; for a batch (trials, r) it returns one index per trial.
    """
    return _mean_mode(jnp.asarray(eigenvalues))


@jax.jit
def _mean_mode(lam):
    distance = jnp.where(jnp.isnan(lam), jnp.inf, jnp.abs(lam - 1.0))
    return jnp.argmin(distance, axis=-1)


@functools.partial(jax.jit, static_argnames=("m",))
def _reconstruct(eigenvalues, modes, amplitudes, m: int):
    valid = ~jnp.isnan(eigenvalues)
    lam = jnp.where(valid, eigenvalues, 0.0)
    amp = jnp.where(valid, amplitudes, 0.0)
    phi = jnp.where(valid[None, :], modes, 0.0)
    return phi @ (amp[:, None] * _powers(lam, m))


def reconstruct(result: dict, m: int):
    r"""$x_k = \sum_j b_j \phi_j \lambda_j^k$, $k = 0..m-1$: (n, m) complex, or (trials, n, m) for a batch.

    Uses `amplitudes` and unit `modes` of a `dmd`/`dmd_batch` result (any method), skipping NaN padding.
    `m` may exceed the number of snapshots (prediction).
    """
    lam, modes, amps = result["eigenvalues"], result["modes"], result["amplitudes"]
    if jnp.ndim(lam) == 2:
        return jax.vmap(_reconstruct, in_axes=(0, 0, 0, None))(lam, modes, amps, m)
    return _reconstruct(lam, modes, amps, m)


def warnings_for(
    result: dict,
    dt: float,
    settings: DMDSettings | None = None,
    *,
    labels: Sequence[str] | None = None,
    nyquist_margin: float = 0.05,
    nyquist_share: float = 0.05,
) -> list[str]:
    """Host-side checks of a `dmd` (one trial) or `dmd_batch` result; one message per problem found.

    Each message names the trial (`labels[i]`, default "trial i", or "the snapshots" for one trial),
    the problem and the fix:
    - a mode within `nyquist_margin` (5%) of the Nyquist frequency pi/dt rad/s = 1/(2 dt) Hz, of norm at
      least `nyquist_share` (5%) of the largest mode other than the mean (noise modes fill the band) (aliased
      or undersampled: sample faster);
    - the companion method on an ill-conditioned snapshot matrix: (5.22) squares cond, so when
      cond**2 * eps > 1e-6 (cond > ~6.7e4, `COMPANION_COND_LIMIT`) or the columns are dependent its
      Ritz values are unreliable (use --method svd --rank auto); `settings` must say the method;
    - nearly rank-deficient data for untruncated svd/exact (it keeps singular values below
      s_1/1e8, `KEPT_SPREAD_LIMIT`, and divides by them), or a fixed rank above the numerical rank
      (capped);
    - non-finite eigenvalues (NaN/inf in the data, or a singular solve).
    """
    if not dt > 0:
        raise ValueError(f"the sampling interval dt must be > 0, got {dt}")
    r = {k: np.asarray(v) for k, v in result.items()}
    single = r["eigenvalues"].ndim == 1
    if single:
        r = {k: v[None] for k, v in r.items()}
    trials, rmax = r["eigenvalues"].shape
    if labels is None:
        labels = ["the snapshots"] if single else [f"trial {i}" for i in range(trials)]
    elif len(labels) != trials:
        raise ValueError(f"{len(labels)} labels for {trials} trials")
    method = settings.method if settings is not None else None
    untruncated = settings is not None and (
        settings.rank is None and settings.energy is None and not settings.auto
    )
    nyquist_hz = 1.0 / (2.0 * dt)
    out = []
    for i, name in enumerate(labels):
        rank = int(r["rank"][i])
        nrank = int(r["numerical_rank"][i])
        cond = float(r["cond"][i])
        lam = r["eigenvalues"][i, :rank]
        norms = r["mode_norms"][i, :rank]
        if rank == 0:
            out.append(
                f"{name}: the snapshot matrix is zero (numerical rank 0): DMD found no modes; "
                "check the input data"
            )
            continue
        if not np.all(np.isfinite(lam)):
            bad = int(np.sum(~np.isfinite(lam)))
            fix = (
                "the companion normal equations (5.22) are singular: use --method svd --rank auto"
                if method == "companion"
                else "check the snapshots for NaN/inf"
            )
            out.append(f"{name}: {bad} of {rank} eigenvalues are not finite; {fix}")
        if method == "companion" and (
            not math.isfinite(cond) or cond**2 * _EPS > COMPANION_COND_LIMIT
        ):
            if math.isfinite(cond):
                detail = (
                    f"cond(K) = {cond:.2g}, so the normal equations (5.22) have condition number "
                    f"cond**2 = {cond**2:.2g} and lose ~{min(16, math.log10(cond**2)):.0f} of 16 digits"
                )
            else:
                detail = "its columns are linearly dependent (cond(K) = inf), so (5.22) is singular"
            out.append(
                f"{name}: the snapshot matrix K (numerical rank {nrank} of {rmax} columns) is too "
                f"ill-conditioned for the companion method: {detail}; its Ritz values and modes are "
                "not reliable. Use --method svd --rank auto (SVD-based DMD with the optimal hard "
                "threshold)"
            )
        if method in ("svd", "exact"):
            if settings.rank is not None and nrank < settings.rank:
                out.append(
                    f"{name}: rank {settings.rank} was requested but the snapshot matrix has "
                    f"numerical rank {nrank}: DMD used rank {rank}; ask for --rank {max(nrank, 1)} "
                    "or less (or --rank auto)"
                )
            elif untruncated and rank > 0:
                s = r["singular_values"][i]
                spread = float(s[0] / s[rank - 1]) if s[rank - 1] > 0 else math.inf
                if spread > KEPT_SPREAD_LIMIT:
                    out.append(
                        f"{name}: the snapshot matrix is nearly rank-deficient (numerical rank "
                        f"{nrank} of {rmax} columns): the untruncated DMD kept all {rank} "
                        f"directions above rounding, down to s_{rank}/s_1 = {1 / spread:.1e}, and "
                        "divides by those singular values, so its smallest modes are amplified "
                        "noise; truncate with --rank auto (or --rank N / --energy E)"
                    )
        finite = np.isfinite(lam)
        hz = np.abs(np.angle(lam[finite])) / (2.0 * np.pi * dt)
        # only modes that matter: at least `nyquist_share` of the largest mode other than the mean
        # (noise fills the whole band, Nyquist included, with tiny modes)
        fn = norms[finite]
        others = np.abs(lam[finite] - 1.0) > 1e-6
        scale = np.max(fn[others]) if np.any(others) else np.max(fn, initial=0.0)
        near = (hz >= (1.0 - nyquist_margin) * nyquist_hz) & (fn >= nyquist_share * scale)
        if np.any(near):
            j = int(np.argmax(np.where(near, norms[finite], -np.inf)))
            out.append(
                f"{name}: {int(near.sum())} mode(s) within {nyquist_margin:.0%} of the Nyquist "
                f"frequency {nyquist_hz:.4g} Hz (pi/dt = {np.pi / dt:.4g} rad/s for dt = {dt:g} s), "
                f"the largest at {hz[j]:.4g} Hz (|lambda| = {abs(lam[finite][j]):.3g}, mode norm "
                f"{norms[finite][j]:.3g}): it may be aliased from a faster motion; sample faster "
                "(smaller dt) to resolve it"
            )
    return out
