r"""A DMD result and how to read it: `DMDResult`, the typed result of `hosejax.koopman.dmd` (a pytree,
readable by the old dict keys too), continuous-time rates of its eigenvalues (5.26), the mean mode
(§5.5.2), the reconstruction $x_k \approx \sum_j b_j \lambda_j^k \phi_j$, and `warnings_for`, which says
when a result is not to be trusted and what to do about it."""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Iterator, Mapping, Sequence
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import numpy as np

if TYPE_CHECKING:
    from hosejax.koopman.dmd import DMDSettings

__all__ = [
    "DMDResult",
    "KEPT_SPREAD_LIMIT",
    "frequencies",
    "mean_mode",
    "reconstruct",
    "warnings_for",
    "warnings_by_trial",
    "leading_modes",
    "is_pair",
    "persistent",
    "PERSISTENCE_FACTOR",
    "NORM_SHARE",
    "COMPANION_COND_LIMIT",
]

_EPS = float(np.finfo(np.float64).eps)
#: `warnings_for` flags the companion method when cond(K)**2 * eps exceeds this (cond > ~6.7e4):
#: the normal equations (5.22) then lose more than 6 of the 16 digits
COMPANION_COND_LIMIT = 1e-6
#: `warnings_for` flags untruncated svd/exact DMD that keeps singular values below s_1 / this
KEPT_SPREAD_LIMIT = 1e8


#: the keys of the dict `dmd` returned before `DMDResult`, and the field each one reads
LEGACY_KEYS = {
    "eigenvalues": "eigs",
    "modes": "modes",
    "amplitudes": "amplitudes",
    "mode_norms": "mode_norm",
    "rank": "rank",
    "numerical_rank": "numerical_rank",
    "cond": "cond",
    "singular_values": "singular_values",
}


