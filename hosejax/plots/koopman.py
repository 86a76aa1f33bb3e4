"""Figures of a Koopman analysis (koopman.h5): thesis Figs 5.9-5.11, one set per trial.

- Fig 5.9: the eigenvalues in the complex plane with the unit circle; the mean mode (lambda closest to 1)
  in pink, the four leading oscillating modes (by mode norm, a conjugate pair counted once) in blue, red,
  green and black, the rest grey.
- Fig 5.10: those four modes as tube shapes in 3-D: Re(b_j v_j) (twice that for a conjugate pair), the
  mode's contribution at the first frame, x and y components against the height z of the mean shape.
- Fig 5.11: frequency against mode norm, in Hz (bottom axis) and rad/s (top axis), with the Nyquist
  frequency 1/(2 dt) marked (the thesis's "1-2 Hz" can only be rad/s; see the docs: errata).
"""

from __future__ import annotations

from pathlib import Path

import h5py
import matplotlib.pyplot as plt
import numpy as np

from hosejax import drawing as common

LEADING_COLORS = ("tab:blue", "tab:red", "tab:green", "black")
MEAN_COLOR = "hotpink"


def is_koopman(path: Path) -> bool:
    try:
        with h5py.File(path, "r") as f:
            return f.attrs.get("hosejax_kind") == "koopman"
    except OSError:
        return False


def leading_modes(eig: np.ndarray, norms: np.ndarray, mean: int, k: int = 4) -> list[int]:
    """The k leading modes by norm, skipping the mean mode and the second of each conjugate pair."""
    order = [j for j in np.argsort(-np.nan_to_num(norms, nan=-np.inf)) if np.isfinite(eig[j])]
    chosen: list[int] = []
    for j in order:
        if j == mean:
            continue
        if any(abs(eig[j] - np.conj(eig[i])) < 1e-8 * max(1.0, abs(eig[i])) for i in chosen):
            continue
        chosen.append(int(j))
        if len(chosen) == k:
            break
    return chosen


def figures(path: Path, outdir: Path) -> list[Path]:
    path, outdir = Path(path), Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    written = []
    with h5py.File(path, "r") as f:
        eig = f["eig_re"][...] + 1j * f["eig_im"][...]
        norms = f["mode_norm"][...]
        hz = f["frequency"][...]
        # each mode's contribution at k = 0, Re(b_j v_j): the modes are unit vectors, b their amplitudes
        amp = f["amplitude_re"][...] + 1j * f["amplitude_im"][...]
        mode = np.real((f["mode_re"][...] + 1j * f["mode_im"][...]) * amp[:, None, None, :])
        mean_shape = f["mean_shape"][...]  # (trial, coord, point)
        mean = f["mean_mode"][...]
        dt = float(f.attrs["dt"])
        units = str(f.attrs.get("units", "px"))
        method = str(f.attrs.get("method", ""))
    ntrial = eig.shape[0]
    for t in range(min(ntrial, 16)):
        suffix = f"_trial{t}" if ntrial > 1 else ""
        lead = leading_modes(eig[t], norms[t], int(mean[t]))
        written.append(
            _eigenvalues(
                eig[t], lead, int(mean[t]), method, outdir / f"{path.stem}_eigenvalues{suffix}.png"
            )
        )
        written.append(
            _modes(
                mode[t],
                mean_shape[t],
                lead,
                eig[t],
                hz[t],
                units,
                outdir / f"{path.stem}_modes{suffix}.png",
            )
        )
        written.append(
            _spectrum(
                hz[t],
                norms[t],
                lead,
                int(mean[t]),
                dt,
                units,
                outdir / f"{path.stem}_spectrum{suffix}.png",
            )
        )
    return written


def _eigenvalues(eig, lead, mean, method, target):
    fig, ax = plt.subplots(figsize=(5.6, 5.6))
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
    return common.save(fig, target)


def _modes(mode, mean_shape, lead, eig, hz, units, target):
    fig = plt.figure(figsize=(7, 6.4))
    ax = fig.add_subplot(projection="3d")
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
    return common.save(fig, target)


def _spectrum(hz, norms, lead, mean, dt, units, target):
    fig, ax = plt.subplots(figsize=(7, 4.6))
    ok = np.isfinite(hz) & np.isfinite(norms)
    f = np.abs(hz)
    ax.vlines(f[ok], 0, norms[ok], color="0.7", lw=1)
    ax.plot(f[ok], norms[ok], "o", ms=4, color="0.6", label="modes")
    ax.plot(f[mean], norms[mean], "o", ms=9, color=MEAN_COLOR, label="mean")
    for c, j in zip(LEADING_COLORS, lead, strict=False):
        ax.plot(f[j], norms[j], "o", ms=8, color=c, label=f"mode {j}")
    nyquist = 0.5 / dt
    ax.axvline(nyquist, color="tab:orange", ls=":", label=f"Nyquist {nyquist:g} Hz")
    ax.set_xlabel("frequency |Im log λ| / (2π Δt) [Hz]")
    ax.set_ylabel(f"mode norm [{units}]")
    ax.set_yscale("log")
    top = ax.secondary_xaxis("top", functions=(lambda x: 2 * np.pi * x, lambda w: w / (2 * np.pi)))
    top.set_xlabel("ω = |Im log λ| / Δt [rad/s] (5.26)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title("frequency and magnitude of the Koopman modes, Fig 5.11", fontsize=10, pad=28)
    return common.save(fig, target)
