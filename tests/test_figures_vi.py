"""The §1 figures (Figs 1.1-1.6, `hosejax.models.vi.plots`): one test per figure kind, on small runs of
the thesis's systems, checking the figure's content against the result file and closed forms."""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.colors import to_rgba  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from figure_checks import assert_clean, data_axes  # noqa: E402

from hosejax.models.vi import plots  # noqa: E402
from hosejax.sweep.config import load_config  # noqa: E402
from hosejax.sweep.results import open_result  # noqa: E402
from hosejax.sweep.runner import run_sweep  # noqa: E402

CONFIGS = {
    # Fig 1.1/1.2: the thesis's oscillator, h and initial condition, 200 steps (100 s: the zoom on
    # the first five periods, 31 s, is a part of it)
    "osc": """model: oscillator
params: {m: 1.0, k: 1.0}
integrate: {h: 0.5, steps: 200, x0: 0.0, v0: 1.0, schemes: [variational, euler], rolling_window: 20}
""",
    # Fig 1.3: explicit Euler on the circle as the thesis ran it (and the polar scheme beside it)
    "euler": """model: circle
params: {m: 1.0, k: 1.0, L: 0.0}
integrate: {h: 0.1, steps: 58, theta0: 0.0, omega0: 1.0, schemes: [euler, polar]}
""",
    # Figs 1.4/1.5: RK4 and the polar scheme, h = 0.5, the centred potential (RK4 wanders off the
    # circle in an annulus; the polar scheme's energy is constant to rounding)
    "rk4": """model: circle
params: {m: 1.0, k: 1.0, L: 0.0}
integrate: {h: 0.5, steps: 2400, theta0: 0.0, omega0: 1.0, schemes: [rk4, polar],
            rolling_window: 100}
""",
    # Fig 1.6: the potential centred at (1, 0), the polar scheme swings like a pendulum (and RK4,
    # beside it, blows up after about 100 steps)
    "pendulum": """model: circle
params: {m: 1.0, k: 1.0, L: 1.0}
integrate: {h: 0.5, steps: 2400, theta0: 0.0, omega0: 1.0, schemes: [polar, rk4],
            rolling_window: 100}
""",
}


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    folder = tmp_path_factory.mktemp("vi_figures")
    out = {}
    for name, text in CONFIGS.items():
        config = folder / f"{name}.yaml"
        config.write_text(f"name: {name}\n{text}output: {folder / name}.h5\n")
        run_sweep(load_config(config))
        out[name] = open_result(folder / f"{name}.h5")
    yield out
    for r in out.values():
        r.file.close()
    plt.close("all")


def _series(result, var):
    return {
        (s.decode() if isinstance(s, bytes) else str(s)): np.asarray(result.file[var][i])
        for i, s in enumerate(result.file["scheme"][...])
    }


def _independent_rolling_mean(series, window):
    """The trailing mean over `window` steps of the finite leading part, from cumulative sums."""
    n = int(np.argmin(np.isfinite(series))) if not np.isfinite(series).all() else series.size
    c = np.concatenate([[0.0], np.cumsum(series[:n])])
    return (c[window:] - c[:-window]) / window, n


def _line(ax, start):
    found = [ln for ln in ax.get_lines() if ln.get_label().startswith(start)]
    assert len(found) == 1, [ln.get_label() for ln in ax.get_lines()]
    return found[0]


def _legend_outside(fig, ax):
    fig.canvas.draw()
    assert ax.get_legend().get_window_extent().x0 >= ax.get_window_extent().x1