@functools.partial(
    jax.tree_util.register_dataclass,
    data_fields=[
        "eigs",
        "modes",
        "amplitudes",
        "mode_norm",
        "rank",
        "numerical_rank",
        "cond",
        "singular_values",
        "dt",
        "frequency",
        "omega",
        "growth_rate",
    ],
    meta_fields=[],
)
@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class DMDResult(Mapping):
    r"""The result of `dmd` (one trial) or `dmd_batch` / `dmd_sharded` (a leading trials axis on every
    field). Field names follow PyDMD's `DMD` where it has one (`eigs`, `modes`, `amplitudes`,
    `frequency`; see the note on `growth_rate`).

    The per-mode fields have the fixed length $r_{\max} = m-1$ along the mode axis (so that trials of
    one shape vmap together; `dmd_batch(..., mode_columns="rank")`: the largest `rank` of the batch
    instead), NaN beyond `rank`, modes sorted by descending `mode_norm`. A mode and its amplitude
    are each fixed up to a common phase (as eigenvectors are): `amplitudes[j] * modes[:, j]` is
    unique:

    - `eigs` (r_max,) complex128: the discrete-time eigenvalues $\lambda_j$ (Ritz values for
      companion), so that $x_k \approx \sum_j b_j \lambda_j^k \phi_j$;
    - `modes` (n, r_max) complex128: the unit-norm modes $\phi_j$ (columns);
    - `amplitudes` (r_max,) complex128: $b_j$, the scale of mode $j$ in $x_0$;
    - `mode_norm` (r_max,) float64: $|b_j|$ ($\lVert v_j\rVert$ for companion);
    - `rank` () int32: the number of eigenvalues kept;
    - `numerical_rank` () int32: the singular values of $X$ above $s_1 \max(n, m-1)\varepsilon$;
    - `cond` () float64: $s_1/s_{m-1}$ of $X$ (inf for linearly dependent columns);
    - `singular_values` (r_max,) float64: those of $X$, descending;
    - `dt` () float64: the sampling interval $\Delta t$ the rates below use (s). The kernels do not
      know it from the snapshots: it is their optional `dt` argument, **default 1** (then the rates
      are per sample: rad/sample, cycles/sample); a `dt` that is not > 0 gives NaN rates;
    - `omega` (r_max,) complex128: the continuous-time eigenvalues
      $\omega_j = \log\lambda_j / \Delta t$ (principal branch), so $\lambda_j = e^{\omega_j\Delta t}$
      and $x(t) \approx \sum_j b_j e^{\omega_j t}\phi_j$; $\mathrm{Im}\,\omega_j = \arg\lambda_j/\Delta t$
      is the angular frequency (5.26) in rad/s, in $(-\pi/\Delta t, \pi/\Delta t]$;
    - `frequency` (r_max,) float64: $\mathrm{Im}\,\omega_j/(2\pi) = \arg\lambda_j/(2\pi\Delta t)$
      in Hz, signed (PyDMD's `frequency`); the Nyquist frequency is $1/(2\Delta t)$;
    - `growth_rate` (r_max,) float64: $\mathrm{Re}\,\omega_j = \log|\lambda_j|/\Delta t$ in 1/s
      (> 0 grows, < 0 decays). PyDMD's `growth_rate` is $\mathrm{Re}\,\lambda_j/\Delta t$, which is
      not a rate; this one is the exponent of $e^{\omega t}$.

    `frequencies(result.eigs, dt)` gives the real rates (`omega` there is $\mathrm{Im}\,\omega$).

    A `DMDResult` is a pytree (`jax.jit`, `jax.vmap`, `jax.tree.map` work on it; its leaves are the
    fields above). It is also a read-only `Mapping` with the keys of the dict earlier versions returned,
    `LEGACY_KEYS` (`eigenvalues`, `modes`, `amplitudes`, `mode_norms`, `rank`, `numerical_rank`,
    `cond`, `singular_values`): `result["eigenvalues"]` is `result.eigs`, and `dict(result)`,
    `result.keys()` and `result.items()` give that old dict.
    """

    eigs: jax.Array
    modes: jax.Array
    amplitudes: jax.Array
    mode_norm: jax.Array
    rank: jax.Array
    numerical_rank: jax.Array
    cond: jax.Array
    singular_values: jax.Array
    dt: jax.Array
    frequency: jax.Array
    omega: jax.Array
    growth_rate: jax.Array

    def __getitem__(self, key: str):
        try:
            return getattr(self, LEGACY_KEYS[key])
        except (KeyError, TypeError):
            raise KeyError(key) from None

    def __iter__(self) -> Iterator[str]:
        return iter(LEGACY_KEYS)

    def __len__(self) -> int:
        return len(LEGACY_KEYS)

    # identity, not Mapping's element-wise dict comparison (ambiguous for arrays)
    __eq__ = object.__eq__
    __hash__ = object.__hash__

    def __repr__(self) -> str:
        def show(v):
            shape = getattr(v, "shape", ())
            dtype = getattr(v, "dtype", type(v).__name__)
            return f"{dtype}{list(shape)}"

        fields = ", ".join(
            f"{f.name}={show(getattr(self, f.name))}" for f in dataclasses.fields(self)
        )
        return f"DMDResult({fields})"

    @classmethod
    def from_eigs(cls, dt, **fields) -> DMDResult:
        """Build from the legacy fields and `dt`: the rates follow from `eigs` (traceable)."""
        dt = jnp.asarray(dt, jnp.float64)
        dt = jnp.where(dt > 0, dt, jnp.nan)
        omega = jnp.log(fields["eigs"].astype(jnp.complex128)) / dt
        return cls(
            **fields,
            dt=dt,
            frequency=omega.imag / (2 * jnp.pi),
            omega=omega,
            growth_rate=omega.real,
        )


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
    from hosejax.koopman.dmd import _powers

    valid = ~jnp.isnan(eigenvalues)
    lam = jnp.where(valid, eigenvalues, 0.0)
    amp = jnp.where(valid, amplitudes, 0.0)
    phi = jnp.where(valid[None, :], modes, 0.0)
    return phi @ (amp[:, None] * _powers(lam, m))


