"""Shared by the tests of result files: every dataset of a file, the comparison of two results value
for value, and a sweep long enough (35 chunks of about 0.1 s each) to be killed, found running or
stopped in the middle, and a snapshot file of given centrelines (`snapshot_file`, the one function
that imports hosejax, when called)."""

from __future__ import annotations

import h5py
import numpy as np

#: long enough to kill a process in the middle of it (a `str.format` template: {out}, braces doubled)
LONG = """\
model: tube3
params: {{rho: 9.0}}
grid:
  u0: {{start: 0.01, stop: 1.2, num: 80}}
  xi: {{start: 0.01, stop: 15.0, num: 600}}
compute: [equilibria, stability, folds]
fold_axis: u0
fold_samples: 256
chunk: 6000
output: {out}
"""


def datasets(path) -> dict:
    """Every dataset of the file (coordinates, variables and the chunk bookkeeping)."""
    data = {}
    with h5py.File(path, "r") as f:
        f.visititems(
            lambda name, obj: (
                data.__setitem__(name, obj[...]) if isinstance(obj, h5py.Dataset) else None
            )
        )
    return data


def assert_identical(path, reference: dict) -> None:
    """The datasets of `path` equal `reference` (from `datasets`) value for value, NaNs in place."""
    got = datasets(path)
    assert got.keys() == reference.keys()
    for k, v in reference.items():
        np.testing.assert_array_equal(got[k], v, err_msg=k)


def write_config(tmp_path, body: str, name: str = "s"):
    """`body` (a template with {out}) written as tmp_path/NAME.yaml, its output tmp_path/NAME.h5."""
    import textwrap

    path = tmp_path / f"{name}.yaml"
    path.write_text(textwrap.dedent(body).format(out=tmp_path / f"{name}.h5"))
    return path


def snapshot_file(path, xyz, dt, valid=None, angle_deg=0.0, time_unit="s"):
    """A snapshot file (as `hosejax track` writes) of the centrelines `xyz` (trial, frame, point, 3),
    frames `dt` apart in `time_unit`; `valid` (trial, frame, point) defaults to every point."""
    import types

    from hosejax.camera.pipeline import Snapshots, write_snapshots

    trials, frames = xyz.shape[:2]
    one = types.SimpleNamespace(left="l", right="r", rest_left="a", rest_right="b")
    return write_snapshots(
        path,
        Snapshots(
            xyz=xyz,
            valid=np.ones(xyz.shape[:3], bool) if valid is None else valid,
            time=dt * np.arange(frames),
            centre_left=np.zeros((trials, frames, 3)),
            centre_right=np.zeros((trials, frames, 3)),
            rest_left=np.zeros((trials, 3)),
            rest_right=np.zeros((trials, 3)),
            threshold_left=np.zeros(trials),
            threshold_right=np.zeros(trials),
            arc_step=np.ones(trials),
            trials=[one] * trials,
            dt=dt,
            angle_deg=angle_deg,
            scale=None,
            units="px",
            time_unit=time_unit,
        ),
    )
