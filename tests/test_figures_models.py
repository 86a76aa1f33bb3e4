"""The figures beyond the thesis's §3, checked from their `Figure` objects: the m-point refinement
study, the articulated pipe's u_cf(β) curves and (β, γ) map, its limit cycles, and the fit figures
(loss with the optimizer → Levenberg–Marquardt switch, data with residuals in σ).

Each test calls `assert_clean` and then checks the content against numbers derived independently:
the result file's values, the fit config's step budget, the closed-form equilibria of the tube."""

from __future__ import annotations

import sys
import textwrap
from pathlib import Path

import h5py
import matplotlib
import numpy as np
import pytest
import yaml

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from figure_checks import assert_clean  # noqa: E402

from hosejax.cli import main  # noqa: E402
from hosejax.models import MODELS  # noqa: E402
from hosejax.models.tube3.params import Tube3Params  # noqa: E402


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


class StubResult:
    """A result with the variables a figure reads, in an in-memory HDF5 file (what the figure
    functions use of `hosejax.sweep.results.Result`): for figures whose sweep takes long to compile
    (the limit cycles' integrations, the refinement study's searches); the real sweeps are drawn by
    tests/test_flutter.py and `make run`."""

    def __init__(self, name, model, axes, data, units=None, params=None, compute=()):
        self.path = Path(f"/nonexistent/{name}.h5")
        self.attrs = {"name": name, "model": model, "description": "", "config": ""}
        self.axes = list(axes)
        self.compute = list(compute)
        self._params = dict(params or {})
        self.file = h5py.File(f"{name}-{id(self)}.h5", "w", driver="core", backing_store=False)
        for key, value in data.items():
            if isinstance(value, list) and value and isinstance(value[0], str):
                ds = self.file.create_dataset(key, data=value, dtype=h5py.string_dtype())
            else:
                ds = self.file.create_dataset(key, data=np.asarray(value))
            ds.attrs["units"] = (units or {}).get(key, "1")

    def axis(self, name):
        return np.asarray(self.file[name][...])

    def params(self):
        return dict(self._params)

    def parameter_unit(self, name):  # as a sweep result: the model's declared unit
        from hosejax.sweep.results import Result

        return Result.parameter_unit(self, name)

    def spacing(self, name):
        return "linear"


def _visible_ticks(ax, which="y"):
    """The tick labels of `ax` inside its view, after drawing."""
    ax.figure.canvas.draw()
    axis = ax.yaxis if which == "y" else ax.xaxis
    lo, hi = sorted(ax.get_ylim() if which == "y" else ax.get_xlim())
    out = []
    for tick, label in zip(axis.get_majorticklocs(), axis.get_majorticklabels(), strict=False):
        if lo - 1e-12 <= tick <= hi + 1e-12 and label.get_text():
            out.append((tick, label.get_text()))
    return out


def _as_number(text: str) -> float:
    return float(text.replace("\N{MINUS SIGN}", "-").strip("$"))


# ---- the m-point refinement study ---------------------------------------------------------------


@pytest.fixture(scope="module")
def refinement():
    u0 = np.linspace(0.05, 0.45, 9)
    ns = np.array([2, 3, 4])
    thresholds = np.array([[0.1214, 0.1214], [0.1215, 0.1223], [0.1215, 0.1226]])
    hopf = np.array([[np.nan, np.nan], [0.1806, 0.1850], [0.1759, 0.1845]])
    n_stable = np.zeros((3, 2, 9))
    n_stable[:, :, :4] = 1
    n_stable[:, :, 7:] = 2
    lead = (
        (u0 - 0.12)[None, None, :] * np.array([1.0, 2.0, 3.0])[:, None, None] * np.ones((3, 2, 9))
    )
    n_eq = np.array([2.0, 8.0, 16.0])[:, None, None] * np.ones((3, 2, 9))
    n_eq[:, :, 4] = 1
    n_eq[1, 1, 6:] = 12
    return StubResult(
        "refine",
        "mpoint",
        ["u0"],
        {
            "u0": u0,
            "n_segments": ns,
            "scaling": ["fixed_h", "fixed_length"],
            "x0_threshold": thresholds,
            "hopf_first": hopf,
            "n_stable": n_stable,
            "lead_re_x0": lead,
            "n_equilibria": n_eq,
        },
        units={"u0": "m/s"},
        params={"alpha": 1.0, "beta": 3.0, "rho": 11.0, "xi": 1.0, "h": 0.1},
        compute=("equilibria", "stability"),
    )


