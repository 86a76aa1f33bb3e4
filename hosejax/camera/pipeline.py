"""From stereo image folders to the snapshot tensor of thesis §5 (`hosejax track`), and its HDF5 file.

Per trial (a pair of folders, left and right camera, with one rest frame each):

1. read the frames in name order (PNG, JPEG, TIFF; colour to luminance) and check that the cameras agree
   (same number of frames, same image size);
2. centreline of every row of every frame (§5.2, (5.1)), batched in JAX; a row without tube is NaN and
   masked, a frame with too few tube rows is an error that names the file;
3. rest correction (Fig 5.3): subtract each camera's rest centreline, row by row;
4. stereo (5.3)-(5.5): x from the right camera, y = (x cos θ - w)/sin θ with w from the left;
5. arc-length tracking (5.23)-(5.24): every frame resampled at N equal arc-length steps from the fixed
   top, one common step for all frames of a trial, so index k follows one material point.

The snapshot file holds `xyz` (trial, frame, point, coord) with coord = x, y, z (z the height below the
fixed top, in rows), in pixels or, with `scale`, in length units.
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import numpy as np

from hosejax.camera import arclength, images, stereo
from hosejax.camera.centreline import auto_threshold, centreline, check_tube
from hosejax.camera.images import CameraError

__all__ = ["Trial", "Snapshots", "track", "write_snapshots", "read_snapshots", "snapshot_matrix"]

LOGGER = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True)
class Trial:
    """One filmed trial: the two cameras' frame folders and rest frames."""

    left: Path
    right: Path
    rest_left: Path
    rest_right: Path


@dataclasses.dataclass
class Snapshots:
    """The tracked trials (numpy arrays; see the module doc for the conventions)."""

    xyz: np.ndarray  # (trial, frame, point, 3)
    valid: np.ndarray  # (trial, frame, point) bool
    time: np.ndarray  # (frame,) s
    centre_left: np.ndarray  # (trial, frame, row) raw centrelines, px (NaN: no tube)
    centre_right: np.ndarray
    rest_left: np.ndarray  # (trial, row) rest centrelines, px
    rest_right: np.ndarray
    threshold_left: np.ndarray  # (trial,)
    threshold_right: np.ndarray
    arc_step: np.ndarray  # (trial,) arc length between points, px
    trials: list[Trial]
    dt: float
    angle_deg: float
    scale: float | None
    units: str
    time_unit: str = "s"  # of `time` and `dt`: "s", or "1" for a dimensionless time


def _same_frames(trial: Trial, left_paths, right_paths, left, right) -> None:
    if len(left_paths) != len(right_paths):
        raise CameraError(
            f"{trial.left} has {len(left_paths)} frames but {trial.right} has {len(right_paths)}; "
            "the two cameras must have one frame each per time step"
        )
    if left.shape[1:] != right.shape[1:]:
        raise CameraError(
            f"{left_paths[0]} is {left.shape[2]}x{left.shape[1]} px but {right_paths[0]} is "
            f"{right.shape[2]}x{right.shape[1]} px; the cameras must have the same image size"
        )


def _rest(path: Path, shape: tuple[int, int], threshold: float, min_rows: int, refine: int):
    import jax.numpy as jnp

    rest = images.read_image(path)
    if rest.shape != shape:
        raise CameraError(
            f"{path} is {rest.shape[1]}x{rest.shape[0]} px but the frames are {shape[1]}x{shape[0]} px; "
            "the rest frame must come from the same camera"
        )
    centre, mask = centreline(jnp.asarray(rest[None]), threshold, refine=refine)
    mask = np.asarray(mask)
    check_tube(mask, [path], min_rows)
    return np.asarray(centre)[0], mask[0]


