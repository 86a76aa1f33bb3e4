"""The §5 chain from the command line: synth -> track -> koopman -> plot, against the synthetic truth, and
the errors a user gets for bad input (one line, exit 2, no output written)."""

import math
import shutil

import h5py
import numpy as np
import pytest
from PIL import Image

from hosejax.cli import main

OMEGA = 0.5  # rad/s, the synthetic rotation; dt = 1 s as in §5.5.2


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def experiment(tmp_path_factory):
    """One synthetic experiment, tracked: (folder, snapshot file)."""
    root = tmp_path_factory.mktemp("exp")
    exp = root / "exp"
    assert (
        main(["synth", "--out", str(exp), "--noise", "2", "--tilt", "0.5", "--omega", str(OMEGA)])
        == 0
    )
    snaps = root / "snapshots.h5"
    argv = _track_argv(exp, snaps)
    assert main([str(a) for a in argv]) == 0
    return exp, snaps


def test_tracked_centreline_is_within_half_a_pixel_of_the_truth(experiment):
    exp, snaps = experiment
    truth = np.load(exp / "truth.npz")
    with h5py.File(snaps) as f:
        xyz = f["xyz"][0]
        assert f.attrs["hosejax_kind"] == "snapshots" and float(f.attrs["dt"]) == 1.0
        assert f["xyz"].shape == (1, 69, 100, 3)
        np.testing.assert_allclose(f["time"][...], np.arange(69.0))
    errors = []
    for k in range(xyz.shape[0]):
        z = xyz[k, :, 2]
        ok = np.isfinite(z)
        on = np.isfinite(truth["x"][k])
        tx = np.interp(z[ok], truth["z"][on], truth["x"][k][on])
        ty = np.interp(z[ok], truth["z"][on], truth["y"][k][on])
        errors.append(np.c_[xyz[k, ok, 0] - tx, xyz[k, ok, 1] - ty])
    e = np.concatenate(errors)
    assert np.sqrt(np.mean(np.sum(e**2, axis=1))) < 0.5


def test_snapshot_file_opens_in_xarray_with_named_dimensions(experiment):
    import xarray as xr

    _, snaps = experiment
    ds = xr.open_dataset(snaps, engine="h5netcdf")
    try:
        assert ds["xyz"].dims == ("trial", "time", "point", "coord")
        assert ds["centre_left"].dims == ("trial", "time", "row")
        # CF-1.8: UDUNITS has no pixel, so pixels are units "1" with a comment saying so
        assert ds["xyz"].attrs["units"] == "1" and "pixels" in ds["xyz"].attrs["comment"]
    finally:
        ds.close()


@pytest.mark.parametrize(
    "method,extra", [("svd", []), ("exact", []), ("svd", ["--rank", "auto"]), ("companion", [])]
)
def test_koopman_recovers_the_rotation_frequency(experiment, tmp_path, capsys, method, extra):
    _, snaps = experiment
    out = tmp_path / "k.h5"
    code, text, err = run(capsys, "koopman", snaps, "--method", method, *extra, "--out", out)
    assert code == 0, err
    with h5py.File(out) as f:
        omega = f["omega"][0]
        norms = f["mode_norm"][0]
        mean = int(f["mean_mode"][0])
        eig = f["eig_re"][0] + 1j * f["eig_im"][0]
    assert abs(eig[mean] - 1.0) < 1e-2
    order = [j for j in np.argsort(-np.nan_to_num(norms, nan=-1.0)) if j != mean]
    leading = abs(omega[order[0]])
    assert abs(leading - OMEGA) < 0.01 * OMEGA, (method, leading)
    assert f"{OMEGA / (2 * math.pi):.4g}"[:4] in text  # the table shows the Hz too


def test_koopman_plots_figs_5_9_to_5_11(experiment, tmp_path, capsys):
    _, snaps = experiment
    out = tmp_path / "k.h5"
    assert run(capsys, "koopman", snaps, "--out", out)[0] == 0
    code, text, err = run(capsys, "plot", out, "--out", tmp_path)
    assert code == 0, err
    pngs = [p for p in text.split() if p.endswith(".png")]
    assert len(pngs) == 3 and all(tmp_path.joinpath(p).stat().st_size > 10_000 for p in pngs)


