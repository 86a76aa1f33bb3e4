"""`hosejax track`: stereo image folders -> 3-D snapshot tensor (thesis §5.2-5.5)."""

from __future__ import annotations

import json
from pathlib import Path

from hosejax.cli.common import UsageError, count, number

__all__ = ["add_parser", "run", "MAX_REFINE"]

#: the one line `hosejax --help` shows for this command
HELP = "stereo image folders -> 3-D snapshot tensor (thesis §5.2-5.5)"

#: the most sub-pixel refinement passes (each pass is one more compiled step; 1-2 converge)
MAX_REFINE = 100


def add_parser(sub) -> None:
    tr = sub.add_parser(
        "track",
        help=HELP,
        description="Centrelines of the tube in every frame of both cameras (5.1), rest correction, "
        "stereo 3-D (5.3)-(5.5) and arc-length tracking (5.23)-(5.24), into an HDF5 snapshot file. "
        "Repeat the four folder/file options once per trial to put several trials in one file.",
    )
    tr.add_argument(
        "--left", action="append", required=True, metavar="DIR", help="left camera frames"
    )
    tr.add_argument(
        "--right", action="append", required=True, metavar="DIR", help="right camera frames"
    )
    tr.add_argument(
        "--rest-left", action="append", required=True, metavar="FILE", help="left camera rest frame"
    )
    tr.add_argument(
        "--rest-right",
        action="append",
        required=True,
        metavar="FILE",
        help="right camera rest frame",
    )
    tr.add_argument(
        "--dt",
        type=number(0, exclusive=True),
        required=True,
        metavar="DT",
        help="time between frames, in --time-unit (seconds by default)",
    )
    tr.add_argument(
        "--time-unit",
        default="s",
        metavar="UNIT",
        help="unit of --dt, recorded in the file: s (default), or 1 for a dimensionless time "
        "(e.g. the simulated pipe's tau); Koopman frequencies are in Hz only for s",
    )
    tr.add_argument(
        "--angle",
        type=number(0, 180, exclusive="both"),
        default=30.0,
        metavar="DEG",
        help="angle between the cameras (default 30)",
    )
    tr.add_argument(
        "--points",
        type=count(2),
        default=100,
        metavar="N",
        help="points along the tube (default 100)",
    )
    tr.add_argument(
        "--scale",
        type=number(0, exclusive=True),
        default=None,
        metavar="L",
        help="length per pixel (default: stay in pixels)",
    )
    tr.add_argument(
        "--threshold",
        type=number(),
        default=None,
        metavar="V",
        help="intensity between background and tube (default: automatic, Otsu)",
    )
    tr.add_argument(
        "--min-rows",
        type=count(1),
        default=None,
        metavar="K",
        help="a frame with fewer tube rows is an error (default: a tenth of the rows)",
    )
    tr.add_argument(
        "--refine",
        type=count(0, MAX_REFINE),
        default=1,
        metavar="K",
        help="sub-pixel refinement passes of each row's centre (default 1; 0: the thesis's fit (5.1) alone)",
    )
    tr.add_argument(
        "--smooth",
        type=number(0),
        default=2.0,
        metavar="ROWS",
        help="Gaussian smoothing (rows) used only to measure the arc length (default 2; 0: (5.23) on the raw centreline)",
    )
    tr.add_argument("--out", default="snapshots.h5", metavar="FILE", help="default snapshots.h5")
    tr.add_argument("--force", action="store_true", help="replace an existing output file")
    tr.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    tr.set_defaults(run=run)


#: bytes per (frame, point) of the tracked tube: xyz and its validity, with the arc-length resampling's
#: temporaries (the positions, weights and indices along the rows of every point)
POINT_BYTES = 96


def check_memory(trials, points: int) -> None:
    """Refuse (one line, exit 2) --points whose snapshot tensor (trials x frames x points) does not
    fit in memory, before any frame is read (the frames are only counted)."""
    from hosejax import limits
    from hosejax.camera.images import list_frames

    frames = sum(max(len(list_frames(t.left)), len(list_frames(t.right))) for t in trials)
    limits.check_memory(
        f"--points {points:,} over {frames:,} frames",
        float(points) * frames * POINT_BYTES,
        "lower --points (100-200 resolve the tube), or track the trials into separate files",
    )


def run(args) -> int:
    from hosejax.camera.pipeline import Trial, track, write_snapshots
    from hosejax.h5files import check_output

    lists = [args.left, args.right, args.rest_left, args.rest_right]
    if len({len(v) for v in lists}) != 1:
        raise UsageError(
            "give --left, --right, --rest-left and --rest-right once per trial "
            f"(got {', '.join(str(len(v)) for v in lists)})"
        )
    out = check_output(Path(args.out), args.force, "snapshot")  # before the work, not after
    trials = [Trial(Path(a), Path(b), Path(c), Path(d)) for a, b, c, d in zip(*lists, strict=True)]
    check_memory(trials, args.points)
    snaps = track(
        trials,
        args.dt,
        args.angle,
        args.points,
        args.scale,
        args.threshold,
        args.min_rows,
        refine=args.refine,
        smooth=args.smooth,
        time_unit=args.time_unit,
    )
    write_snapshots(out, snaps, force=args.force)
    ntrial, nframe, npoint, _ = snaps.xyz.shape
    lost = int((~snaps.valid).sum())
    if args.json:
        record = {"kind": "snapshots", "path": str(out), "trials": ntrial, "frames": nframe}
        record.update(points=npoint, units=snaps.units, lost_point_frames=lost, dt=float(args.dt))
        record.update(time_unit=snaps.time_unit)
        print(json.dumps(record))
        return 0
    print(
        f"wrote {out}: {ntrial} trial(s) x {nframe} frames x {npoint} points, xyz in {snaps.units}"
        + (f" ({lost} point-frames past the tube's end are NaN)" if lost else "")
        + f"; analyse it with: hosejax koopman {out}"
    )
    return 0