def _track_one(trial, angle_deg, points, threshold, min_rows, refine, smooth, name="trial 0"):
    import jax.numpy as jnp

    left, left_paths = images.read_frames(trial.left)
    right, right_paths = images.read_frames(trial.right)
    _same_frames(trial, left_paths, right_paths, left, right)
    LOGGER.info(
        "%s: centrelines, rest correction, stereo 3-D and arc length of %s frames",
        name,
        f"{len(left_paths):,}",
    )
    shape = left.shape[1:]
    rows = shape[0]
    min_rows = min_rows if min_rows is not None else max(3, rows // 10)
    out = {}
    for side, frames, paths, rest_path in (
        ("left", left, left_paths, trial.rest_left),
        ("right", right, right_paths, trial.rest_right),
    ):
        thr = float(threshold) if threshold is not None else auto_threshold(frames)
        centre, mask = centreline(jnp.asarray(frames), thr, refine=refine)
        centre, mask = np.asarray(centre), np.asarray(mask)
        check_tube(mask, paths, min_rows)
        rest, rest_mask = _rest(rest_path, shape, thr, min_rows, refine)
        # Fig 5.3: rest correction, row by row (removes the camera's tilt, puts the top at 0)
        d, ok = stereo.rest_corrected(centre, mask, rest, rest_mask)
        out[side] = (centre, rest, thr, np.asarray(d), np.asarray(ok))
    (cl, rl, tl, w, okl), (cr, rr, tr, x, okr) = out["left"], out["right"]
    mask = okl & okr  # a row counts where both cameras (and their rests) see the tube
    x, y = stereo.to_xyz(
        jnp.asarray(np.where(mask, x, np.nan)), jnp.asarray(np.where(mask, w, np.nan)), angle_deg
    )
    step = float(arclength.default_step(x, y, jnp.asarray(mask), points, smooth))
    if not np.isfinite(step) or step <= 0:
        raise CameraError(f"{trial.left}, {trial.right}: no row where both cameras see the tube")
    xyz, valid = arclength.resample(x, y, jnp.asarray(mask), points, step, smooth=smooth)
    return dict(
        xyz=np.asarray(xyz),
        valid=np.asarray(valid),
        cl=cl,
        cr=cr,
        rl=rl,
        rr=rr,
        tl=tl,
        tr=tr,
        rows=rows,
        frames=len(left_paths),
        step=step,
    )


def _pad_rows(arrays, rows):
    out = []
    for a in arrays:
        pad = [(0, 0)] * (a.ndim - 1) + [(0, rows - a.shape[-1])]
        out.append(np.pad(a, pad, constant_values=np.nan))
    return np.stack(out)


def track(
    trials: list[Trial],
    dt: float,
    angle_deg: float = 30.0,
    points: int = 100,
    scale: float | None = None,
    threshold: float | None = None,
    min_rows: int | None = None,
    log=None,
    refine: int = 1,
    smooth: float = 2.0,
    time_unit: str = "s",
) -> Snapshots:
    """Run the camera pipeline on every trial (see the module doc). Raises CameraError on bad input.

    `refine` (sub-pixel refinement passes of the centre, `hosejax.camera.centreline`; 0 is the thesis's
    fit alone) and `smooth` (rows of Gaussian smoothing used only to measure the arc length; 0 is the
    thesis's (5.23) on the raw centreline) default to the settings that track synthetic data best.

    Progress (frames read) and the steps go to the ``hosejax`` logger (`hosejax.progress`); `log`, a
    callable taking a message, is kept for compatibility (it is told each trial's folders).
    `time_unit` is the unit of `dt` ("s", or "1" for a dimensionless time), recorded in the file."""
    if not dt > 0:
        raise CameraError(f"--dt must be > 0, got {dt}")
    time_unit = str(time_unit).strip()
    if not time_unit or any(c.isspace() for c in time_unit):
        raise CameraError(
            f"--time-unit must be one word (s, ms, or 1 for a dimensionless time), got {time_unit!r}"
        )
    if not 0 < angle_deg < 180:
        raise CameraError(f"--angle must be between 0 and 180 degrees (exclusive), got {angle_deg}")
    if points < 2:
        raise CameraError(f"--points must be at least 2, got {points}")
    if scale is not None and not scale > 0:
        raise CameraError(f"--scale must be > 0 (length per pixel), got {scale}")
    results = []
    for k, trial in enumerate(trials):
        (log or LOGGER.debug)(f"trial {k}: {trial.left} + {trial.right}")
        name = f"trial {k}" if len(trials) > 1 else "track"
        results.append(
            _track_one(trial, angle_deg, points, threshold, min_rows, refine, smooth, name)
        )
    frames = {r["frames"] for r in results}
    if len(frames) > 1:
        raise CameraError(
            f"the trials have different numbers of frames ({sorted(frames)}); trials analysed as one "
            "batch need the same number: track them into separate files"
        )
    rows = max(r["rows"] for r in results)
    factor = 1.0 if scale is None else float(scale)
    n = frames.pop()
    return Snapshots(
        xyz=np.stack([r["xyz"] for r in results]) * factor,
        valid=np.stack([r["valid"] for r in results]),
        time=np.arange(n) * float(dt),
        centre_left=_pad_rows([r["cl"] for r in results], rows),
        centre_right=_pad_rows([r["cr"] for r in results], rows),
        rest_left=_pad_rows([r["rl"] for r in results], rows),
        rest_right=_pad_rows([r["rr"] for r in results], rows),
        threshold_left=np.array([r["tl"] for r in results]),
        threshold_right=np.array([r["tr"] for r in results]),
        arc_step=np.array([r["step"] for r in results]) * factor,
        trials=list(trials),
        dt=float(dt),
        angle_deg=float(angle_deg),
        scale=scale,
        units="px" if scale is None else "length units (--scale per pixel)",
        time_unit=time_unit,
    )


def snapshot_matrix(xyz: np.ndarray) -> np.ndarray:
    """The stacked snapshot matrix of (5.25), [x; y; z] per frame: (..., frame, point, 3) -> (..., 3N, frame).

    (The thesis's (5.25) prints the x block twice; the column is [x; y; z].)"""
    xyz = np.asarray(xyz)
    moved = np.moveaxis(xyz, -1, -2)  # (..., frame, 3, point)
    stacked = moved.reshape(*moved.shape[:-2], -1)  # (..., frame, 3N): x block, y block, z block
    return np.swapaxes(stacked, -1, -2)


def write_snapshots(path: Path, s: Snapshots, force: bool = False) -> Path:
    from hosejax import h5files

    path = h5files.check_output(path, force, "snapshot")
    with h5files.atomic_h5(path) as f:
        h5files.provenance(f, "snapshots")
        ntrial, nframe, npoint, _ = s.xyz.shape
        rows = s.centre_left.shape[-1]
        h5files.dimension(
            f, "trial", np.arange(ntrial), long_name="trial", comment="a pair of frame folders"
        )
        h5files.dimension(f, "time", s.time, s.time_unit, "time", "of each frame, frame k at k dt")
        h5files.dimension(
            f,
            "point",
            np.arange(npoint),
            long_name="material point",
            comment="arc length k*arc_step from the top",
        )
        h5files.dimension(
            f,
            "coord",
            np.array(["x", "y", "z"]),
            long_name="Cartesian component",
            comment="x (right camera), y (5.5), z (height below the top)",
        )
        h5files.dimension(f, "row", np.arange(rows), "", "image row", "counted from the top")
        h5files.variable(
            f,
            "xyz",
            s.xyz,
            ("trial", "time", "point", "coord"),
            s.units,
            "tube centreline",
            "at equal arc-length steps (5.23)-(5.25)",
        )
        h5files.variable(
            f,
            "valid",
            s.valid.astype(np.int8),
            ("trial", "time", "point"),
            "",
            "point on the tracked tube",
            "1 where the point lies on the tracked tube, 0 past its end (xyz NaN)",
            flags=((0, "past_the_end"), (1, "on_the_tube")),
        )
        for name, data, what in (
            ("centre_left", s.centre_left, "left camera centreline"),
            ("centre_right", s.centre_right, "right camera centreline"),
        ):
            h5files.variable(
                f, name, data, ("trial", "time", "row"), "px", what, "(5.1), column; NaN: no tube"
            )
        for name, data, what in (
            ("rest_left", s.rest_left, "left camera rest centreline (Fig 5.3)"),
            ("rest_right", s.rest_right, "right camera rest centreline (Fig 5.3)"),
        ):
            h5files.variable(f, name, data, ("trial", "row"), "px", what, "column")
        for name, data, what in (
            ("threshold_left", s.threshold_left, "intensity threshold, left camera"),
            ("threshold_right", s.threshold_right, "intensity threshold, right camera"),
        ):
            h5files.variable(f, name, data, ("trial",), "", what, "grey levels")
        h5files.variable(
            f, "arc_step", s.arc_step, ("trial",), s.units, "arc length between points"
        )
        f.attrs["dt"] = s.dt
        f.attrs["time_units"] = s.time_unit
        f.attrs["angle_deg"] = s.angle_deg
        f.attrs["units"] = s.units
        if s.scale is not None:
            f.attrs["scale"] = s.scale
        for key in ("left", "right", "rest_left", "rest_right"):
            f.attrs[f"trial_{key}"] = np.array(
                [str(getattr(t, key)) for t in s.trials], dtype=object
            )
    return path


def read_snapshots(path: Path) -> dict:
    """xyz, valid, time, dt and attributes of a snapshot file; clear errors for anything else."""
    import h5py

    from hosejax import h5files

    path = Path(path)
    if not path.exists():
        raise CameraError(
            f"{path}: no such file; make one with: hosejax track ... --out {path.name}"
        )
    if path.is_dir():
        raise CameraError(
            f"{path}: is a folder, not a snapshot file; give the .h5 hosejax track wrote"
        )
    try:
        f = h5py.File(path, "r")
    except OSError as err:
        first = str(err).splitlines()[0] if str(err).strip() else type(err).__name__
        raise CameraError(f"{path}: not a readable HDF5 file ({first})") from None
    with f:
        if f.attrs.get("hosejax_kind") != "snapshots" or "xyz" not in f:
            raise CameraError(f"{path}: not a hosejax snapshot file (write one with hosejax track)")
        again = f"write it again with: hosejax track ... --out {path.name} --force"
        for name in ("valid", "time"):
            if name not in f:
                raise CameraError(
                    f"{path}: not a complete hosejax snapshot file: no '{name}' variable; {again}"
                )
        if "dt" not in f.attrs:
            raise CameraError(
                f"{path}: not a complete hosejax snapshot file: no 'dt' attribute; {again}"
            )
        try:
            dt = float(np.asarray(f.attrs["dt"]).reshape(-1)[0])
        except (TypeError, ValueError, IndexError):
            dt = float("nan")
        if not (np.isfinite(dt) and dt > 0):
            raise CameraError(
                f"{path}: a damaged hosejax snapshot file: its 'dt' attribute is "
                f"{f.attrs['dt']!r}, not a time step > 0; {again}"
            )
        return {
            "xyz": np.asarray(f["xyz"][...]),
            "valid": np.asarray(f["valid"][...]).astype(bool),
            "time": np.asarray(f["time"][...]),
            "dt": dt,
            "units": str(f.attrs.get("units", "px")),
            "time_units": h5files.attr_text(f.attrs.get("time_units", "s")),
            "path": path,
        }