def test_refinement_figure(refinement):
    from hosejax.models.mpoint import plots

    fig = plots.figure(refinement)
    assert_clean(fig)
    a, b, c, d = (ax for ax in fig.axes if ax.get_title())
    assert [ax.get_title()[:3] for ax in (a, b, c, d)] == ["(a)", "(b)", "(c)", "(d)"]
    # counts (b), (d) have integer ticks only; n on (a) is the study's n
    for ax in (b, d):
        ticks = _visible_ticks(ax)
        assert ticks and all(float(_as_number(t)).is_integer() for _, t in ticks), ticks
    assert list(a.get_xticks()) == [2, 3, 4]
    # the units: u0 in m/s on every u0 axis
    assert "m/s" in a.get_ylabel() and all("m/s" in ax.get_xlabel() for ax in (b, c, d))
    # the thresholds at the finest n written beside the points, with the unit
    texts = [t.get_text() for t in a.texts]
    for value in (0.1215, 0.1226, 0.1759, 0.1845):
        assert f"{value:.4f} m/s" in texts
    assert any("$n = 2$" in t and "Hopf" in t for t in texts)  # why the Hopf curves start at 3
    # the caption: the parameters in mathtext, no raw dump
    caption = fig._suptitle.get_text()
    assert r"$\alpha = 1$" in caption and r"$\rho = 11$ kg/m$^{3}$" in caption
    assert "alpha=" not in caption and "solid:" not in caption
    # one key, outside the panels: every n and both scalings
    (key,) = fig.legends
    entries = [t.get_text() for t in key.get_texts()]
    assert entries == ["$n = 2$", "$n = 3$", "$n = 4$", "fixed $h$", "fixed $L = n_0 h$"]
    # the curves drawn are the result's counts
    drawn = [line for line in d.get_lines() if line.get_label() == "$n = 3$"]
    np.testing.assert_array_equal(drawn[0].get_ydata(), refinement.file["n_equilibria"][1, 0])


# ---- the articulated pipe: u_cf(β) per γ and the (β, γ) map ------------------------------------

FLUTTER = """\
name: pipe_map
model: articulated
n_joints: 4
grid:
  beta: {{values: [0.1, 0.3, 0.5, 0.7, 0.9]}}
  gamma: {{values: [0.0, 10.0, 20.0, 30.0]}}
compute: [critical_flow]
critical_flow: {{u_max: 8, samples: 50, max_crossings: 4}}
output: {out}
"""


@pytest.fixture(scope="module")
def flutter(tmp_path_factory):
    """A 5 x 4 (β, γ) sweep of the 4-joint pipe searched up to u_max = 8: u_cf exceeds it at the
    larger β and γ (NaN cells)."""
    from hosejax.sweep.config import parse_config
    from hosejax.sweep.results import open_result
    from hosejax.sweep.runner import run_sweep

    out = tmp_path_factory.mktemp("flutter") / "pipe_map.h5"
    run_sweep(parse_config(textwrap.dedent(FLUTTER.format(out=out))))
    with h5py.File(out) as f:
        ucf = f["u_cf"][...]
    assert np.isnan(ucf).any() and np.isfinite(ucf).any()  # the figure has both to draw
    result = open_result(out)
    yield result, ucf
    result.file.close()


