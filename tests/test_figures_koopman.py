"""The Koopman figures (thesis Figs 5.9-5.11) from their `Figure` objects: each passes `assert_clean`, and
on a synthetic experiment (a tube rotating rigidly at a known rate, plus camera noise) the highlighted
leading modes are exactly the rotation's (its eigenvalue's angle = rate x dt, |lambda| = 1), no noise
mode is highlighted, a real eigenvalue is never called a pair, and a dimensionless time is never
labelled in Hz."""

from __future__ import annotations

import sys
import types
from pathlib import Path

import h5py
import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from figure_checks import assert_clean  # noqa: E402

RATE = 0.5  # rad/s, the rotation (as `make run`'s synthetic experiment)
DT = 1.0  # s between frames (§5.5.2)
FRAMES = 69


def _snapshot_file(path: Path, xyz: np.ndarray, dt: float, time_unit: str = "s") -> Path:
    from resultfiles import snapshot_file

    return snapshot_file(path, xyz, dt, angle_deg=30.0, time_unit=time_unit)


def _rotating_tube(rng, frames=FRAMES, points=60, rate=RATE, dt=DT, noise=0.5):
    """(1, frame, point, xyz): a tube hanging 400 px from a fixed top, bent into one quarter sine wave
    of 20 px, rotating rigidly about the vertical at `rate`, plus Gaussian camera noise."""
    z = np.linspace(0.0, 400.0, points)
    r = 20.0 * np.sin(np.pi * z / 800.0)
    t = dt * np.arange(frames)[:, None]
    xyz = np.stack(
        [
            r * np.cos(rate * t + 0.3),
            r * np.sin(rate * t + 0.3),
            np.broadcast_to(z, (frames, points)),
        ],
        axis=-1,
    )
    return (xyz + noise * rng.normal(size=xyz.shape))[None]


def _koopman(tmp: Path, xyz, dt):
    from hosejax.koopman.dmd import DMDSettings
    from hosejax.koopman.files import analyse, write_koopman

    snaps = _snapshot_file(tmp / "snapshots.h5", xyz, dt)
    settings = DMDSettings("svd")  # untruncated, as `make run`: noise modes and all
    a = analyse(snaps, settings)
    out = write_koopman(tmp / "koopman.h5", a, settings)
    return snaps, out, a, settings


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    """The rotating tube's koopman.h5, its figures and the analysis."""
    import hosejax.plots

    tmp = tmp_path_factory.mktemp("synthetic")
    snaps, out, a, settings = _koopman(tmp, _rotating_tube(np.random.default_rng(5)), DT)
    figs = hosejax.plots.figures(out)
    yield types.SimpleNamespace(path=out, snaps=snaps, figs=figs, a=a, settings=settings)
    for fig in figs.values():
        plt.close(fig)


def _highlighted(ax) -> dict:
    """mode number -> the line the figure highlights it with ("mode j ..." labels)."""
    return {
        int(line.get_label().split()[1].rstrip(":")): line
        for line in ax.get_lines()
        if line.get_label().startswith("mode ")
    }


def _eig(path):
    with h5py.File(path) as f:
        return f["eig_re"][0] + 1j * f["eig_im"][0], f["mode_norm"][0], int(f["mean_mode"][0])


def _rotation(path):
    """The rotation's mode, found independently: the eigenvalue nearest e^{i rate dt}."""
    eig, _, _ = _eig(path)
    return int(np.nanargmin(np.abs(eig - np.exp(1j * RATE * DT))))


def test_the_synthetic_experiment_has_noise_modes_to_reject(synthetic):
    """The test below can fail: besides the mean and the rotation, the analysis finds large noise
    modes (top four by norm, as the thesis chose, would highlight them)."""
    eig, norms, mean = _eig(synthetic.path)
    rot = _rotation(synthetic.path)
    others = [
        j
        for j in np.argsort(-np.nan_to_num(norms, nan=-1))
        if j != mean and abs(eig[j] - eig[rot]) > 1e-9 and abs(eig[j] - np.conj(eig[rot])) > 1e-9
    ]
    assert len(others) >= 6
    assert all(abs(abs(eig[j]) - 1) > 1e-2 for j in others[:3])  # the largest are decaying noise


