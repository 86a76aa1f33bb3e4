"""`hosejax koopman`: the Koopman/DMD analysis of a snapshot file, batched over its trials, and the
koopman.h5 file it writes. The kernels are in `hosejax.koopman.dmd`; this module only reads, stacks,
calls them and writes.

The snapshot matrix of a trial is (5.25), [x; y; z] per frame (3N rows, one column per frame). Points that
are not tracked in every frame of every trial (past the tube's end) are left out of all trials, so the
trials stay one batch; how many is reported.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from hosejax.camera.pipeline import read_snapshots, snapshot_matrix
from hosejax.errors import UserError
from hosejax.koopman.dmd import DMDSettings, dmd_batch
from hosejax.koopman.results import frequencies, mean_mode, warnings_for

LOGGER = logging.getLogger(__name__)


class KoopmanError(UserError, ValueError):
    """Input the analysis cannot use (named, with the fix)."""


def analyse(snapshot_path: Path, settings: DMDSettings) -> dict:
    LOGGER.debug("reading %s", snapshot_path)
    snaps = read_snapshots(snapshot_path)
    xyz, valid = snaps["xyz"], snaps["valid"]
    ntrial, nframe, npoint, _ = xyz.shape
    if nframe < 3:
        raise KoopmanError(f"{snapshot_path}: {nframe} frames; DMD needs at least 3")
    keep = np.all(valid, axis=(0, 1)) & np.all(np.isfinite(xyz), axis=(0, 1, 3))  # (point,)
    if keep.sum() < 2:
        raise KoopmanError(
            f"{snapshot_path}: only {int(keep.sum())} of {npoint} points are tracked in every frame; "
            "track fewer --points, or check the frames where the tube is lost"
        )
    kept = xyz if keep.all() else xyz[:, :, keep, :]  # no copy when every point is kept
    X = snapshot_matrix(kept)  # (trial, 3N, frame)
    LOGGER.info(
        "%s DMD of %d trial(s) in one batch: %s x %s snapshot matrices, truncation %s",
        settings.method,
        ntrial,
        f"{X.shape[1]:,}",
        f"{X.shape[2]:,}",
        settings.truncation,
    )
    with one_blas_thread():  # the LAPACK calls run the batch on XLA's threads (see the function)
        result = {k: np.asarray(v) for k, v in dmd_batch(X, settings).items()}
    freq = {k: np.asarray(v) for k, v in frequencies(result["eigenvalues"], snaps["dt"]).items()}
    mean = np.asarray(mean_mode(result["eigenvalues"]))
    warnings = []
    for t in range(ntrial):
        one = {k: v[t] for k, v in result.items()}
        warnings.append([f"trial {t}: {w}" for w in warnings_for(one, snaps["dt"], settings)])
    return {
        **result,
        **freq,
        "mean_mode": mean,
        "points_kept": np.flatnonzero(keep),
        "n_points": npoint,
        "dt": snaps["dt"],
        "units": snaps["units"],
        "warnings": warnings,
        # (trial, point, 3): the mean shape (the kept points are finite in every frame: no NaN)
        "xyz_mean": np.mean(kept, axis=1),
        "source": str(snapshot_path),
    }


def one_blas_thread():
    """A context in which the BLAS/LAPACK libraries loaded in this process use one thread each.

    jaxlib's CPU LAPACK kernels (QR, SVD, eig of the DMD) take their routines from scipy's OpenBLAS
    and split a batch of trials over XLA's intra-op threads, one matrix per call. With OpenBLAS's
    own threads on as well, every small call wakes its threads and the 2 x 2 threads fight over the
    cores: measured on 512 trials of (600, 69) on 2 cores, the batched QR ran 26 times slower
    (22 instead of 580 QRs/s), and `hosejax koopman` on 4096 trials took minutes instead of
    seconds (threadpoolctl sets the limit).
    """
    import scipy.linalg  # noqa: F401 (loads the OpenBLAS jaxlib's LAPACK kernels use, to limit it too)
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


def write_koopman(path: Path, a: dict, settings: DMDSettings, force: bool = False) -> Path:
    from hosejax import h5files

    path = h5files.check_output(path, force, "Koopman")
    LOGGER.info("writing %s", path)
    eig = a["eigenvalues"]
    ntrial, nmode = eig.shape
    npts = len(a["points_kept"])
    modes = a["modes"].reshape(ntrial, 3, npts, nmode)  # rows of (5.25): x block, y block, z block
    with h5files.atomic_h5(path) as f:
        h5files.provenance(f, "koopman")
        h5files.dimension(f, "trial", np.arange(ntrial), long_name="trial")
        h5files.dimension(
            f,
            "mode",
            np.arange(nmode),
            long_name="Koopman mode",
            comment="by descending mode norm (NaN-padded past the rank)",
        )
        h5files.dimension(f, "coord", np.array(["x", "y", "z"]), long_name="Cartesian component")
        h5files.dimension(
            f,
            "point",
            a["points_kept"],
            long_name="material point",
            comment="index of the point in the snapshot file",
        )
        h5files.variable(
            f, "eig_re", eig.real, ("trial", "mode"), "", "Koopman eigenvalue lambda, real part"
        )
        h5files.variable(
            f,
            "eig_im",
            eig.imag,
            ("trial", "mode"),
            "",
            "Koopman eigenvalue lambda, imaginary part",
        )
        h5files.variable(
            f,
            "mode_re",
            modes.real,
            ("trial", "coord", "point", "mode"),
            a["units"],
            "Koopman mode, real part",
        )
        h5files.variable(
            f,
            "mode_im",
            modes.imag,
            ("trial", "coord", "point", "mode"),
            a["units"],
            "Koopman mode, imaginary part",
        )
        h5files.variable(
            f, "amplitude_re", a["amplitudes"].real, ("trial", "mode"), "", "amplitude b, real part"
        )
        h5files.variable(
            f,
            "amplitude_im",
            a["amplitudes"].imag,
            ("trial", "mode"),
            "",
            "amplitude b, imaginary part",
        )
        h5files.variable(
            f,
            "mode_norm",
            a["mode_norms"],
            ("trial", "mode"),
            a["units"],
            "mode norm",
            "norm of the mode's contribution |b_j| ||v_j|| (the thesis's ||v||)",
        )
        h5files.variable(
            f,
            "omega",
            a["omega"],
            ("trial", "mode"),
            "rad/s",
            "angular frequency",
            "Im(log lambda)/dt (5.26)",
        )
        h5files.variable(
            f,
            "frequency",
            a["hz"],
            ("trial", "mode"),
            "Hz",
            "frequency",
            "Im(log lambda)/(2 pi dt)",
        )
        h5files.variable(
            f,
            "growth_rate",
            a["growth"],
            ("trial", "mode"),
            "1/s",
            "growth rate",
            "Re(log lambda)/dt",
        )
        h5files.variable(
            f,
            "mean_mode",
            a["mean_mode"].astype(np.int32),
            ("trial",),
            "",
            "mean mode",
            "the mode with lambda closest to 1: the time-averaged mean shape",
        )
        h5files.variable(f, "rank", a["rank"].astype(np.int32), ("trial",), "", "modes kept")
        h5files.variable(
            f, "cond", a["cond"], ("trial",), "", "condition number", "of the snapshot matrix"
        )
        h5files.variable(
            f,
            "mean_shape",
            np.moveaxis(a["xyz_mean"], -1, 1),
            ("trial", "coord", "point"),
            a["units"],
            "mean tube shape",
            "time-averaged",
        )
        f.attrs["method"] = settings.method
        f.attrs["truncation"] = _truncation_text(settings)
        f.attrs["dt"] = a["dt"]
        f.attrs["nyquist_hz"] = 0.5 / a["dt"]
        f.attrs["units"] = a["units"]
        f.attrs["source"] = a["source"]
        f.attrs["warnings"] = "\n".join(w for ws in a["warnings"] for w in ws)
    return path


def _truncation_text(s: DMDSettings) -> str:
    if s.rank is not None:
        return f"rank {s.rank}"
    if s.energy is not None:
        return f"energy {s.energy:g}"
    if s.auto:
        return "optimal hard threshold (Gavish-Donoho)"
    return "none"
