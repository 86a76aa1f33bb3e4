"""`hosejax koopman`: the Koopman/DMD analysis of a snapshot file, batched over its trials, and the
koopman.h5 file it writes. The kernels are in `hosejax.koopman.dmd`; this module only reads, stacks,
calls them and writes.

The snapshot matrix of a trial is (5.25), [x; y; z] per frame (3N rows, one column per frame). Points that
are not tracked in every frame of every trial (past the tube's end) are left out of all trials, so the
trials stay one batch; how many is reported.
"""

from __future__ import annotations

import contextlib
import logging
import os
import tempfile
from pathlib import Path

import numpy as np

from hosejax.camera.pipeline import read_snapshots
from hosejax.errors import UserError
from hosejax.koopman.dmd import DMDSettings, dmd_batch, one_blas_thread
from hosejax.koopman.results import warnings_by_trial
from hosejax.limits import no_hugepage_stalls

LOGGER = logging.getLogger(__name__)


class KoopmanError(UserError, ValueError):
    """Input the analysis cannot use (named, with the fix)."""


def analyse(snapshot_path: Path, settings: DMDSettings) -> dict:
    """Read a snapshot file and run `dmd_batch` on the points kept in every trial.

    The snapshots go to the kernel as the file stores them, (trial, frame, point, xyz) read as
    (trial, frame, 3N) rows (`time_axis=-2`: no transposed copy), so the modes' rows come out as
    (point, xyz); `modes` here is (trial, coord, point, mode), a view in the layout of (5.25)'s
    blocks. The per-mode arrays have as many columns as the largest rank kept (`mode_columns`
    "rank"), not m-1.
    """
    LOGGER.debug("reading %s", snapshot_path)
    no_hugepage_stalls()
    snaps = read_snapshots(snapshot_path)
    xyz, valid = snaps["xyz"], snaps["valid"]
    ntrial, nframe, npoint, _ = xyz.shape
    if nframe < 3:
        raise KoopmanError(f"{snapshot_path}: {nframe} frames; DMD needs at least 3")
    # one pass over the snapshots: the frame sums give the mean shape and, summed over the trials,
    # which points are finite everywhere (a NaN or inf anywhere makes its sum non-finite; only
    # then, or on overflow, is the exact check made)
    frame_sum = np.add.reduce(xyz, axis=1)  # (trial, point, 3)
    finite = np.all(np.isfinite(np.add.reduce(frame_sum, axis=0)), axis=-1)
    if not finite.all():
        finite = np.all(np.isfinite(xyz), axis=(0, 1, 3))
    keep = np.all(valid, axis=(0, 1)) & finite  # (point,)
    if keep.sum() < 2:
        raise KoopmanError(
            f"{snapshot_path}: only {int(keep.sum())} of {npoint} points are tracked in every frame; "
            "track fewer --points, or check the frames where the tube is lost"
        )
    every = bool(keep.all())
    kept = xyz if every else np.ascontiguousarray(xyz[:, :, keep, :])  # no copy when all are kept
    npts = int(keep.sum())
    mean = frame_sum / nframe if every else np.mean(kept, axis=1)
    rows = kept.reshape(ntrial, nframe, 3 * npts)  # snapshot rows, (point, xyz) within a row
    LOGGER.info(
        "%s DMD of %d trial(s) in one batch: %s x %s snapshot matrices, truncation %s",
        settings.method,
        ntrial,
        f"{rows.shape[2]:,}",
        f"{rows.shape[1]:,}",
        settings.truncation,
    )
    with one_blas_thread():  # the LAPACK calls run the batch on XLA's threads (see the function)
        out = dmd_batch(rows, settings, snaps["dt"], time_axis=-2, mode_columns="rank")
        result = {k: np.asarray(v) for k, v in out.items()}
    width = result["eigenvalues"].shape[1]
    # (trial, point, coord, mode) -> (trial, coord, point, mode): a view
    result["modes"] = result["modes"].reshape(ntrial, npts, 3, width).transpose(0, 2, 1, 3)
    labels = [f"trial {t}" for t in range(ntrial)]
    return {
        **result,
        "omega": np.asarray(out.omega).imag,  # Im(log lambda)/dt (5.26)
        "hz": np.asarray(out.frequency),
        "growth": np.asarray(out.growth_rate),
        "mean_mode": mean_mode_of(result["eigenvalues"]),
        "points_kept": np.flatnonzero(keep),
        "n_points": npoint,
        "dt": snaps["dt"],
        "units": snaps["units"],
        "time_units": snaps.get("time_units", "s"),
        "frames": int(nframe),  # m, the snapshots of each trial (the leading-mode test uses it)
        "warnings": warnings_by_trial(result, snaps["dt"], settings, labels),
        # (trial, point, 3): the mean shape (the kept points are finite in every frame: no NaN)
        "xyz_mean": mean,
        "source": str(snapshot_path),
    }


