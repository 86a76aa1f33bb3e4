"""The §3 line figures as objects (issue 19): Fig 3.1 (trajectories) and Figs 3.2-3.5 (equilibria, and
equilibria with Re r). Each is drawn from a small result and checked with `assert_clean` and against
numbers found independently of the plotting code: the fold of the result and of the thesis
(u0 = 0.300895), the transcritical crossing (the constant term of the cubic (3.45) vanishes), the
true characteristic roots between the drawn samples (`tube3.analyze`)."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
from figure_checks import assert_clean  # noqa: E402
from scipy.optimize import brentq  # noqa: E402

from hosejax.models.tube3 import equations as tube3  # noqa: E402
from hosejax.models.tube3.params import THESIS_DEFAULTS, Tube3Params  # noqa: E402

ROOT = Path(__file__).parents[1]
THESIS_FOLD_U0 = 0.300895  # §3.3.1, from (3.48)


def _run(folder: Path, stem: str, edits: dict) -> Path:
    from hosejax.sweep.config import load_config
    from hosejax.sweep.runner import run_sweep

    text = (ROOT / "configs" / f"{stem}.yaml").read_text()
    for old, new in edits.items():
        assert old in text, old
        text = text.replace(old, new)
    out = folder / f"{stem}.h5"
    config = folder / f"{stem}.yaml"
    config.write_text(text + f"\noutput: {out}\n")
    run_sweep(load_config(config))
    return out


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    folder = tmp_path_factory.mktemp("lines")
    return {
        "fig3_1": _run(
            folder, "fig3_1", {"num: 501": "num: 101", "num: 36": "num: 8", "t1: 5.0": "t1: 3.0"}
        ),
        "fig3_2": _run(folder, "fig3_2", {"num: 2001": "num: 201"}),
        "fig3_3": _run(folder, "fig3_3", {"num: 1000": "num: 121"}),
        # Fig 3.5 near its fold, 0.1 N apart as in the shipped config: the roots of branch 2 split
        # from a complex pair between two samples, and branches 2 and 3 end at the fold
        "fig3_5": _run(
            folder,
            "fig3_5",
            {"xi: {start: 0.01, stop: 150.0, num: 1500}": "xi: {start: 10.0, stop: 11.5, num: 16}"},
        ),
    }


@pytest.fixture(autouse=True)
def _close():
    yield
    plt.close("all")


def _figure(path):
    import hosejax.plots

    figs = hosejax.plots.figures(path)
    assert len(figs) == 1
    return next(iter(figs.values()))


def _legend_labels(ax):
    legend = ax.get_legend()
    return [t.get_text() for t in legend.get_texts()] if legend else []


def _drawn(ax):
    """Labels of the panel's artists that draw a finite point."""
    out = set()
    for line in ax.get_lines():
        xy = np.asarray(line.get_xydata(), float)
        if np.isfinite(xy).all(axis=1).any():
            out.add(line.get_label())
    for coll in ax.collections:
        xy = np.asarray(coll.get_offsets(), float).reshape(-1, 2)
        if np.isfinite(xy).all(axis=1).any():
            out.add(coll.get_label())
    return out


def _fold(path, axis):
    import h5py

    with h5py.File(path) as f:
        folds = f[f"fold_{axis}"][...]
        fx = f[f"fold_{axis}_x"][...]
    ok = np.isfinite(folds)
    return folds[ok], fx[ok]


def _params(**values):
    return Tube3Params(**dict(THESIS_DEFAULTS, **values))


def _transcritical_u0() -> float:
    """x = 0 exchanges stability where the constant term of the cubic (3.45) vanishes."""

    def a0(u0):
        return float(tube3.cubic_coefficient_terms(_params(u0=u0))[3])

    return brentq(a0, 0.05, 0.25, xtol=1e-14)


# ---- Fig 3.2 ---------------------------------------------------------------------------------------