@pytest.mark.parametrize("kind", ["eigenvalues", "modes", "spectrum"])
def test_each_figure_is_clean(synthetic, kind):
    assert_clean(synthetic.figs[f"koopman_{kind}"])


def test_the_highlighted_modes_are_exactly_the_rotations(synthetic):
    eig, norms, mean = _eig(synthetic.path)
    rot = _rotation(synthetic.path)
    lam = eig[rot]
    # the rotation, recovered: its angle is rate x dt and its amplitude neither grows nor decays
    assert abs(abs(np.angle(lam)) - RATE * DT) < 1e-3
    assert abs(abs(lam) - 1) < 1e-3
    figs = synthetic.figs
    ev = _highlighted(figs["koopman_eigenvalues"].axes[0])
    sp = _highlighted(figs["koopman_spectrum"].axes[0])
    md = _highlighted(figs["koopman_modes"].axes[0])
    assert list(ev) == list(sp) == list(md) == [rot]  # one mode: the rotation; no noise mode
    # Fig 5.9 draws the eigenvalue and its conjugate, at angle +-rate dt
    pts = np.asarray(ev[rot].get_xdata()) + 1j * np.asarray(ev[rot].get_ydata())
    np.testing.assert_allclose(sorted(np.angle(pts)), [-RATE * DT, RATE * DT], atol=1e-3)
    assert "conjugate" in ev[rot].get_label()
    # Fig 5.11 marks it at f = rate / 2 pi Hz (the time is in s), at its norm
    x, y = sp[rot].get_xdata()[0], sp[rot].get_ydata()[0]
    assert abs(x - RATE / (2 * np.pi)) < 1e-3 / (2 * np.pi) and y == pytest.approx(norms[rot])
    assert "[Hz]" in figs["koopman_spectrum"].axes[0].get_xlabel()
    # Fig 5.10 draws the rotation and the mean shape, nothing else
    labels = [line.get_label() for line in figs["koopman_modes"].axes[0].get_lines()]
    assert len(labels) == 2 and labels[1].startswith("mean shape")
    # ... and says that fewer than four pass
    texts = " ".join(t.get_text() for t in figs["koopman_modes"].texts)
    assert "1 mode passes (fewer than 4)" in texts


def test_the_mode_shape_is_the_rotations_deflection(synthetic):
    """Fig 5.10's curve: the mean shape plus 2 Re(b v) of the pair, the tube's deflection at the
    first frame: 20 sin(pi z / 800) px, along the direction 0.3 rad (within the noise, which the
    amplitudes, fitted to the first frame, share)."""
    line = _highlighted(synthetic.figs["koopman_modes"].axes[0])[_rotation(synthetic.path)]
    x, y, z = (np.asarray(v) for v in line.get_data_3d())
    r = 20.0 * np.sin(np.pi * z / 800.0)
    np.testing.assert_allclose(np.hypot(x, y), r, atol=1.0)
    far = z > 200
    np.testing.assert_allclose(np.arctan2(y[far], x[far]), 0.3, atol=0.1)


def test_the_command_summary_prints_the_same_modes(synthetic, capsys):
    from hosejax.cli.koopman import koopman_record, print_summary

    print_summary(synthetic.a, synthetic.settings, synthetic.path)
    text = capsys.readouterr().out
    printed = [int(line.split()[1].rstrip(":")) for line in text.splitlines() if "mode " in line
               and line.strip().startswith("mode")]  # fmt: skip
    assert printed == [_rotation(synthetic.path)]
    record = koopman_record(synthetic.a, synthetic.settings, synthetic.path)
    assert [m["mode"] for m in record["trials"][0]["leading_modes"]] == printed