def test_oscillator_trajectory(results):
    """Fig 1.1: (a) the whole run and (b) its first five periods; no panel clips explicit Euler's
    growth (its limits hold every drawn point of the result), the VI's oscillation is resolved."""
    result = results["osc"]
    fig = plots.figure(result, kind="vi_trajectory")
    assert_clean(fig)
    axes = data_axes(fig)
    assert len(axes) == 2
    t = np.asarray(result.file["time"][...])
    x = _series(result, "vi_x")
    zoom = t <= 5 * 2 * np.pi * np.sqrt(1.0 / 1.0) + 1e-9  # m = k = 1
    for ax, keep in zip(axes, (np.ones(t.size, bool), zoom), strict=True):
        assert ax.get_xlabel().endswith("[s]") and ax.get_ylabel().endswith("[m]")
        lo, hi = ax.get_ylim()
        euler = x["euler"][keep]
        assert lo <= euler.min() and hi >= euler.max()  # no clipping
        assert lo <= x["variational"].min() and hi >= x["variational"].max()
        assert ax.get_yscale() == "symlog"  # Euler's 1.25^(n/2) growth beside the bounded VI
        assert ax.get_xlim() == pytest.approx((t[keep][0], t[keep][-1]))
        drawn = _line(ax, plots.SCHEME_LABELS["euler"])
        np.testing.assert_array_equal(drawn.get_ydata(), euler)
    # the zoom resolves each step: five periods of about 12.6 steps
    assert len(_line(axes[1], plots.SCHEME_LABELS["variational"]).get_xdata()) == zoom.sum() == 63
    # the legend (outside the panel) gives the amplitudes: the VI's bounded, Euler's closed form
    # |x| ~ (1 + h^2)^(n/2) |x_1|
    labels = [t.get_text() for t in axes[0].get_legend().get_texts()]
    vi_amp = np.max(np.abs(x["variational"]))
    assert any(f"{vi_amp:.2f}" in s and "(1.23)" in s for s in labels)
    assert 1.0 < vi_amp < 1.1
    assert np.max(np.abs(x["euler"])) > 1.25 ** (200 / 2) / 10
    _legend_outside(fig, axes[0])


def test_oscillator_energy(results):
    """Fig 1.2: (a) every scheme's energy on a log axis, Euler's growth factor per step the closed
    form 1 + h^2 k/m; (b) the VI's energy on a linear axis, with its rolling mean."""
    result = results["osc"]
    fig = plots.figure(result, kind="vi_energy")
    assert_clean(fig)
    full, vi = data_axes(fig)
    e = _series(result, "vi_energy")
    t = np.asarray(result.file["time"][...])
    for ax in (full, vi):
        assert ax.get_xlabel().endswith("[s]") and ax.get_ylabel().endswith("[J]")
        _legend_outside(fig, ax)
    assert full.get_yscale() == "log" and vi.get_yscale() == "linear"
    euler = _line(full, plots.SCHEME_LABELS["euler"])
    assert "1.25 $ per step" in euler.get_label().replace("$\\times 1.25$", "1.25 $")
    # (b) draws only the variational integrator, and zooms on its oscillation: its range is a
    # good part of the panel's height (on the log axis it is a flat line)
    assert {ln.get_color() for ln in vi.get_lines() if "Euler" in ln.get_label()} == set()
    ev = e["variational"][np.isfinite(e["variational"])]
    lo, hi = vi.get_ylim()
    assert lo <= ev.min() and hi >= ev.max() and (hi - lo) < 1.5 * np.ptp(ev)
    assert np.ptp(ev) > 0.1  # h = 0.5: an oscillation of 0.27 J about 0.53 J
    # the rolling mean drawn equals an independent one of the result's energy
    mean = _line(vi, plots.SCHEME_LABELS["variational"] + ":\nrolling mean over 20 steps")
    expect, n = _independent_rolling_mean(e["variational"], 20)
    np.testing.assert_allclose(mean.get_ydata(), expect, rtol=1e-12)
    np.testing.assert_array_equal(mean.get_xdata(), t[19:n])
    # the energy of the exact solution, E0 = m v0^2 / 2 = 0.5 J, is marked
    e0 = _line(vi, "energy of the exact solution")
    assert np.all(np.asarray(e0.get_ydata()) == 0.5)


