"""Figures of a Koopman analysis (koopman.h5): thesis Figs 5.9-5.11, one set per trial.

- Fig 5.9: the eigenvalues in the complex plane with the unit circle; the mean mode (lambda closest to 1)
  in reddish purple, the four leading modes (by mode norm, a conjugate pair counted once; `marked_modes`)
  in blue, vermillion, bluish green and black (Okabe-Ito), the rest grey.
- Fig 5.10: those marked modes, and only those, as tube shapes in 3-D: Re(b_j v_j) (twice that for a
  conjugate pair), the mode's contribution at the first frame, x and y components against the height z
  of the mean shape.
- Fig 5.11: frequency against mode norm, in Hz (bottom axis) and rad/s (top axis), with the Nyquist
  frequency 1/(2 dt) marked (the thesis's "1-2 Hz" can only be rad/s; see the docs: errata).

`figures(path)` returns them as `{name: Figure}`; `eigenvalues`, `modes` and `spectrum` draw one trial's.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from hosejax import drawing as common
from hosejax.koopman.results import leading_modes

LEADING_COLORS = (
    common.OKABE_ITO["blue"],
    common.OKABE_ITO["vermillion"],
    common.OKABE_ITO["bluish_green"],
    common.OKABE_ITO["black"],
)
MEAN_COLOR = common.OKABE_ITO["reddish_purple"]


def is_koopman(path: Path) -> bool:
    try:
        with h5py.File(path, "r") as f:
            return f.attrs.get("hosejax_kind") == "koopman"
    except OSError:
        return False


def marked_modes(eig, norms, hz, mean: int, k: int = 4) -> list[int]:
    """The leading modes the spectrum (Fig 5.11) can mark, with a finite frequency and norm; the
    eigenvalue and mode figures draw exactly these."""
    return [
        j
        for j in leading_modes(eig, norms, mean, k)
        if np.isfinite(hz[j]) and np.isfinite(norms[j])
    ]


def read(path: Path) -> dict:
    """The arrays the figures draw, one row per trial."""
    with h5py.File(path, "r") as f:
        eig = f["eig_re"][...] + 1j * f["eig_im"][...]
        # each mode's contribution at k = 0, Re(b_j v_j): the modes are unit vectors, b their amplitudes
        amp = f["amplitude_re"][...] + 1j * f["amplitude_im"][...]
        return dict(
            eig=eig,
            norms=f["mode_norm"][...],
            hz=f["frequency"][...],
            mode=np.real((f["mode_re"][...] + 1j * f["mode_im"][...]) * amp[:, None, None, :]),
            mean_shape=f["mean_shape"][...],  # (trial, coord, point)
            mean=f["mean_mode"][...],
            dt=float(f.attrs["dt"]),
            units=str(f.attrs.get("units", "px")),
            method=str(f.attrs.get("method", "")),
        )


def figures(path: Path, max_trials: int = 16) -> dict:
    """`{name: Figure}`: the eigenvalues, modes and spectrum of each trial (the first `max_trials`),
    named STEM_eigenvalues[_trialT], STEM_modes[...], STEM_spectrum[...]."""
    import matplotlib.pyplot as plt

    path = Path(path)
    d = read(path)
    ntrial = d["eig"].shape[0]
    out: dict = {}
    try:
        for t in range(min(ntrial, max_trials)):
            suffix = f"_trial{t}" if ntrial > 1 else ""
            eig, norms, hz, mean = d["eig"][t], d["norms"][t], d["hz"][t], int(d["mean"][t])
            lead = marked_modes(eig, norms, hz, mean)
            out[f"{path.stem}_eigenvalues{suffix}"] = eigenvalues(eig, lead, mean, d["method"])
            out[f"{path.stem}_modes{suffix}"] = modes(
                d["mode"][t], d["mean_shape"][t], lead, eig, hz, d["units"]
            )
            out[f"{path.stem}_spectrum{suffix}"] = spectrum(
                hz, norms, lead, mean, d["dt"], d["units"]
            )
    except BaseException:
        for fig in out.values():
            plt.close(fig)
        raise
    return out


def eigenvalues(eig, lead, mean, method, ax=None):
    own = ax is None
    fig, ax = common.new_figure(ax, figsize=(5.6, 5.6))
    theta = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(theta), np.sin(theta), color="0.6", lw=1.0, label="unit circle")
    ok = np.isfinite(eig)
    ax.plot(eig[ok].real, eig[ok].imag, "o", ms=4, color="0.65", label="other modes")
    ax.plot(eig[mean].real, eig[mean].imag, "o", ms=9, color=MEAN_COLOR, label="mean (λ ≈ 1)")
    for c, j in zip(LEADING_COLORS, lead, strict=False):
        ax.plot(
            [eig[j].real, eig[j].real],
            [eig[j].imag, -eig[j].imag],
            "o",
            ms=8,
            color=c,
            label=f"mode {j} and its conjugate",
        )
    ax.set_aspect("equal")
    ax.axhline(0, color="0.85", lw=0.8)
    ax.axvline(0, color="0.85", lw=0.8)
    ax.set_xlabel("Re λ")
    ax.set_ylabel("Im λ")
    ax.set_title(f"Koopman eigenvalues ({method}), Fig 5.9", fontsize=10)
    ax.legend(fontsize=7, loc="lower left")
    return common.finish(fig, own)


def modes(mode, mean_shape, lead, eig, hz, units, ax=None):
    own = ax is None
    fig, ax = common.new_figure_3d(ax, figsize=(7, 6.4))
    z = mean_shape[2]
    for c, j in zip(LEADING_COLORS, lead, strict=False):
        pair = 2.0 if abs(eig[j].imag) > 1e-12 else 1.0  # a conjugate pair contributes 2 Re(b v)
        ax.plot(
            pair * mode[0, :, j],
            pair * mode[1, :, j],
            z,
            color=c,
            lw=2,
            label=f"mode {j}: {abs(hz[j]):.3g} Hz, |λ| = {abs(eig[j]):.3f}",
        )
    ax.plot(np.zeros_like(z), np.zeros_like(z), z, color="0.6", ls="--", lw=1, label="rest line")
    ax.invert_zaxis()  # z is the height below the fixed top
    ax.set_xlabel(f"x: Re b v, x2 for a pair [{units}]")
    ax.set_ylabel(f"y [{units}]")
    ax.set_zlabel(f"z below the top [{units}]")
    ax.set_title("leading Koopman modes as tube shapes, Fig 5.10", fontsize=10)
    ax.legend(fontsize=7, loc="upper left")
    return common.finish(fig, own)


def spectrum(hz, norms, lead, mean, dt, units, ax=None):
    own = ax is None
    fig, ax = common.new_figure(ax, figsize=(7, 4.6))
    ok = np.isfinite(hz) & np.isfinite(norms)
    f = np.abs(hz)
    ax.vlines(f[ok], 0, norms[ok], color="0.7", lw=1)
    ax.plot(f[ok], norms[ok], "o", ms=4, color="0.6", label="modes")
    ax.plot(f[mean], norms[mean], "o", ms=9, color=MEAN_COLOR, label="mean")
    for c, j in zip(LEADING_COLORS, lead, strict=False):
        ax.plot(f[j], norms[j], "o", ms=8, color=c, label=f"mode {j}")
    nyquist = 0.5 / dt
    ax.axvline(nyquist, color=common.OKABE_ITO["orange"], ls=":", label=f"Nyquist {nyquist:g} Hz")
    ax.set_xlabel("frequency |Im log λ| / (2π Δt) [Hz]")
    ax.set_ylabel(f"mode norm [{units}]")
    ax.set_yscale("log")
    top = ax.secondary_xaxis("top", functions=(lambda x: 2 * np.pi * x, lambda w: w / (2 * np.pi)))
    top.set_xlabel("ω = |Im log λ| / Δt [rad/s] (5.26)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title("frequency and magnitude of the Koopman modes, Fig 5.11", fontsize=10, pad=28)
    return common.finish(fig, own)