def _hand_made(path: Path, frames: int, dt: float = 0.1, time_units: str | None = None) -> Path:
    """A koopman.h5 of 7 modes: the mean, a persistent pair (0.4 rad per step), a persistent real
    eigenvalue, a large decaying pair and a small persistent pair."""
    eig = np.array(
        [1.0, np.exp(0.4j), np.exp(-0.4j), 0.9995, 0.6 * np.exp(1j), 0.6 * np.exp(-1j), 0.9999]
    )
    norms = np.array([100.0, 10.0, 10.0, 5.0, 8.0, 8.0, 0.01])
    npoint, nmode = 10, len(eig)
    z = np.linspace(0, 90, npoint)
    mode = np.zeros((1, 3, npoint, nmode), complex)
    mode[0, 0] = np.sin(z / 60)[:, None]  # every mode bends the same way: only the scale differs
    mean_shape = np.zeros((1, 3, npoint))
    mean_shape[0, 2] = z
    with h5py.File(path, "w") as f:
        f.attrs["hosejax_kind"] = "koopman"
        f.attrs["dt"] = dt
        f.attrs["units"] = "px"
        f.attrs["method"] = "svd"
        f.attrs["frames"] = frames
        if time_units is not None:
            f.attrs["time_units"] = time_units
        f["eig_re"], f["eig_im"] = eig.real[None], eig.imag[None]
        f["mode_norm"] = norms[None]
        f["frequency"] = (np.angle(eig) / (2 * np.pi * dt))[None]
        f["amplitude_re"], f["amplitude_im"] = np.ones((1, nmode)), np.zeros((1, nmode))
        f["mode_re"], f["mode_im"] = mode.real, mode.imag
        f["mean_shape"] = mean_shape
        f["mean_mode"] = np.array([0])
    return path


def test_a_real_eigenvalue_is_its_own_mode_not_a_pair(tmp_path):
    import hosejax.plots

    figs = hosejax.plots.figures(_hand_made(tmp_path / "k.h5", frames=50))
    try:
        for fig in figs.values():
            assert_clean(fig)
        ev = _highlighted(figs["k_eigenvalues"].axes[0])
        assert list(ev) == [1, 3]  # the pair and the real mode; not the decaying, not the small
        assert len(ev[1].get_xdata()) == 2 and "conjugate" in ev[1].get_label()
        assert len(ev[3].get_xdata()) == 1
        assert "conjugate" not in ev[3].get_label() and "pair" not in ev[3].get_label()
        assert "real" in ev[3].get_label()
        md = _highlighted(figs["k_modes"].axes[0])
        x1, x3 = (np.asarray(md[j].get_data_3d()[0]) for j in (1, 3))
        expected = np.sin(np.linspace(0, 90, 10) / 60)
        np.testing.assert_allclose(x1, 2 * expected, atol=1e-12)  # a pair: 2 Re(b v)
        np.testing.assert_allclose(x3, expected, atol=1e-12)  # a real mode: Re(b v) once
    finally:
        for fig in figs.values():
            plt.close(fig)


def test_a_dimensionless_time_is_not_labelled_in_hz(tmp_path):
    import hosejax.plots

    figs = hosejax.plots.figures(_hand_made(tmp_path / "k.h5", 50, dt=0.025, time_units="1"))
    try:
        spectrum = figs["k_spectrum"]
        assert_clean(spectrum)
        ax = spectrum.axes[0]
        bottom = ax.get_xlabel()
        top = [c for c in ax.child_axes if c.get_xlabel()][0].get_xlabel()
        for label in (bottom, top):
            assert "Hz" not in label and "/s" not in label and "[s" not in label
        assert r"$\omega" in bottom and r"per unit $\tau$" in bottom
        texts = [t.get_text() for t in ax.get_legend().get_texts()] + [
            t.get_text() for t in ax.texts
        ]
        assert texts and not any("Hz" in t or "rad/s" in t for t in texts)
        # the leading pair at omega = 0.4 / dt per unit tau on the bottom axis
        x = _highlighted(ax)[1].get_xdata()[0]
        assert x == pytest.approx(0.4 / 0.025)
        for name in ("k_eigenvalues", "k_modes"):
            labels = [line.get_label() for line in figs[name].axes[0].get_lines()]
            assert not any("Hz" in t or "rad/s" in t for t in labels)
    finally:
        for fig in figs.values():
            plt.close(fig)