def test_flutter_curves_are_the_results_u_cf(flutter):
    from hosejax.models.pipes import plots

    result, ucf = flutter
    figs = plots.figures(result)
    assert list(figs) == ["pipe_map", "pipe_map_map"]
    fig = figs["pipe_map"]
    assert_clean(fig)
    (ax,) = fig.axes
    assert ax.get_xlabel() == r"mass ratio $\beta$"
    assert ax.get_ylabel() == r"critical flow velocity $u_{\mathrm{cf}}$"
    # one curve per γ, labelled by γ in mathtext, drawn at the result's u_cf
    entries = [t.get_text() for t in ax.get_legend().get_texts()]
    gammas = [r"$\gamma = 0$", r"$\gamma = 10$", r"$\gamma = 20$", r"$\gamma = 30$"]
    assert entries[:4] == gammas
    keys = ["loses stability at $u$", "regains stability at $u$", r"no flutter for $u \leq 8$"]
    assert entries[4:] == [k for k in keys if k in entries] and keys[2] in entries
    for j, label in enumerate(gammas):
        (line,) = [ln for ln in ax.get_lines() if ln.get_label() == label]
        np.testing.assert_array_equal(line.get_xdata(), [0.1, 0.3, 0.5, 0.7, 0.9])
        np.testing.assert_array_equal(line.get_ydata(), ucf[:, j])
    # every (β, γ) without flutter up to u_max has its ▲ at u_max = 8
    triangles = [ln for ln in ax.get_lines() if ln.get_marker() == "^"]
    points = np.concatenate([np.column_stack([ln.get_xdata(), ln.get_ydata()]) for ln in triangles])
    beta = np.array([0.1, 0.3, 0.5, 0.7, 0.9])
    want = np.column_stack([beta[np.nonzero(np.isnan(ucf))[0]], np.full(np.isnan(ucf).sum(), 8.0)])
    np.testing.assert_allclose(points[np.lexsort(points.T[::-1])], want[np.lexsort(want.T[::-1])])
    # the marker key is a legend, not the axis label
    assert "o:" not in ax.get_ylabel() and "line:" not in ax.get_ylabel()
    # the legend is outside the panel
    fig.canvas.draw()
    assert ax.get_legend().get_window_extent().x0 >= ax.get_window_extent().x1


def test_flutter_map_hatches_the_cells_without_flutter(flutter):
    from matplotlib.collections import PolyCollection
    from matplotlib.path import Path as MplPath

    from hosejax.models.pipes import plots

    result, ucf = flutter
    fig = plots.stability_map(result)
    assert_clean(fig)
    ax = fig.axes[0]
    assert (
        ax.get_xlabel() == r"mass ratio $\beta$"
        and ax.get_ylabel() == r"gravity parameter $\gamma$"
    )
    assert fig.axes[1].get_ylabel() == r"critical flow velocity $u_{\mathrm{cf}}$"  # the colour bar
    (hatched,) = [c for c in ax.collections if isinstance(c, PolyCollection) and c.get_hatch()]
    paths = [MplPath(np.asarray(p.vertices)) for p in hatched.get_paths()]
    beta, gamma = [0.1, 0.3, 0.5, 0.7, 0.9], [0.0, 10.0, 20.0, 30.0]
    covered = np.array(
        [[any(p.contains_point((b, g)) for p in paths) for g in gamma] for b in beta]
    )
    np.testing.assert_array_equal(covered, np.isnan(ucf))  # exactly the cells without flutter
    assert [t.get_text() for t in ax.get_legend().get_texts()][0] == r"no flutter for $u \leq 8$"


# ---- the limit cycles -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cycles():
    """Below u_cf = 5.215 the tip decays; above it flaps at amplitudes 0.2 and 0.28."""
    t = np.linspace(0.0, 20.0, 2001)
    omega = 12.5
    u = np.array([5.0, 5.4, 5.6])
    amp = np.array([0.0, 0.2, 0.28])
    tip = np.stack(
        [
            1e-3 * np.exp(-0.3 * t) * np.sin(omega * t),
            0.2 * np.sin(omega * t),
            0.28 * np.sin(omega * t),
        ]
    )
    return StubResult(
        "cycles",
        "articulated",
        ["u"],
        {
            "u": u,
            "lc_amplitude": amp,
            "lc_omega": np.array([np.nan, 12.48, 12.45]),
            "lc_settled": np.array([0, 1, 1]),
            "lc_tip": tip,
            "lc_t": t,
            "u_cf": np.full(3, 5.215),
            "u_cf_omega": np.full(3, 12.599),
            "crossing_u": np.full((3, 1), 5.215),
        },
        params={"beta": 0.2, "gamma": 0.0},
        compute=("critical_flow", "limit_cycle"),
    )