def mean_mode_of(eigenvalues: np.ndarray) -> np.ndarray:
    """`hosejax.koopman.mean_mode` in numpy: per trial the index of the eigenvalue closest to 1."""
    distance = np.abs(eigenvalues - 1.0)
    return np.argmin(np.where(np.isnan(distance), np.inf, distance), axis=-1)


def write_koopman(path: Path, a: dict, settings: DMDSettings, force: bool = False) -> Path:
    from hosejax import h5files

    path = h5files.check_output(path, force, "Koopman")
    LOGGER.info("writing %s", path)
    eig = a["eigenvalues"]
    ntrial, nmode = eig.shape
    npts = len(a["points_kept"])
    modes = a["modes"]  # (trial, coord, point, mode)
    assert modes.shape == (ntrial, 3, npts, nmode), modes.shape
    with _atomic_h5_on_disk(path, _stored_bytes(a)) as f:
        h5files.provenance(f, "koopman")
        h5files.dimension(f, "trial", np.arange(ntrial), long_name="trial")
        h5files.dimension(
            f,
            "mode",
            np.arange(nmode),
            long_name="Koopman mode",
            comment="by descending mode norm; as many as the largest rank kept (NaN past each "
            "trial's rank)",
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
        if a.get("time_units", "s") == "s":
            f.attrs["nyquist_hz"] = 0.5 / a["dt"]
        else:  # no Hz for another time unit or a dimensionless time: pi/dt per unit time
            f.attrs["nyquist_omega"] = np.pi / a["dt"]
        if "frames" in a:
            f.attrs["frames"] = int(a["frames"])
        f.attrs["units"] = a["units"]
        f.attrs["time_units"] = a.get("time_units", "s")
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


def _stored_bytes(a: dict) -> int:
    """About the size of koopman.h5: its arrays, plus 1 MiB for the metadata."""
    arrays = (
        "eigenvalues",
        "modes",
        "amplitudes",
        "mode_norms",
        "omega",
        "hz",
        "growth",
        "xyz_mean",
    )
    return sum(np.asarray(a[k]).nbytes for k in arrays) + (1 << 20)


@contextlib.contextmanager
def _atomic_h5_on_disk(path: Path, nbytes: int):
    """`hosejax.h5files.atomic_h5` for large files: the same guarantees (a failure leaves no file and
    an earlier one unchanged; a full disk is one `DiskSpaceError`, checked against the free space
    first), but HDF5 writes a temporary file beside `path` itself (renamed into place at the end)
    instead of building the file in memory and copying it out: for 4096 trials of (600, 69) at
    rank 10 (400 MB of modes) that copy took longer than the DMD."""
    import h5py

    from hosejax import limits

    path = Path(path)
    limits.check_disk(path, nbytes, "the file")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    unchanged = (
        "nothing was written (an earlier file of that name is unchanged): free space or write it "
        "elsewhere (--out)"
    )
    try:
        with limits.disk_full_is_one_line(path, unchanged, nbytes):
            with h5py.File(tmp, "w") as f:
                yield f
            os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
