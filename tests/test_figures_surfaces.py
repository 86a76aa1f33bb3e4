"""The §3 surface figures as objects (issue 19): the equilibrium surfaces closed at the fold with the
saddle-node curve drawn where the branches meet (Figs 3.6, 3.7), the folds map's discrete colour bar,
the stability surfaces with their crossing of Re r = 0 and, for two branches, the line where they
meet (Figs 3.8, 3.9), and the 4-D slices. Each figure passes `assert_clean` and its marked features
are checked against the result's own numbers."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from figure_checks import assert_clean  # noqa: E402

from hosejax.plots import slices, surfaces  # noqa: E402
from hosejax.spec import PlotSpec  # noqa: E402

ROOT = Path(__file__).parents[1]


def _run(folder: Path, name: str, text: str) -> Path:
    from hosejax.sweep.config import load_config
    from hosejax.sweep.runner import run_sweep

    config = folder / f"{name}.yaml"
    config.write_text(text + f"\noutput: {folder / (name + '.h5')}\n")
    run_sweep(load_config(config))
    return folder / f"{name}.h5"


@pytest.fixture(scope="module")
def surface_result(tmp_path_factory):
    """Fig 3.6's sweep on 41 x 31 points (u0 x xi), with stability and folds along u0."""
    text = (ROOT / "configs" / "fig3_6.yaml").read_text()
    text = text.replace("num: 200", "num: 41").replace("num: 150", "num: 31")
    text = text.replace("xi: {start: 0.01", "xi: {start: 0.0")  # Fig 3.8's xi range
    return _run(tmp_path_factory.mktemp("surface"), "fig3_6", text)


@pytest.fixture(scope="module")
def slices_result(tmp_path_factory):
    """The 4-D sweep (u0, xi, rho, F1) on 8 x 8 x 5 x 5 points."""
    text = (ROOT / "configs" / "surface4d.yaml").read_text()
    text = re.sub(r"(u0|xi): \{(.*)num: 32\}", r"\1: {\2num: 8}", text)
    text = re.sub(r"(rho|F1): \{(.*)num: 32\}", r"\1: {\2num: 5}", text)
    return _run(tmp_path_factory.mktemp("slices"), "surface4d", text)


@pytest.fixture(autouse=True)
def _close():
    yield
    plt.close("all")


def _open(path):
    from hosejax.sweep.results import open_result

    return open_result(path)


def _gid_lines(ax, prefix):
    return [line for line in ax.get_lines() if (line.get_gid() or "").startswith(prefix)]