def _check_path(result, fig):
    """The path panel: labels with units, the unit circle (radius 1) above every path, the start and
    the potential's centre marked, the legend outside; returns (ax, x, y)."""
    assert_clean(fig)
    ax = data_axes(fig)[0]
    assert ax.get_title() == "path in the plane"
    assert ax.get_xlabel() == "$x$ [m]" and ax.get_ylabel() == "$y$ [m]"
    circle = ax.get_lines()[0]
    assert circle.get_label().startswith("unit circle")
    r = np.hypot(circle.get_xdata(), circle.get_ydata())
    np.testing.assert_allclose(r, 1.0, rtol=0, atol=1e-12)
    turn = np.unwrap(np.arctan2(circle.get_ydata(), circle.get_xdata()))
    assert np.ptp(turn) == pytest.approx(2 * np.pi, abs=1e-12)  # the whole circle
    paths = ax.get_lines()[1:] + [
        c for c in ax.collections if not c.get_label().startswith(("start", "centre"))
    ]
    assert paths and all(circle.get_zorder() > a.get_zorder() for a in paths)
    _legend_outside(fig, ax)
    start = [c for c in ax.collections if c.get_label().startswith("start")]
    np.testing.assert_allclose(start[0].get_offsets()[0], (1.0, 0.0), atol=1e-15)  # theta0 = 0
    centre = [c for c in ax.collections if c.get_label().startswith("centre")]
    np.testing.assert_allclose(centre[0].get_offsets()[0], (result.params()["L"], 0.0))
    return ax, _series(result, "vi_x"), _series(result, "vi_y")


def _contains(ax, xs, ys):
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    xs, ys = xs[np.isfinite(xs)], ys[np.isfinite(ys)]
    return x0 <= xs.min() and x1 >= xs.max() and y0 <= ys.min() and y1 >= ys.max()


def test_circle_path(results):
    """Figs 1.3/1.4: the path in the plane, whole: explicit Euler's escape (h = 0.1, 58 steps: to
    r = 3.42) and RK4's annulus are not clipped; the radius ranges in the legend are the result's."""
    for name, scheme in (("euler", "euler"), ("rk4", "rk4")):
        result = results[name]
        ax, x, y = _check_path(result, plots.figure(result, kind="vi_trajectory"))
        for s in x:
            assert _contains(ax, x[s], y[s]), s
        rs = np.hypot(x[scheme], y[scheme])
        label = _line(ax, plots.SCHEME_LABELS[scheme]).get_label()
        assert f"{rs.max():.3g}$ m" in label and f"{rs.min():.3f}" in label
        # the polar scheme stays on the circle
        assert np.max(np.abs(np.hypot(x["polar"], y["polar"]) - 1)) < 1e-12
    euler = np.hypot(*(_series(results["euler"], v)["euler"] for v in ("vi_x", "vi_y")))
    assert 3.3 < euler.max() < 3.6  # the escape of the thesis's Fig 1.3
    assert (
        np.max(np.abs(rs - 1)) > 0.01
    )  # RK4 leaves the circle (Fig 1.4: 0.60-1.46 by 20 000 steps)


def test_circle_path_of_a_swing_and_a_blow_up(results):
    """Fig 1.6a: the polar scheme swings in the positive-x half (its angle range in the legend);
    RK4 blows up: the frame holds the points within r = 5 m and the legend says where it left."""
    result = results["pendulum"]
    ax, x, y = _check_path(result, plots.figure(result, kind="vi_trajectory"))
    assert _contains(ax, x["polar"], y["polar"])
    theta = np.degrees(np.arctan2(y["polar"], x["polar"]))
    polar = _line(ax, plots.SCHEME_LABELS["polar"]).get_label()
    assert f"{theta.min():.1f}°" in polar and f"{theta.max():.1f}°" in polar
    assert np.nanmin(x["polar"]) > 0  # the positive-x hemisphere
    r = np.hypot(x["rk4"], y["rk4"])
    left = int(np.argmax(r > plots.FRAME_RADIUS))
    rk4 = _line(ax, plots.SCHEME_LABELS["rk4"]).get_label()
    assert (
        f"at step {left}" in rk4 and f"not finite from step {int(np.argmin(np.isfinite(r)))}" in rk4
    )
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    assert max(abs(x0), x1, abs(y0), y1) < 1.1 * plots.FRAME_RADIUS


