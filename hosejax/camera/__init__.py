"""The camera pipeline of thesis §5: from stereo photographs of the hanging tube to 3-D centrelines.

- `images`: image files to float64 luminance frames (`read_image`, `list_frames`, `read_frames`);
- `centreline`: the tube's sub-pixel centre in every row, a quadratic fit's vertex (5.1);
- `stereo`: rest correction and the two cameras' displacements to (x, y) (5.2)-(5.5);
- `arclength`: equal arc-length resampling, so index k is one material point in every frame (5.23)-(5.24);
- `synth`: synthetic experiments with known motion (rigid rotation, Fig 5.7), rendered and written.

Conventions (see `hosejax.camera.stereo`): positions in pixels; x along the right camera's image columns,
y the depth away from the right camera, z the image row, downwards from the top (row 0, the fixed end).
NaN marks "no tube here", always together with a False entry of the accompanying mask.
"""

from hosejax.camera.arclength import arc_length, default_step, fill_gaps, resample, smooth_rows
from hosejax.camera.centreline import (
    auto_threshold,
    centreline,
    check_tube,
    otsu_threshold,
    row_centre,
)
from hosejax.camera.images import (
    IMAGE_SUFFIXES,
    LUMA_WEIGHTS,
    CameraError,
    list_frames,
    read_frames,
    read_image,
)
from hosejax.camera.stereo import project, rest_corrected, to_xyz
from hosejax.camera.synth import mode_shape, render, rigid_rotation, write_experiment

__all__ = [
    "CameraError",
    "IMAGE_SUFFIXES",
    "LUMA_WEIGHTS",
    "read_image",
    "list_frames",
    "read_frames",
    "auto_threshold",
    "otsu_threshold",
    "centreline",
    "row_centre",
    "check_tube",
    "to_xyz",
    "project",
    "rest_corrected",
    "fill_gaps",
    "arc_length",
    "default_step",
    "resample",
    "smooth_rows",
    "mode_shape",
    "rigid_rotation",
    "render",
    "write_experiment",
]