def test_equilibrium_surface_ends_on_the_fold_curve_drawn_from_the_result(surface_result):
    with _open(surface_result) as result:
        fig = surfaces.equilibrium_surface(result, PlotSpec(title="Fig 3.6"))
        assert_clean(fig)
        ax = fig.axes[0]
        assert "[m/s]" in ax.get_xlabel() and "[N]" in ax.get_ylabel()
        folds = result.file["fold_u0"][...]
        fx = result.file["fold_u0_x"][...]
        xi = result.axis("xi")
        u0 = result.axis("u0")
        x = result.file["x_eq"][...]
        # the saddle-node curve in 3-D: at each xi, the result's fold value and its double root
        (line,) = _gid_lines(ax, "fold_u0_0")
        xs, ys, zs = (np.asarray(a, float) for a in line.get_data_3d())
        ok = np.isfinite(folds[:, 0])
        assert ok.sum() >= 10
        np.testing.assert_allclose(xs[ok], folds[ok, 0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(ys[ok], xi[ok], rtol=0, atol=1e-9)
        np.testing.assert_allclose(zs[ok], fx[ok, 0], rtol=0, atol=1e-9)
        assert "branches 2 and 3 meet" in line.get_label()
        # the legend: one entry per drawn branch surface and the fold curve, each drawn by that label
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        # (with each branch's stability from the result's `stable`: 2 stable, 3 unstable there)
        stable = result.file["stable"][...]
        assert labels[:4] == [
            "branch 0 ($x_0 = 0$), stable in part",
            "branch 1, stable in part",
            "branch 2" + (", stable" if (stable[..., 2] != 0).all() else ""),
            "branch 3" + (", unstable" if (stable[..., 3] != 1).all() else ""),
        ]
        assert labels[-1] == line.get_label()
        drawn = {c.get_label() for c in ax.collections}
        assert set(labels[:4]) <= drawn
        # where branches 0 and 1 exchange stability: once, on x0 = 0, where Re r1 changes sign
        exchange = _gid_lines(ax, "exchange_")
        assert exchange and labels[4] == exchange[0].get_label()
        assert "branches 0 and 1 exchange stability" in labels[4]
        pts = np.concatenate([np.column_stack(c.get_data_3d()[:2]) for c in exchange])
        assert all(np.all(np.asarray(c.get_data_3d()[2]) == 0) for c in exchange)
        eig = result.file["eig_re"][...]
        assert _changes_sign_nearby(u0, xi, eig[..., 0, 0], pts).all()
        assert _changes_sign_nearby(u0, xi, eig[..., 1, 0], pts).all()
        # branches 2 and 3, born at the fold, end on it: each closed column starts at the fold point
        # (no grid cell straddles the fold) and keeps the computed values in between
        for b in (2, 3):
            U, Z, closed = surfaces.close_at_folds(u0, x[..., b], folds, fx)
            assert closed >= 10
            for j in np.flatnonzero(np.isfinite(x[:, :, b]).any(axis=0)):
                if not np.isfinite(folds[j, 0]):
                    continue
                assert U[0, j] == folds[j, 0] and Z[0, j] == fx[j, 0]
                assert np.all(np.diff(U[:, j]) >= 0) and U[-1, j] == u0[-1]
                known = np.append(x[:, j, b], fx[j, 0])
                lo, hi = np.nanmin(known) - 1e-12, np.nanmax(known) + 1e-12
                assert np.all((Z[:, j] >= lo) & (Z[:, j] <= hi))
        # the title writes the fixed parameters in mathtext with units
        title = ax.get_title()
        assert r"$\rho = 11$ kg/m$^{3}$" in title and "rho=" not in title


def test_folds_map_colour_bar_offers_only_the_counts_present(surface_result):
    with _open(surface_result) as result:
        fig = surfaces.fold_map(result, PlotSpec(title="Fig 3.6"))
        assert_clean(fig)
        x = result.file["x_eq"][...]
        counts = np.unique(np.isfinite(x[..., 1:]).sum(axis=-1))
        cbar = fig.axes[0].collections[0].colorbar
        np.testing.assert_array_equal(cbar.get_ticks(), counts)
        assert [t.get_text() for t in cbar.ax.get_yticklabels()] == [str(k) for k in counts]
        assert len(counts) < 4  # (a count that never occurs would have had its tick)
        (line,) = _gid_lines(fig.axes[0], "fold_u0_0")
        np.testing.assert_allclose(line.get_xdata(), result.file["fold_u0"][:, 0], atol=1e-9)
        # the curve is named beside it with the double root at the folds (no legend over the map)
        fx = result.file["fold_u0_x"][:, 0]
        fx = fx[np.isfinite(fx)]
        (note,) = fig.axes[0].texts
        assert note.get_text().startswith("saddle-node curve")
        assert f"{fx.min():.2f}" in note.get_text() and f"{fx.max():.2f}" in note.get_text()
        assert fig.axes[0].get_legend() is None


def _changes_sign_nearby(v0, v1, Z, pts) -> np.ndarray:
    """For each point (x, y): does Z change sign on the grid cell that holds it (its four corners;
    a point on a cell's edge: the cells on either side)?"""
    out = []
    for px, py in pts:
        i0 = int(np.clip(np.searchsorted(v0, px - 1e-12), 1, len(v0) - 1))
        i1 = int(np.clip(np.searchsorted(v0, px + 1e-12), 1, len(v0) - 1))
        j0 = int(np.clip(np.searchsorted(v1, py - 1e-12), 1, len(v1) - 1))
        j1 = int(np.clip(np.searchsorted(v1, py + 1e-12), 1, len(v1) - 1))
        block = Z[i0 - 1 : i1 + 1, j0 - 1 : j1 + 1]
        block = block[np.isfinite(block)]
        out.append(block.size > 0 and block.min() <= 0 <= block.max())
    return np.asarray(out)


def test_stability_surface_marks_where_the_larger_root_crosses_zero(surface_result):
    with _open(surface_result) as result:
        fig = surfaces.stability_surface(result, PlotSpec(branches=(1,), title="Fig 3.8"))
        assert_clean(fig)
        ax = fig.axes[0]
        eig = result.file["eig_re"][...]
        u0, xi = result.axis("u0"), result.axis("xi")
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        r1 = "branch 1: Re of the larger root $r_1$"
        r2 = "branch 1: Re of the smaller root $r_2$"
        assert r1 in labels and r2 in labels
        surf = {c.get_label(): c for c in ax.collections}
        assert surf[r1].get_facecolor()[0][:3].tolist() != surf[r2].get_facecolor()[0][:3].tolist()
        crossing = _gid_lines(ax, "crossing_1")
        assert crossing
        pts = np.concatenate([np.column_stack(c.get_data_3d()[:2]) for c in crossing])
        zs = np.concatenate([c.get_data_3d()[2] for c in crossing])
        assert np.all(zs == 0)  # on the plane Re r = 0
        assert len(pts) > 20
        # where the result's Re r1 of branch 1 changes sign, within one grid cell
        assert _changes_sign_nearby(u0, xi, eig[..., 1, 0], pts).all()
        # and it spans the xi range: the boundary runs across the whole figure (Fig 3.8)
        assert pts[:, 1].min() <= xi[1] and pts[:, 1].max() >= xi[-2]
        # and nowhere else: every sign change along u0 is within one cell of the curve
        for j in range(0, len(xi), 5):
            flips = np.flatnonzero(np.diff(np.sign(eig[:, j, 1, 0])) != 0)
            for i in flips:
                near = np.abs(pts[:, 1] - xi[j]) <= (xi[1] - xi[0]) + 1e-12
                assert np.any(np.abs(pts[near, 0] - u0[i]) <= 2 * (u0[1] - u0[0]))


def test_two_stability_surfaces_meet_in_a_line_inside_the_plane(surface_result):
    with _open(surface_result) as result:
        fig = surfaces.stability_surface(result, PlotSpec(branches=(0, 1), title="Fig 3.9"))
        assert_clean(fig)
        ax = fig.axes[0]
        meet = _gid_lines(ax, "meet_0_1")
        assert meet
        assert "inside the plane Re $r = 0$" in meet[0].get_label()
        pts = np.concatenate([np.column_stack(c.get_data_3d()[:2]) for c in meet])
        assert all(np.all(np.asarray(c.get_data_3d()[2]) == 0) for c in meet)
        u0, xi = result.axis("u0"), result.axis("xi")
        x = result.file["x_eq"][...]
        eig = result.file["eig_re"][...]
        # where branch 1 crosses x0 = 0, and where both larger roots change sign
        assert _changes_sign_nearby(u0, xi, x[..., 1], pts).all()
        assert _changes_sign_nearby(u0, xi, eig[..., 0, 0], pts).all()
        assert _changes_sign_nearby(u0, xi, eig[..., 1, 0], pts).all()
        # the two branches' roots are told apart in the legend, four surfaces and the plane
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert sum("Re of the" in t for t in labels) == 4
        assert labels[0] == "the plane Re $r = 0$"


def test_slices_titles_units_and_integer_count_ticks(slices_result):
    with _open(slices_result) as result:
        figs = slices.slices(result, PlotSpec(title="4-D slices"), "surface4d")
        assert set(figs) == {"stable", "largest_stable"}
        for fig in figs.values():
            assert_clean(fig)
            panels = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
            panels = [ax for ax in panels if not hasattr(ax, "_colorbar")]
            assert len(panels) == 9
            for ax in panels:
                title = ax.get_title()
                assert re.fullmatch(
                    r"\$\\rho = [0-9.]+\$ kg/m\$\^\{3\}\$, \$F_1 = [0-9.]+\$ m\$\^\{2\}\$", title
                ), title
                assert "[m/s]" in ax.get_xlabel() and "[N]" in ax.get_ylabel()
        stable = result.file["stable"][...]
        counts = (stable == 1).sum(axis=-1)
        picks = slices._picks(5)
        present = np.unique(counts[:, :, picks][:, :, :, picks])
        fig = figs["stable"]
        cbar = next(ax._colorbar for ax in fig.axes if hasattr(ax, "_colorbar"))
        np.testing.assert_array_equal(cbar.get_ticks(), present)
        assert all(float(t).is_integer() for t in cbar.get_ticks())


def test_a_surface_with_one_value_on_an_axis_draws(tmp_path):
    """A 2-axis sweep with one value of xi: the surfaces have no cell, so no Re r = 0 curve, and
    nothing fails (contour_lines needs a 2 x 2 grid)."""
    import hosejax.plots
    from hosejax.sweep.results import open_result

    grid = "grid:\n  u0: {start: 0.01, stop: 1.0, num: 20}\n  xi: {values: [1.0]}\n"
    path = _run(tmp_path, "thin", f"model: tube3\n{grid}compute: [equilibria, stability]")
    assert surfaces.contour_lines(np.zeros((20, 1)), np.zeros((20, 1)), np.ones((20, 1))) == []
    with open_result(path) as result:
        figs = hosejax.plots.result_figures(result)
    assert list(figs) == ["thin"]
    for fig in figs.values():
        plt.close(fig)


def test_a_figure_that_fails_leaves_no_figure_open(tmp_path, monkeypatch):
    import hosejax.plots
    from hosejax.sweep.results import open_result

    grid = "grid:\n  u0: {start: 0.01, stop: 1.0, num: 6}\n  xi: {start: 1, stop: 5, num: 5}\n"
    path = _run(tmp_path, "fails", f"model: tube3\n{grid}compute: [equilibria, stability]")

    def half_drawn(result, spec):
        plt.figure()
        raise RuntimeError("drawing failed")

    monkeypatch.setattr(surfaces, "stability_surface", half_drawn)
    before = set(plt.get_fignums())
    with open_result(path) as result, pytest.raises(RuntimeError, match="drawing failed"):
        hosejax.plots.result_figures(result)
    assert set(plt.get_fignums()) == before