def _write_png(path, value=4, shape=(60, 40)):
    Image.fromarray(np.full(shape, value, np.uint8)).save(path)


def _track_argv(exp, out):
    return [
        "track",
        "--left",
        exp / "left",
        "--right",
        exp / "right",
        "--rest-left",
        exp / "rest_left.png",
        "--rest-right",
        exp / "rest_right.png",
        "--dt",
        "1",
        "--out",
        out,
        "--quiet",
    ]


@pytest.fixture
def small(tmp_path):
    """A small synthetic experiment we can break."""
    exp = tmp_path / "exp"
    assert main(["synth", "--out", str(exp), "--frames", "4"]) == 0
    return exp


@pytest.mark.parametrize(
    "breakage,needle",
    [
        ("empty", "no PNG, JPEG or TIFF files in"),
        ("count", "frames but"),
        ("size", "differs from 320x440"),
        ("camera_size", "the cameras must have the same image size"),
        ("unreadable", "frame_0001.png"),
        ("no_tube", "the tube was found in only 0 of"),
    ],
)
def test_bad_experiments_give_one_line_and_no_output(small, tmp_path, capsys, breakage, needle):
    left = small / "left"
    frames = sorted(left.iterdir())
    if breakage == "empty":
        shutil.rmtree(left)
        left.mkdir()
    elif breakage == "count":
        frames[-1].unlink()
    elif breakage == "size":
        _write_png(frames[1], 100, (10, 10))
    elif breakage == "camera_size":
        for frame in (small / "right").iterdir():
            _write_png(frame, 100, (30, 30))
    elif breakage == "unreadable":
        frames[1].write_bytes(b"not an image")
    elif breakage == "no_tube":
        with Image.open(frames[0]) as im:
            shape = (im.height, im.width)
        _write_png(frames[2], 4, shape)
    out = tmp_path / "s.h5"
    capsys.readouterr()
    code, _, err = run(capsys, *_track_argv(small, out))
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in err, err
    assert not out.exists() and not list(tmp_path.glob(".s.h5*"))


def test_track_refuses_to_overwrite_and_checks_its_numbers(small, tmp_path, capsys):
    out = tmp_path / "s.h5"
    out.write_bytes(b"keep me")
    code, _, err = run(capsys, *_track_argv(small, out))
    assert code == 2 and "use --force" in err and out.read_bytes() == b"keep me"
    code, _, err = run(
        capsys, *_track_argv(small, tmp_path / "t.h5")[:-5], "--dt", "0", "--out", tmp_path / "t.h5"
    )
    assert code == 2 and "--dt must be > 0" in err


def test_koopman_bad_input(tmp_path, capsys):
    code, _, err = run(capsys, "koopman", tmp_path / "missing.h5")
    assert code == 2 and "no such file" in err
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = np.zeros(3)
    code, _, err = run(capsys, "koopman", other)
    assert code == 2 and "not a hosejax snapshot file" in err
    code, _, err = run(capsys, "koopman", other, "--rank", "two")
    assert code == 2 and "--rank expects a whole number or 'auto'" in err
    code, _, err = run(capsys, "koopman", other, "--method", "companion", "--rank", "3")
    assert code == 2 and "companion" in err


def test_two_trials_in_one_file_are_one_batch(small, tmp_path, capsys):
    second = tmp_path / "exp2"
    assert main(["synth", "--out", str(second), "--frames", "4", "--omega", "0.8"]) == 0
    out = tmp_path / "two.h5"
    argv = _track_argv(small, out)[:-1]
    argv += [
        "--left",
        second / "left",
        "--right",
        second / "right",
        "--rest-left",
        second / "rest_left.png",
        "--rest-right",
        second / "rest_right.png",
    ]
    code, text, err = run(capsys, *argv)
    assert code == 0, err
    with h5py.File(out) as f:
        assert f["xyz"].shape == (2, 4, 100, 3)
        assert list(f.attrs["trial_left"]) == [str(small / "left"), str(second / "left")]
    k = tmp_path / "k.h5"
    code, text, err = run(capsys, "koopman", out, "--out", k)
    assert code == 0, err
    assert "trial 0" in text and "trial 1" in text
    code, _, err = run(
        capsys, *_track_argv(small, tmp_path / "bad.h5")[:-1], "--left", second / "left"
    )
    assert code == 2 and "once per trial" in err