def test_fig3_2_marks_the_fold_with_its_value(results):
    fig = _figure(results["fig3_2"])
    assert_clean(fig)
    (ax,) = fig.axes
    assert "m/s" in ax.get_xlabel() and "u_0" in ax.get_xlabel()
    fold_line = [line for line in ax.get_lines() if line.get_label() == "saddle-node"]
    assert len(fold_line) == 1
    folds, fx = _fold(results["fig3_2"], "u0")
    marked = np.asarray(fold_line[0].get_xdata(), float)
    np.testing.assert_allclose(marked, folds, rtol=0, atol=1e-12)
    assert abs(marked[0] - THESIS_FOLD_U0) < 1e-6
    np.testing.assert_allclose(fold_line[0].get_ydata(), fx, atol=1e-12)
    notes = [t.get_text() for t in ax.texts]
    assert any("0.300895" in t and "m/s" in t for t in notes), notes
    assert set(_legend_labels(ax)) <= _drawn(ax)
    # the two branches that merge end on the fold point
    for label in ("branch 2", "branch 3"):
        (line,) = [ln for ln in ax.get_lines() if ln.get_label() == label]
        xy = np.asarray(line.get_xydata(), float)
        assert np.nanmin(np.hypot(xy[:, 0] - folds[0], xy[:, 1] - fx[0])) < 1e-12


def test_a_fold_is_estimated_from_the_samples_without_folds(tmp_path):
    fig = _figure(
        _run(
            tmp_path,
            "fig3_2",
            {"num: 2001": "num: 401", "compute: [equilibria, folds]": "compute: [equilibria]"},
        )
    )
    assert_clean(fig)
    (fold_line,) = [ln for ln in fig.axes[0].get_lines() if ln.get_label() == "saddle-node"]
    assert abs(fold_line.get_xdata()[0] - THESIS_FOLD_U0) < 1e-4  # 0.005 apart: second order


# ---- Fig 3.3 ---------------------------------------------------------------------------------------


def test_fig3_3_legends_are_what_is_drawn_and_the_crossing_is_marked(results):
    fig = _figure(results["fig3_3"])
    assert_clean(fig)
    eq, stab = fig.axes
    for ax in (eq, stab):
        labels = _legend_labels(ax)
        assert labels and set(labels) <= _drawn(ax)
        assert "m/s" in ax.get_xlabel()
    assert "branch 3, stable" not in _legend_labels(eq)  # branch 3 is never stable here
    assert "branch 2, unstable" not in _legend_labels(eq)
    title = stab.get_legend().get_title().get_text()
    assert "solid" in title and "larger" in title and "dotted" in title and "smaller" in title
    # the exchange of stability at x = 0 on both panels, at the closed-form value
    expected = _transcritical_u0()
    assert abs(expected - 0.1213828827) < 1e-8
    for ax in (eq, stab):
        (marks,) = [c for c in ax.collections if "exchanges stability" in c.get_label()]
        xy = np.asarray(marks.get_offsets(), float)
        assert xy.shape == (1, 2) and abs(xy[0, 0] - expected) < 1e-5 and xy[0, 1] == 0
    # the fold: on the equilibria at the result's value, and on Re r = 0
    folds, _ = _fold(results["fig3_3"], "u0")
    (fold_line,) = [ln for ln in eq.get_lines() if ln.get_label() == "saddle-node"]
    np.testing.assert_allclose(fold_line.get_xdata(), folds, atol=1e-12)
    (fold_marks,) = [c for c in stab.collections if c.get_label().startswith("saddle-node")]
    np.testing.assert_allclose(np.asarray(fold_marks.get_offsets()), [[folds[0], 0.0]], atol=1e-12)
    assert any("0.300895" in t.get_text() for t in eq.texts)
    assert [t.get_text() for t in fig.axes[0].texts if t.get_text().startswith("(")] == ["(a)"]


# ---- Fig 3.5 ---------------------------------------------------------------------------------------


def _root_lines(stab):
    """(branch, mode, xy) of the Re r lines: colour gives the branch, style the root."""
    from matplotlib.colors import to_hex

    from hosejax import drawing

    colours = {to_hex(drawing.color(b)): b for b in range(4)}
    out = []
    for line in stab.get_lines():
        colour = to_hex(line.get_color())
        if colour not in colours:  # the zero line
            continue
        mode = 0 if line.get_linestyle() == "-" else 1
        out.append((colours[colour], mode, np.asarray(line.get_xydata(), float)))
    return out