def test_limit_cycle_figure(cycles):
    from hosejax.models.pipes import plots

    figs = plots.figures(cycles)
    assert list(figs) == ["cycles_limit_cycle"]
    fig = figs["cycles_limit_cycle"]
    assert_clean(fig)
    a, b, c = (ax for ax in fig.axes if ax.get_xlabel())
    assert a.get_ylabel() == r"amplitude $\max|Y_L|/L$" and b.get_ylabel() == r"frequency $\omega$"
    assert c.get_xlabel() == r"time $\tau$"
    # (a): the limit cycles at the result's amplitudes, the linear boundary at its u_cf
    (cyc,) = [ln for ln in a.get_lines() if ln.get_label() == "limit cycle"]
    np.testing.assert_array_equal(cyc.get_xdata(), [5.4, 5.6])
    np.testing.assert_array_equal(cyc.get_ydata(), [0.2, 0.28])
    linear = r"$u_{\mathrm{cf}} = 5.2150$ (linear)"
    (boundary,) = [ln for ln in a.get_lines() if ln.get_label() == linear]
    assert set(boundary.get_xdata()) == {5.215}
    # the Hopf law starts at zero at u_cf
    (hopf,) = [ln for ln in a.get_lines() if "(Hopf)" in ln.get_label()]
    assert hopf.get_xdata()[0] == 5.215 and hopf.get_ydata()[0] == 0.0
    # (b): the linear flutter frequency at u_cf
    (star,) = [ln for ln in b.get_lines() if ln.get_marker() == "*"]
    assert (star.get_xdata()[0], star.get_ydata()[0]) == (5.215, 12.599)
    # (c): the envelope of a sine of amplitude A is A (to its sampling, 20 samples a period)
    for label, amplitude in ((r"$u = 5.4$: limit cycle", 0.2), (r"$u = 5.6$: limit cycle", 0.28)):
        (line,) = [ln for ln in c.get_lines() if ln.get_label() == label]
        np.testing.assert_allclose(line.get_ydata(), amplitude, rtol=2e-2)
    (decay,) = [ln for ln in c.get_lines() if ln.get_label() == r"$u = 5$: no cycle"]
    assert decay.get_ydata()[-1] < 0.01 * decay.get_ydata()[0]  # e^{-0.3 τ}: 20 τ, e^{-6}
    fig.canvas.draw()
    assert c.get_legend().get_window_extent().x0 >= c.get_window_extent().x1  # beside, not over


# ---- the fits -------------------------------------------------------------------------------------

#: 20 Adam steps (entries 0..20 of the history; the tolerance is never reached), then the polish
FIT = """\
model: tube3
params: {{rho: 9.0}}
free:
  xi: {{init: 1.0, min: 0.1, max: 10.0}}
data: d.csv
optimizer: {{name: adam, learning_rate: 0.05, steps: 20, tol: 1.0e-30}}
output: {out}
"""
SIGMA = 0.02


