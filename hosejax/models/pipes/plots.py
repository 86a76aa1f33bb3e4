"""Figures of an articulated-pipe sweep, each returned as a `Figure` (`ax`, if given, is the panel to
draw on):

- `figure`: the critical flow velocity u_cf against the first axis (the mass ratio β, say), one curve
  per value of the second (the gravity parameter γ, say), as Païdoussis draws his stability maps
  (Païdoussis 1998, §3.5): β on x, u_cf on y, the curves labelled by γ; every stability crossing in
  (0, u_max] marked (● loses stability, × regains it: the S-shaped jumps and restabilization windows),
  and where no flutter is found up to the search limit u_max a ▲ at u_max says so;
- `limit_cycles`: the late nonlinear motion past the flutter boundary: amplitude (with the Hopf law
  a √(u − u_cf)) and frequency against u, and the free end's motion Y_L(τ) over its last periods;
- `stability_map`: u_cf over the first two axes as a colour map, the cells without flutter up to
  u_max hatched, divergence marked.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import PolyCollection

from hosejax import drawing as common
from hosejax.drawing import PlotError
from hosejax.spec import PlotSpec

#: words said before an axis's symbol
NAMES = {
    "beta": "mass ratio",
    "gamma": "gravity parameter",
    "u": "flow velocity",
    "alpha": "Kelvin–Voigt damping",
    "sigma": "external damping",
}
UCF = common.SYMBOLS["u_cf"]
LOSES = {"marker": "o", "ms": 3.5, "ls": "none"}
REGAINS = {"marker": "x", "ms": 4.5, "ls": "none", "mew": 1.2}
NO_FLUTTER = {"marker": "^", "ms": 5, "ls": "none", "mfc": "none", "mew": 1.1}


def is_articulated(result) -> bool:
    return result.attrs.get("model") == "articulated"


def _label(name: str, result) -> str:
    """`mass ratio $\\beta$` (with its unit, if any)."""
    words = NAMES.get(name)
    sym = common.axis_label(name, result)
    return f"{words} {sym}" if words else sym


def _value(name: str, value: float, fmt: str = "g") -> str:
    return common.value_text(name, value, fmt=fmt)


def _written_config(result) -> dict:
    """The sweep's config as written (its YAML), {} for a hand-made file; parsed here with YAML alone
    (this module is below the sweep engine, whose parser validates it: it was valid when it ran)."""
    import yaml

    try:
        cfg = yaml.safe_load(str(result.attrs.get("config", ""))) or {}
    except yaml.YAMLError:
        return {}
    return cfg if isinstance(cfg, dict) else {}


def _u_max(result, crossings: np.ndarray) -> float:
    """The end of the u_cf search, (0, u_max] (the config's critical_flow block, else its default)."""
    from hosejax.models.pipes.model import FlowSpec

    cfg = _written_config(result)
    if "critical_flow" in str(result.attrs.get("compute", "")):
        block = cfg.get("critical_flow") or {}
        try:
            return float(block.get("u_max", FlowSpec.u_max))
        except (TypeError, ValueError, AttributeError):
            pass
    finite = crossings[np.isfinite(crossings)]
    return float(finite.max()) if finite.size else float("nan")


def _pipe_text(result, skip=()) -> str:
    """`articulated pipe ($N = 16$; $\\alpha = 0$, ...)`: the model and its fixed parameters."""
    settings = _written_config(result)
    model = str(result.attrs.get("model", "pipe"))
    head = f"{model} pipe"
    if settings.get("n_joints"):
        head += f" ($N = {settings['n_joints']}$ joints)"
    fixed = ", ".join(_value(k, v) for k, v in result.params().items() if k not in skip)
    return f"{head}; {fixed}" if fixed else head


def _title(spec, default: str) -> str:
    return spec.title if spec is not None and spec.title else default


def figure(result, ax=None, spec=None):
    """u_cf against the first axis, one curve per value of the second (at most 8), every crossing
    marked; `spec` (the config's `plot:` block) may give the title."""
    own = ax is None
    if "critical_flow" not in result.compute:
        raise PlotError(
            f"{result.path}: no critical_flow in this sweep; add it to compute to plot u_cf"
        )
    axes = result.axes
    if not axes:
        raise PlotError(f"{result.path}: a single point; sweep an axis (e.g. beta) to plot u_cf")
    x = result.axis(axes[0])
    u_cf = np.asarray(result.file["u_cf"][...])
    cu = np.asarray(result.file["crossing_u"][...])
    cdest = np.asarray(result.file["crossing_destabilizing"][...])
    # keep the first axis and, if present, the second; the others at their first value
    index = tuple(slice(None) if i < 2 else 0 for i in range(len(axes)))
    u_cf, cu, cdest = u_cf[index], cu[index], cdest[index]
    if u_cf.ndim == 1:
        u_cf, cu, cdest = u_cf[:, None], cu[:, None], cdest[:, None]
        labels = [UCF]
    else:
        second = result.axis(axes[1])
        labels = [_value(axes[1], v) for v in second]
    u_max = _u_max(result, cu)
    fig, ax = common.new_figure(ax, figsize=(9.2, 5.4))
    keyed = {"loses": False, "regains": False, "none": False}
    for j, label in enumerate(labels[:8]):
        color = common.BRANCH_COLORS[j % len(common.BRANCH_COLORS)]
        ax.plot(x, u_cf[:, j], "-", lw=1.8, color=color, label=label, gid=f"u_cf:{j}")
        lose = (cdest[:, j, :] == 1) & np.isfinite(cu[:, j, :])
        gain = (cdest[:, j, :] == 0) & np.isfinite(cu[:, j, :])
        xs = np.broadcast_to(x[:, None], cu[:, j, :].shape)
        if lose.any():
            ax.plot(xs[lose], cu[:, j, :][lose], color=color, **LOSES,
                    label=None if keyed["loses"] else "loses stability at $u$")  # fmt: skip
            keyed["loses"] = True
        if gain.any():
            ax.plot(xs[gain], cu[:, j, :][gain], color=color, **REGAINS,
                    label=None if keyed["regains"] else "regains stability at $u$")  # fmt: skip
            keyed["regains"] = True
        none = ~np.isfinite(u_cf[:, j])
        if none.any() and np.isfinite(u_max):
            ax.plot(x[none], np.full(int(none.sum()), u_max), color=color, **NO_FLUTTER,
                    label=None if keyed["none"] else f"no flutter for $u \\leq {u_max:g}$")  # fmt: skip
            keyed["none"] = True
    if np.isfinite(u_max):
        ax.axhline(u_max, color="0.5", lw=0.9, ls=":")
        ax.annotate(
            f"search limit $u_{{\\max}} = {u_max:g}$",
            xy=(0.01, u_max),
            xycoords=("axes fraction", "data"),
            xytext=(0, 3),
            textcoords="offset points",
            fontsize=8,
            color="0.35",
        )
        ax.set_ylim(top=u_max * 1.06)
    ax.set_xlabel(_label(axes[0], result))
    ax.set_ylabel(f"critical flow velocity {UCF}")
    name = result.attrs.get("name", "")
    default = f"{name}: critical flow velocity of the {_pipe_text(result, skip=(*axes[:2], 'u'))}"
    ax.set_title(_title(spec, default), fontsize=9)
    ax.grid(True, alpha=0.3)
    # the curves first, then the markers' key, drawn in black (each marker takes its curve's colour)
    handles, texts = ax.get_legend_handles_labels()
    keys = [k for k, t in enumerate(texts) if t not in labels]
    order = [k for k, t in enumerate(texts) if t in labels] + keys
    legend = ax.legend(
        [handles[k] for k in order],
        [texts[k] for k in order],
        fontsize=8,
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        title=f"{UCF}({common.symbol(axes[0])}) at" if len(labels) > 1 else None,
        title_fontsize=8,
    )
    for handle in legend.legend_handles[len(order) - len(keys) :]:
        handle.set_color("black")
    return common.finish(fig, own)


def _period(omega) -> float:
    """One period 2π/ω of the motion (the largest finite ω given), NaN when none is known."""
    finite = np.asarray(omega, float)[np.isfinite(omega)]
    finite = finite[finite > 0]
    return float(2 * np.pi / finite.max()) if finite.size else float("nan")


def _envelope(t, y, period):
    """(τ, max |y| over the period ending at τ): the envelope of an oscillation (the motion itself,
    sampled a few times a period, would draw a solid band over the whole run)."""
    y = np.abs(np.asarray(y, float))
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    w = int(np.ceil(period / dt)) + 1 if np.isfinite(period) else max(len(t) // 100, 1)
    w = min(max(w, 1), len(t))
    env = np.lib.stride_tricks.sliding_window_view(y, w).max(axis=-1)
    return t[w - 1 :], env


def limit_cycles(result, spec=None):
    """(a) Amplitude and (b) frequency of the late nonlinear motion against the first axis (u, say),
    with the linear flutter boundary; (c) the free end's motion Y_L(τ) over its last periods at a few
    points."""
    axes = result.axes
    if not axes:
        raise PlotError(f"{result.path}: a single point; sweep u to plot limit cycles against it")
    x = result.axis(axes[0])
    index = tuple(slice(None) if i == 0 else 0 for i in range(len(axes)))
    amp = np.asarray(result.file["lc_amplitude"][...])[index]
    omega = np.asarray(result.file["lc_omega"][...])[index]
    settled = np.asarray(result.file["lc_settled"][...])[index] == 1
    tip = np.asarray(result.file["lc_tip"][...])[index]
    t = np.asarray(result.file["lc_t"][...])
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(15, 4.6))
    blue, orange = common.OKABE_ITO["blue"], common.OKABE_ITO["orange"]
    a1.plot(x, amp, "-", color="0.65", lw=1)
    a1.plot(x[settled], amp[settled], "o", color=blue, label="limit cycle")
    a1.plot(x[~settled], amp[~settled], "x", color=orange, mew=1.5,
            label="no cycle (decays or still growing)")  # fmt: skip
    a1.set_xlabel(_label(axes[0], result))
    a1.set_ylabel(r"amplitude $\max|Y_L|/L$")
    a2.plot(x[settled], omega[settled], "o-", color=blue, label="nonlinear frequency")
    a2.set_xlabel(_label(axes[0], result))
    a2.set_ylabel(r"frequency $\omega$")
    u_cf = w_cf = float("nan")
    # u_cf is a position on the x axis only when the runs are swept along u
    if "critical_flow" in result.compute and axes[0] == "u":
        u_cf = float(np.asarray(result.file["u_cf"][...])[index][0])
        w_cf = float(np.asarray(result.file["u_cf_omega"][...])[index][0])
    if np.isfinite(u_cf):
        a1.axvline(
            u_cf,
            color="black",
            ls="--",
            lw=1,
            label=f"$u_{{\\mathrm{{cf}}}} = {u_cf:.4f}$ (linear)",
        )
        a2.axvline(u_cf, color="black", ls="--", lw=1)
        a2.plot([u_cf], [w_cf], "*", color="black", ms=11,
                label=f"linear flutter $\\omega = {w_cf:.4f}$ at {UCF}")  # fmt: skip
        above = settled & (x > u_cf)
        if above.sum() >= 1:  # the Hopf law amp ≈ a √(u − u_cf), fitted
            s = np.sqrt(x[above] - u_cf)
            a = float(s @ amp[above] / (s @ s))
            grid = np.linspace(u_cf, x.max(), 200)
            a1.plot(grid, a * np.sqrt(grid - u_cf), "-", color=common.OKABE_ITO["bluish_green"],
                    lw=1.4, label=f"${a:.3f}\\sqrt{{u - u_{{\\mathrm{{cf}}}}}}$ (Hopf)")  # fmt: skip
    a1.legend(fontsize=8, loc="upper left")
    a2.legend(fontsize=8, loc="best")
    period = _period(np.concatenate([omega, [w_cf]]))
    picks = np.unique(np.linspace(0, len(x) - 1, min(3, len(x))).astype(int))
    for n, k in enumerate(picks):
        what = "limit cycle" if settled[k] else "no cycle"
        te, env = _envelope(t, tip[k], period)
        a3.semilogy(te, env, lw=1.5,
                    color=common.BRANCH_COLORS[(n + 1) % len(common.BRANCH_COLORS)],
                    label=f"{_value(axes[0], x[k], '.4g')}: {what}")  # fmt: skip
    lo, hi = a3.get_ylim()
    a3.set_ylim(max(lo, 1e-8), hi)  # below: the integrator's noise floor, where decayed runs end
    a3.set_xlabel(r"time $\tau$")
    a3.set_ylabel(r"free-end amplitude $|Y_L|/L$, max over a period")
    a3.set_title("growth or decay from near the straight state", fontsize=9)
    a3.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    for ax in (a1, a2, a3):
        ax.grid(True, alpha=0.3)
    common.label_panels((a1, a2, a3))
    name = result.attrs.get("name", "")
    default = f"{name}: the flapping {_pipe_text(result, skip=axes[:1])}: past its flutter boundary"
    fig.suptitle(_title(spec, default), fontsize=10)
    return common.finish(fig)


def _cell_runs(mask: np.ndarray, xe: np.ndarray, ye: np.ndarray) -> list:
    """The cells where `mask` (first axis x, second y) is true, as rectangles (4 corners), one per run
    of consecutive cells along x in each column: O(number of runs) artists' vertices, not O(cells)."""
    return [
        [(xe[a], ye[j]), (xe[b + 1], ye[j]), (xe[b + 1], ye[j + 1]), (xe[a], ye[j + 1])]
        for j in range(mask.shape[1])
        for a, b in common.true_runs(mask[:, j])
    ]


def _edges(v: np.ndarray) -> np.ndarray:
    """Cell edges around the centres `v` (half-way between neighbours)."""
    v = np.asarray(v, float)
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = (v[1:] + v[:-1]) / 2
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def stability_map(result, ax=None, spec=None):
    """u_cf over the first two axes (a (β, γ) map, say) as a colour map; the cells without flutter
    up to u_max hatched, divergence marked."""
    axes = result.axes
    x, y = result.axis(axes[0]), result.axis(axes[1])
    index = tuple(slice(None) if i < 2 else 0 for i in range(len(axes)))
    u_cf = np.asarray(result.file["u_cf"][...])[index]
    kind = np.asarray(result.file["u_cf_type"][...])[index]
    u_max = _u_max(result, np.asarray(result.file["crossing_u"][...]))
    own = ax is None
    fig, ax = common.new_figure(ax, figsize=(7.6, 5.6))
    mesh = ax.pcolormesh(x, y, u_cf.T, shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label=f"critical flow velocity {UCF}")
    xe, ye = _edges(x), _edges(y)
    none = ~np.isfinite(u_cf)
    label = f"no flutter for $u \\leq {u_max:g}$" if np.isfinite(u_max) else "no flutter found"
    if none.any():  # one hatched collection: a rectangle per run of cells along the first axis
        ax.add_collection(
            PolyCollection(
                _cell_runs(none, xe, ye),
                facecolor="white",
                edgecolor="0.55",
                hatch="///",
                linewidths=0,
                label=label,
            )
        )
    div = (kind == 2) & np.isfinite(u_cf)
    if div.any():
        X, Y = np.meshgrid(x, y, indexing="ij")
        ax.plot(X[div], Y[div], "w+", ms=6, mew=1.2, label="divergence (elsewhere flutter)")
    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
    if len(y) <= 12:
        ax.set_yticks(y)
    ax.set_xlabel(_label(axes[0], result))
    ax.set_ylabel(_label(axes[1], result))
    name = result.attrs.get("name", "")
    default = (
        f"{name}: {UCF} over ({common.symbol(axes[0])}, {common.symbol(axes[1])}), "
        f"{_pipe_text(result, skip=(*axes[:2], 'u'))}"
    )
    ax.set_title(_title(spec, default), fontsize=9)
    if none.any() or div.any():
        ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2)
    return common.finish(fig, own)


def figures(result, spec=None) -> dict:
    """Every figure of a pipe sweep, `{name: Figure}`: limit cycles, u_cf against the first axis, the
    2-D map. `spec` (a `PlotSpec`; by default the config's `plot:` block) may give the title."""
    name = str(result.attrs.get("name", result.path.stem))
    if "limit_cycle" not in result.compute and "critical_flow" not in result.compute:
        raise PlotError(f"{result.path}: plots need critical_flow or limit_cycle in compute")
    if spec is None:  # a title from the config's plot: block (as hosejax.plots passes it)
        title = (_written_config(result).get("plot") or {}).get("title")
        spec = PlotSpec(title=title) if isinstance(title, str) else None
    out = {}
    try:
        if "limit_cycle" in result.compute:
            out[f"{name}_limit_cycle"] = limit_cycles(result, spec)
        if "critical_flow" in result.compute and (result.axes[:1] != ["u"] or not out):
            out[name] = figure(result, spec=spec)
            if len(result.axes) >= 2 and min(len(result.axis(a)) for a in result.axes[:2]) >= 4:
                out[f"{name}_map"] = stability_map(result)
    except BaseException:
        for fig in out.values():
            plt.close(fig)
        raise
    return out