def test_circle_energy_and_rolling_mean(results):
    """Figs 1.5 and 1.6b: each scheme's energy, light, under its rolling mean over the thesis's 100
    steps, darker and above it; the rolling means equal independent ones, one legend entry each; the
    polar scheme's energy at L = 0 is constant to rounding and said so."""
    for name in ("rk4", "pendulum"):
        result = results[name]
        e = _series(result, "vi_energy")
        t = np.asarray(result.file["time"][...])
        if name == "rk4":  # Fig 1.6's layout: (a) path, (b) energy
            fig = plots.figure(result, kind="vi")
            path, energy = data_axes(fig)
            assert path.get_title() == "path in the plane" and energy.get_title() == "energy"
            with_mean = ["rk4"]
        else:  # beside RK4's blow-up, (a) log axis, (b) the polar scheme's energy, linear
            fig = plots.figure(result, kind="vi_energy")
            full, energy = data_axes(fig)
            assert full.get_yscale() == "log" and energy.get_yscale() == "linear"
            with_mean = ["polar"]
        assert_clean(fig)
        assert energy.get_xlabel().endswith("[s]") and energy.get_ylabel().endswith("[J]")
        _legend_outside(fig, energy)
        labels = [tx.get_text() for tx in energy.get_legend().get_texts()]
        assert len(labels) == len(set(labels))
        for scheme in with_mean:
            label = plots.SCHEME_LABELS[scheme]
            raw = [ln for ln in energy.get_lines() if ln.get_label() == label][0]
            mean = _line(energy, f"{label}:\nrolling mean over 100 steps")
            expect, n = _independent_rolling_mean(e[scheme], 100)
            np.testing.assert_allclose(mean.get_ydata(), expect, rtol=1e-12)
            np.testing.assert_array_equal(mean.get_xdata(), t[99:n])
            np.testing.assert_array_equal(raw.get_ydata(), e[scheme])
            # visible: above the raw energy, opaque and darker than the light raw line
            assert mean.get_zorder() > raw.get_zorder()
            assert (raw.get_alpha() or 1.0) < 0.5 and (mean.get_alpha() or 1.0) == 1.0
            assert sum(to_rgba(mean.get_color())[:3]) < sum(to_rgba(raw.get_color())[:3])
            assert f"{expect.min():.4f}" in mean.get_label()
            assert f"{expect.max():.4f}" in mean.get_label()
        if name == "rk4":  # the polar scheme's energy at L = 0: constant, no rolling mean
            spread = np.ptp(e["polar"][np.isfinite(e["polar"])])
            assert spread < 1e-12
            assert "constant to" in _line(energy, plots.SCHEME_LABELS["polar"]).get_label()
            assert not [ln for ln in energy.get_lines() if "(1.72):" in ln.get_label()]
        else:  # Fig 1.6b: the polar scheme's rolling mean does not drift (2% of the oscillation)
            vi_mean, _ = _independent_rolling_mean(e["polar"], 100)
            assert np.ptp(vi_mean) < 0.05 * np.ptp(e["polar"][np.isfinite(e["polar"])])
            lo, hi = energy.get_ylim()
            assert lo <= np.nanmin(e["polar"]) and hi >= np.nanmax(e["polar"])
            e0 = _line(energy, "energy of the exact solution")  # m w0^2 / 2 + k (1 - L)^2 / 2
            assert np.all(np.asarray(e0.get_ydata()) == 0.5)