@pytest.fixture(scope="module")
def fit_record(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fit")
    rng = np.random.default_rng(7)
    lines = ["u0,x,sigma"]
    for u in np.linspace(0.4, 1.0, 6).tolist():
        x = float(MODELS["tube3"].equilibria(Tube3Params(u0=u, xi=2.0, rho=9.0))[1, 0])
        lines.append(f"{u!r},{x + SIGMA * rng.standard_normal()!r},{SIGMA!r}")
    (folder / "d.csv").write_text("\n".join(lines) + "\n")
    out = folder / "fit_out.yaml"
    (folder / "fit.yaml").write_text(FIT.format(out=out))
    assert main(["fit", str(folder / "fit.yaml"), "--quiet"]) == 0
    return out


def test_fit_loss_marks_the_levenberg_marquardt_switch(fit_record):
    import hosejax.plots
    from hosejax.plots import fit

    record = yaml.safe_load(fit_record.read_text())
    history = record["loss_history"]
    assert len(history) > 21  # the polish took steps after the 21 optimizer entries
    assert record["optimizer_entries"] == 21  # the record says where the polish starts
    figs = hosejax.plots.figures(fit_record)
    assert list(figs) == ["fit_out_loss", "fit_out_data"]
    fig = figs["fit_out_loss"]
    assert_clean(fig)
    (ax,) = fig.axes
    (switch,) = [ln for ln in ax.get_lines() if ln.get_gid() == "lm_switch"]
    assert set(switch.get_xdata()) == {21}  # steps 0..20 were Adam's: the config's budget
    (lm,) = [ln for ln in ax.get_lines() if ln.get_label() == "Levenberg–Marquardt"]
    np.testing.assert_array_equal(lm.get_xdata(), np.arange(20, len(history)))
    np.testing.assert_array_equal(lm.get_ydata(), history[20:])
    assert any("Levenberg–Marquardt from step 21" in t.get_text() for t in ax.texts)
    assert r"$\xi = " in ax.get_title() and "xi =" not in ax.get_title().replace(r"\xi", "")
    assert all(float(_as_number(t)).is_integer() for _, t in _visible_ticks(ax, "x"))
    # the rule on other histories: the optimizer stops after its first entry at or below tol
    older = {k: v for k, v in record.items() if k != "optimizer_entries"}  # a record before it
    assert fit.lm_start(older) == 21
    stopped = {**older, "loss_history": [1.0, 0.1, 1e-31, 1e-33]}
    assert fit.lm_start(stopped) == 3
    assert fit.lm_start({**record, "polish": False}) is None
    # a fit without the polish: every step is the optimizer's, and no switch is drawn or asked for
    plain = {**record, "polish": False, "loss_history": history[:21], "optimizer_entries": 21}
    fig = fit.loss(plain)
    (ax,) = fig.axes
    assert [t.get_text() for t in ax.get_legend().get_texts()][0] == "adam (optax) steps"
    assert not [ln for ln in ax.get_lines() if ln.get_gid() == "lm_switch"]
    assert not any("Levenberg" in t.get_text() for t in ax.texts)
    plt.close(fig)


def test_fit_data_residuals_are_in_sigma(fit_record):
    import hosejax.plots

    record = yaml.safe_load(fit_record.read_text())
    assert record["data"]["sigma"] is True  # the data had a sigma column: the record says so
    from hosejax.plots import fit

    assert fit._has_sigma({**record, "data": {**record["data"], "file": "/moved/away.csv"}})
    fig = hosejax.plots.figures(fit_record)["fit_out_data"]
    assert_clean(fig)
    model, resid = (ax for ax in fig.axes if ax.get_xlabel())
    assert model.get_xlabel() == "$u_0$ [m/s]" and resid.get_xlabel() == "$u_0$ [m/s]"
    assert "residual" in resid.get_ylabel() and r"\sigma" in resid.get_ylabel()
    # the residuals are (x* − x)/σ, x* the closed-form upper equilibrium at the fitted ξ
    data = np.genfromtxt(fit_record.parent / "d.csv", delimiter=",", names=True)
    xi = record["fitted"]["xi"]
    x_star = [float(MODELS["tube3"].equilibria(Tube3Params(u0=u, xi=xi, rho=9.0))[1, 0])
              for u in data["u0"]]  # fmt: skip
    (points,) = [ln for ln in resid.get_lines() if ln.get_gid() == "residuals"]
    np.testing.assert_allclose(points.get_xdata(), data["u0"])
    np.testing.assert_allclose(points.get_ydata(), (x_star - data["x"]) / SIGMA, atol=1e-6)
    assert r"$\pm 1\sigma$" in [t.get_text() for t in resid.get_legend().get_texts()]
    assert r"rms residual" in resid.get_title() and resid.get_title().endswith(r"$\sigma$")