@pytest.mark.parametrize("unit", ["s", "1"])
def test_the_time_unit_goes_from_the_snapshots_to_the_koopman_file_and_its_labels(tmp_path, unit):
    """`hosejax track --time-unit` (here `Snapshots.time_unit`) is recorded in the snapshot file, carried
    into koopman.h5 and read back by the figures; a file without it (written before) is in s."""
    import hosejax.plots
    from hosejax.camera.pipeline import read_snapshots
    from hosejax.koopman.dmd import DMDSettings
    from hosejax.koopman.files import analyse, write_koopman
    from hosejax.plots.koopman import time_unit

    plain = _snapshot_file(tmp_path / "plain.h5", _rotating_tube(np.random.default_rng(2)), DT)
    assert read_snapshots(plain)["time_units"] == "s"
    with h5py.File(plain, "a") as f:  # an older file: no attribute, the time coordinate in s
        del f.attrs["time_units"]
    assert read_snapshots(plain)["time_units"] == "s"
    snaps = _snapshot_file(
        tmp_path / "snapshots.h5", _rotating_tube(np.random.default_rng(2)), DT, time_unit=unit
    )
    with h5py.File(snaps) as f:
        assert f.attrs["time_units"] == unit and f["time"].attrs["units"] == unit
    settings = DMDSettings("svd")
    out = write_koopman(tmp_path / "koopman.h5", analyse(snaps, settings), settings)
    with h5py.File(out) as f:
        assert f.attrs["time_units"] == unit
    assert time_unit(out) == unit
    figs = hosejax.plots.figures(out)
    try:
        label = figs["koopman_spectrum"].axes[0].get_xlabel()
        assert ("Hz" in label) == (unit == "s")
    finally:
        for fig in figs.values():
            plt.close(fig)


def test_leading_modes_criterion_boundaries():
    """The documented criterion: |lambda|^(m-1) in [1/2, 2] and norm >= 2% of the largest non-mean
    mode; a conjugate pair counted once; at most k."""
    from hosejax.koopman.results import leading_modes

    m = 51
    edge = 2.0 ** (1 / (m - 1))
    eig = np.array([1.0, 0.999 * edge**-1, 1.001 / edge, 1.001 * edge, 0.999 * edge, 0.5, 0.99])
    norms = np.array([1e3, 50.0, 40.0, 30.0, 20.0, 60.0, 0.5])
    # 1: decays by more than 2 (out); 2: just inside; 3: grows by more than 2 (out); 4: just inside;
    # 5: large but decaying (out; it sets the norm scale, 60); 6: persistent but 0.5 < 2% of 60 (out)
    assert leading_modes(eig, norms, 0, frames=m) == [2, 4]
    assert leading_modes(eig, norms, 0, 1, frames=m) == [2]
    pair = np.array([1.0, np.exp(0.2j), np.exp(-0.2j), 1.0 * np.exp(0.9j), np.exp(-0.9j)])
    assert leading_modes(pair, np.array([9.0, 5, 5, 4, 4]), 0, frames=m) == [1, 3]
    assert leading_modes(np.array([1.0]), np.array([3.0]), 0) == []


def test_a_time_unit_of_more_than_one_word_is_refused():
    from hosejax.camera.pipeline import CameraError, track

    with pytest.raises(CameraError, match="--time-unit must be one word"):
        track([], 1.0, time_unit="per second")


def test_the_record_length_and_the_time_unit_are_in_the_files_and_the_json(synthetic):
    """koopman.h5 records m (the leading-mode test does not depend on finding the snapshot file
    again) and the JSON summary names its time unit; for a dimensionless one its keys carry no s/Hz."""
    from hosejax.cli.koopman import koopman_record

    with h5py.File(synthetic.path) as f:
        assert int(f.attrs["frames"]) == FRAMES and f.attrs["time_units"] == "s"
        assert "nyquist_hz" in f.attrs
    seconds = koopman_record(synthetic.a, synthetic.settings, synthetic.path)
    assert seconds["time_unit"] == "s"
    assert set(seconds["trials"][0]["leading_modes"][0]) >= {"omega_rad_s", "frequency_hz"}
    tau = koopman_record({**synthetic.a, "time_units": "1"}, synthetic.settings, synthetic.path)
    (mode,) = tau["trials"][0]["leading_modes"]
    assert tau["time_unit"] == "1" and {"omega", "frequency", "growth"} <= set(mode)
    assert not any(k.endswith(("_hz", "_s")) for k in mode)
    assert mode["omega"] == seconds["trials"][0]["leading_modes"][0]["omega_rad_s"]