def test_fig3_5_root_lines_follow_the_roots_without_jumps(results):
    fig = _figure(results["fig3_5"])
    assert_clean(fig)
    eq, stab = fig.axes
    assert set(_legend_labels(stab)) <= _drawn(stab)
    lines = _root_lines(stab)
    assert len(lines) == 8
    segments = []
    for b, m, xy in lines:
        for (x0, y0), (x1, y1) in zip(xy[:-1], xy[1:], strict=True):
            if np.isfinite([x0, y0, x1, y1]).all():
                segments.append((b, m, x0, y0, x1, y1))
    assert segments
    # neighbouring drawn points: no jump larger than the fastest true motion between samples 0.1
    # apart here (branch 3's larger root, about 1.6); across the branch point of branch 2 the old
    # figure drew a 3.9 jump
    jumps = [abs(y1 - y0) for _, _, _, y0, _, y1 in segments]
    assert max(jumps) < 2.0, max(jumps)
    # and each segment follows the true root: its midpoint is near the root at the mid abscissa
    mids = np.array([0.5 * (s[2] + s[4]) for s in segments])
    truth = tube3.analyze_batch(_params(u0=1.0, xi=mids))
    eig = np.asarray(truth.eig_re)
    errors = [
        abs(0.5 * (y0 + y1) - eig[i, b, m]) for i, (b, m, _, y0, _, y1) in enumerate(segments)
    ]
    assert np.all(np.isfinite(errors)) and max(errors) < 0.6, max(errors)
    # the fold, on the equilibria and on Re r = 0
    folds, fx = _fold(results["fig3_5"], "xi")
    assert folds.size == 1 and abs(folds[0] - 11.0977) < 1e-4
    (fold_line,) = [ln for ln in eq.get_lines() if ln.get_label() == "saddle-node"]
    np.testing.assert_allclose(fold_line.get_xdata(), folds, atol=1e-12)
    assert any("11.0977" in t.get_text() and " N" in t.get_text() for t in eq.texts)
    # no line of branches 2 and 3 reaches past the fold
    for b, _, xy in lines:
        if b in (2, 3):
            drawn = xy[np.isfinite(xy[:, 1]), 0]
            assert drawn.max() <= folds[0] + 1e-12


def test_fig3_5_full_range_marks_the_exchange_at_the_thesis_value(tmp_path):
    fig = _figure(_run(tmp_path, "fig3_5", {"num: 1500": "num: 301"}))
    assert_clean(fig)
    eq, stab = fig.axes
    (marks,) = [c for c in eq.collections if "exchanges stability" in c.get_label()]
    xi = np.asarray(marks.get_offsets())[:, 0]
    assert xi.shape == (1,) and abs(xi[0] - 65.865) < 1e-2
    assert any("65.86" in t.get_text() for t in eq.texts)
    low, high = stab.get_ylim()  # every root in the frame (branch 3 was clipped)
    for _, _, xy in _root_lines(stab):
        y = xy[np.isfinite(xy[:, 1]), 1]
        assert y.min() >= low and y.max() <= high


# ---- Fig 3.1 ---------------------------------------------------------------------------------------


def test_fig3_1_trajectories_by_settled_branch(results):
    import h5py

    fig = _figure(results["fig3_1"])
    assert_clean(fig)
    (ax,) = fig.axes
    assert "tau" in ax.get_xlabel() and "dimensionless" in ax.get_xlabel()
    assert "dimensionless" in ax.get_ylabel()
    labels = _legend_labels(ax)
    assert labels and set(labels) <= _drawn(ax)
    with h5py.File(results["fig3_1"]) as f:
        settled = f["traj_settled_branch"][...]
        status = f["traj_status"][...]
    for b in sorted({int(b) for b in settled[status == 0] if b >= 0}):
        n = int(((settled == b) & (status == 0)).sum())
        (entry,) = [t for t in labels if t.startswith(f"settled on branch {b}")]
        assert entry.endswith(f"{n} run" + ("s" if n != 1 else ""))
    assert not any(t.startswith("settled on branch 3") for t in labels)  # never settled there