def reconstruct(result: DMDResult | Mapping, m: int):
    r"""$x_k = \sum_j b_j \phi_j \lambda_j^k$, $k = 0..m-1$: (n, m) complex, or (trials, n, m) for a batch.

    Uses `amplitudes` and unit `modes` of a `dmd`/`dmd_batch` result (any method), skipping NaN padding.
    `m` may exceed the number of snapshots (prediction).
    """
    lam, modes, amps = result["eigenvalues"], result["modes"], result["amplitudes"]
    if jnp.ndim(lam) == 2:
        return jax.vmap(_reconstruct, in_axes=(0, 0, 0, None))(lam, modes, amps, m)
    return _reconstruct(lam, modes, amps, m)


def warnings_for(
    result: DMDResult | Mapping,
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
    return [
        w
        for ws in warnings_by_trial(
            result, dt, settings, labels, nyquist_margin=nyquist_margin, nyquist_share=nyquist_share
        )
        for w in ws
    ]


def warnings_by_trial(
    result: DMDResult | Mapping,
    dt: float,
    settings: DMDSettings | None = None,
    labels: Sequence[str] | None = None,
    *,
    nyquist_margin: float = 0.05,
    nyquist_share: float = 0.05,
) -> list[list[str]]:
    """`warnings_for`, one list per trial (one list for a single trial). The tests are made on all
    trials at once (numpy); the messages are written for the trials where one fires."""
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
    flagged = _may_warn(r, dt, settings, method, untruncated, nyquist_margin, nyquist_share)
    out = [[] for _ in range(trials)]
    for i in np.flatnonzero(flagged):
        name = labels[i]
        out[i] = _trial_warnings(
            r,
            int(i),
            name,
            dt,
            settings,
            method,
            untruncated,
            nyquist_hz,
            rmax,
            nyquist_margin,
            nyquist_share,
        )
    return out


def _may_warn(r, dt, settings, method, untruncated, nyquist_margin, nyquist_share) -> np.ndarray:
    """(trials,) bool: the trials for which a check of `_trial_warnings` may fire (all at once)."""
    lam, norms = r["eigenvalues"], r["mode_norms"]
    rank, nrank, cond = r["rank"].astype(int), r["numerical_rank"].astype(int), r["cond"]
    kept = np.arange(lam.shape[1])[None, :] < rank[:, None]
    finite = np.isfinite(lam) & kept
    flag = (rank == 0) | np.any(kept & ~np.isfinite(lam), axis=1)
    if method == "companion":
        with np.errstate(over="ignore", invalid="ignore"):
            flag |= ~np.isfinite(cond) | (cond**2 * _EPS > COMPANION_COND_LIMIT)
    if method in ("svd", "exact"):
        if settings.rank is not None:
            flag |= nrank < settings.rank
        elif untruncated:
            s = r["singular_values"]
            last = np.take_along_axis(s, np.maximum(rank - 1, 0)[:, None], axis=1)[:, 0]
            with np.errstate(divide="ignore", invalid="ignore"):
                flag |= (rank > 0) & ~(s[:, 0] <= KEPT_SPREAD_LIMIT * last)
    nyquist_hz = 1.0 / (2.0 * dt)
    safe = np.where(finite, lam, 0.0)
    hz = np.abs(np.angle(safe)) / (2.0 * np.pi * dt)
    fn = np.where(finite, norms, -np.inf)
    others = finite & (np.abs(safe - 1.0) > 1e-6)
    scale = np.where(
        np.any(others, axis=1),
        np.max(np.where(others, fn, -np.inf), axis=1),
        np.maximum(np.max(fn, axis=1, initial=-np.inf), 0.0),
    )
    near = (
        finite
        & (hz >= (1.0 - nyquist_margin) * nyquist_hz)
        & (fn >= nyquist_share * scale[:, None])
    )
    return flag | np.any(near, axis=1)


def _trial_warnings(
    r, i, name, dt, settings, method, untruncated, nyquist_hz, rmax, nyquist_margin, nyquist_share
) -> list[str]:
    out = []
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
        return out
    if not np.all(np.isfinite(lam)):
        bad = int(np.sum(~np.isfinite(lam)))
        fix = (
            "the companion normal equations (5.22) are singular: use --method svd --rank auto"
            if method == "companion"
            else "check the snapshots for NaN/inf"
        )
        out.append(f"{name}: {bad} of {rank} eigenvalues are not finite; {fix}")
    if method == "companion" and (not math.isfinite(cond) or cond**2 * _EPS > COMPANION_COND_LIMIT):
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


#: `leading_modes`: a leading mode's amplitude $|b_j||\lambda_j|^k$ changes by at most this factor over
#: the record, $k = 0..m-1$ (neither decays nor grows by more)
PERSISTENCE_FACTOR = 2.0
#: `leading_modes`: a leading mode's norm is at least this share of the largest mode other than the mean
NORM_SHARE = 0.02


def is_pair(lam) -> bool:
    """Whether the eigenvalue `lam` of a real snapshot matrix stands for a conjugate pair (Im != 0)
    rather than a real eigenvalue, which is a mode of its own."""
    lam = complex(lam)
    return abs(lam.imag) > 1e-10 * max(1.0, abs(lam))


def persistent(eig, frames: int, factor: float = PERSISTENCE_FACTOR) -> np.ndarray:
    r"""Where $|\lambda|^{m-1}$, the change of a mode's amplitude over a record of `frames` = m
    snapshots, lies within [1/`factor`, `factor`] (NaN: False)."""
    lam = np.abs(np.asarray(eig, np.complex128))
    with np.errstate(divide="ignore", invalid="ignore"):
        change = np.abs(np.log(lam)) * max(int(frames) - 1, 1)
    return np.isfinite(change) & (change <= np.log(factor))


def leading_modes(
    eig: np.ndarray,
    norms: np.ndarray,
    mean: int,
    k: int = 4,
    *,
    frames: int | None = None,
    persistence: float = PERSISTENCE_FACTOR,
    share: float = NORM_SHARE,
) -> list[int]:
    r"""The leading dynamical modes: at most `k`, by descending norm, the ones that pass both tests
    below (the command's summary and the figures mark the same ones). Fewer than `k`, or none, when
    fewer pass.

    A mode j (the mean mode `mean` and the second of each conjugate pair left out; a real eigenvalue is
    a mode of its own) is leading when

    1. it persists: its amplitude $|b_j||\lambda_j|^k$ changes by at most a factor `persistence`
       (default 2) over the record of m = `frames` snapshots, $|\ln|\lambda_j||\,(m-1) \le \ln 2$,
       i.e. $|\lambda_j|$ within $2^{\mp 1/(m-1)}$ of 1 (0.990-1.010 for the thesis's 69 frames).
       Noise modes decay within the record (the synthetic experiment's, with norms up to 4% of the
       rotation's, have $|\lambda| = 0.60-0.98$);
    2. it is large: its norm is at least `share` (default 2%) of the largest norm of the modes other
       than the mean. The noise modes that do persist are small (below 0.4% of the rotation in the
       synthetic experiment; the flapping pipe's second harmonic, a real feature, is 4.8%).

    `frames` defaults to the number of finite eigenvalues + 1 (what an untruncated DMD of m snapshots
    keeps: m-1); give it for a truncated DMD (a smaller default is the more lenient test).
    """
    eig = np.asarray(eig, np.complex128)
    norms = np.asarray(norms, np.float64)
    finite = np.isfinite(eig) & np.isfinite(norms)
    m = int(finite.sum()) + 1 if frames is None else int(frames)
    others = finite & (np.arange(eig.size) != mean)
    if not others.any():
        return []
    big = norms >= share * np.max(norms[others])
    ok = others & big & persistent(eig, m, persistence)
    order = sorted(np.flatnonzero(ok), key=lambda j: (-norms[j], j))
    chosen: list[int] = []
    for j in order:
        if any(abs(eig[j] - np.conj(eig[i])) < 1e-8 * max(1.0, abs(eig[i])) for i in chosen):
            continue  # the conjugate of a chosen mode: the same real motion
        chosen.append(int(j))
        if len(chosen) == k:
            break
    return chosen
