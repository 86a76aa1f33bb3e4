"""The §1 figures: trajectories and energies of the time-stepping schemes (Figs 1.1-1.6).

Oscillator (Figs 1.1, 1.2). The trajectory x(t) per scheme in two panels: (a) the whole run and (b)
its first five periods, where each step is resolved (over the whole run the oscillation is a band).
When one scheme's range dwarfs another's (explicit Euler's growth), the y-axis is symmetric-log: linear
within a little more than the bounded schemes' amplitude, logarithmic beyond, and its limits hold every
drawn point (nothing is clipped). The energy: (a) every scheme, on a log axis when the energies span
more than three decades, and then (b) the variational schemes' energy on a linear axis, where its small
bounded oscillation shows, with its rolling mean over `integrate.rolling_window` steps.

Circle (Figs 1.3-1.6). The path in the (x, y) plane, the unit circle (the constraint) drawn above the
paths, the start and the centre of the potential marked, each scheme's range of the radius
$r = \\sqrt{x^2 + y^2}$ in the legend; the limits hold the whole path within r = 5 m (the step where
a path leaves that frame, or stops being finite, is in its legend entry). A long run of a
non-variational scheme is drawn as dots (one per step), so that a scheme that wanders off the circle
fills an annulus the circle shows through; a variational one, on the circle, as a thick line the
dashed circle runs along. The energy panel draws each scheme's energy as a light line and its
rolling mean (the thesis's window of 100 steps, trailing, as pandas' `rolling`) above it in a
darker shade of the same colour, with the range of the rolling mean in the legend: Fig 1.6b's point,
that it stays constant. An energy constant to rounding (the polar scheme at L = 0) is said so in
the legend, without a rolling mean. The energy of the exact solution, E_0 from the initial
condition, is a dotted line.

Units: the thesis's oscillator has m = 1, k = 1 read in SI (kg, N/m), so time is in s, positions in
m and energies in J; a unit the result declares for a variable (other than "1") is used instead.
Every legend is outside its panel. `figure` returns the `Figure`.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from hosejax import drawing as common
from hosejax.spec import PlotSpec

SCHEME_COLORS = {  # Okabe-Ito
    "variational": common.OKABE_ITO["blue"],
    "polar": common.OKABE_ITO["blue"],
    "del": common.OKABE_ITO["sky_blue"],
    "euler": common.OKABE_ITO["vermillion"],
    "rk4": common.OKABE_ITO["orange"],
    "midpoint": common.OKABE_ITO["bluish_green"],
    "trapezoid": common.OKABE_ITO["reddish_purple"],
}
SCHEME_LABELS = {
    "variational": "variational integrator (1.23)",
    "polar": "variational integrator (1.72)",
    "del": "general DEL stepper",
    "euler": "explicit Euler",
    "rk4": "RK4",
    "midpoint": "midpoint rule (DEL)",
    "trapezoid": "trapezoid rule (DEL)",
}
#: the schemes that are variational integrators (bounded energy): the linear energy panel's
VARIATIONAL = ("variational", "polar", "del", "midpoint", "trapezoid")
#: the thesis's SI reading of the §1 systems (m in kg, k in N/m): the units of the result's variables
#: where it declares none (or "1")
SI_UNITS = {"time": "s", "vi_x": "m", "vi_y": "m", "vi_energy": "J"}
PARAM_UNITS = {"m": "kg", "k": "N/m", "L": "m"}
#: the unit circle: drawn above the paths
CIRCLE_STYLE = {"color": common.OKABE_ITO["black"], "lw": 1.0, "ls": (0, (5, 3)), "zorder": 6}
#: the path panel holds every point within this radius (m); a path that leaves it is said so
FRAME_RADIUS = 5.0
#: runs longer than this are drawn as dots (one per step) in the plane, not as a line
DOTS_ABOVE = 2000
#: the oscillator's zoom panel: this many periods of the exact oscillation
ZOOM_PERIODS = 5
#: a series whose spread is below this (relative) is constant to rounding: no rolling mean drawn
CONSTANT_RTOL = 1e-9


def _scheme_names(result) -> list[str]:
    raw = result.file["scheme"][...]
    return [s.decode() if isinstance(s, bytes) else str(s) for s in raw]


def _first_point(arr, naxes):
    return arr[(0,) * naxes]


def _integrate(result) -> dict:
    """The result's `integrate:` block (from its config), {} when it cannot be read."""
    import yaml

    try:
        return dict(yaml.safe_load(str(result.attrs["config"]))["integrate"] or {})
    except Exception:
        return {}


def _window(result) -> int:
    try:
        return int(float(_integrate(result).get("rolling_window", 100)))
    except (TypeError, ValueError):
        return 100


def _unit(result, name: str) -> str:
    """The unit of variable `name`: the one the result declares, or the thesis's SI reading."""
    unit = common.unit_of(result, name) if name in result.file else ""
    return unit if unit not in ("", "1") else SI_UNITS.get(name, "")


def _params(result) -> dict[str, float]:
    """The parameters of the drawn point: the fixed ones and the first value of each grid axis."""
    out = dict(result.params())
    for a in result.axes:
        out[a] = float(result.axis(a)[0])
    return out


def _num(v: float, digits: int = 3) -> str:
    """`v` in mathtext: 0.986, 3.42, 2.75 \\times 10^{48}."""
    if v == 0 or not np.isfinite(v):
        return f"{v:g}"
    exp = int(np.floor(np.log10(abs(v))))
    if -3 <= exp < 4:
        return f"{v:.{max(digits - 1 - exp, 0)}f}" if exp < digits else f"{v:.0f}"
    mant = v / 10.0**exp
    return rf"{mant:.{digits - 1}f} \times 10^{{{exp}}}"


def _finite_prefix(series: np.ndarray) -> int:
    """The length of the leading finite part (a blow-up or a two-step scheme's last step ends it)."""
    bad = np.flatnonzero(~np.isfinite(series))
    return int(bad[0]) if bad.size else int(series.size)


def rolling_mean(series: np.ndarray, window: int) -> np.ndarray:
    """The trailing mean over `window` steps of the finite prefix of `series` (as pandas'
    `rolling(window).mean()`, without its leading NaNs): value k is the mean of steps k..k+window-1,
    drawn at the time of step k + window - 1."""
    n = _finite_prefix(series)
    return np.convolve(series[:n], np.ones(window) / window, mode="valid")


def _initial_energy(result, model: str) -> float | None:
    """E of the initial state (what the exact flow conserves), from the config's initial condition."""
    it, p = _integrate(result), _params(result)
    try:
        m, k = p["m"], p["k"]
        if model == "circle":
            th, w = float(it.get("theta0", 0.0)), float(it.get("omega0", 1.0))
            L = p.get("L", 0.0)
            return 0.5 * m * w**2 + 0.5 * k * ((np.cos(th) - L) ** 2 + np.sin(th) ** 2)
        x0, v0 = float(it.get("x0", 0.0)), float(it.get("v0", 1.0))
        return 0.5 * m * v0**2 + 0.5 * k * x0**2
    except (KeyError, TypeError, ValueError):
        return None


def _time_label(result) -> str:
    return common.with_unit("time $t = nh$", _unit(result, "time"))


# ---- the oscillator's trajectory ----------------------------------------------------------------


def _symlog_ticks(ax, lin: float, top: float) -> None:
    """Major ticks of a symmetric-log axis: 0, the decade below `lin`, and at most five more a side,
    down from the largest."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullLocator

    first, last = int(np.floor(np.log10(lin))), int(np.floor(np.log10(top)))
    stride = max(1, int(np.ceil((last - first) / 5)))
    decades = sorted({first, *range(last, first, -stride)})
    ticks = [0.0] + [s * 10.0**d for d in decades for s in (-1, 1)]

    def fmt(v, _pos):
        if v == 0:
            return "0"
        d = int(round(np.log10(abs(v))))
        return ("$-" if v < 0 else "$") + (f"10^{{{d}}}$" if d else "1$")

    ax.yaxis.set_major_locator(FixedLocator(sorted(ticks)))
    ax.yaxis.set_major_formatter(FuncFormatter(fmt))
    ax.yaxis.set_minor_locator(NullLocator())


def _symlog_limits(ax, data: np.ndarray, bounded: float, unit: str) -> None:
    """y-limits holding every point of `data`; symmetric-log (linear within 1.5 `bounded`, shaded)
    when the data's range exceeds 10 `bounded`, else linear."""
    lo, hi = float(np.min(data)), float(np.max(data))
    top = max(abs(lo), abs(hi))
    if bounded > 0 and top > 10 * bounded:
        lin = 1.5 * bounded
        decades = np.log10(top / lin)
        ax.set_yscale("symlog", linthresh=lin, linscale=max(1.0, 0.5 * decades))

        def pad(v):
            return v * 10 ** (0.05 * decades) if abs(v) > lin else v + np.sign(v) * 0.1 * lin

        ax.set_ylim(pad(lo) if lo < 0 else -0.1 * lin, pad(hi) if hi > 0 else 0.1 * lin)
        _symlog_ticks(ax, lin, top)
        ax.axhspan(
            -lin,
            lin,
            color="0.9",
            zorder=0,
            lw=0,
            label=f"linear part of the axis, $|x| < {_num(lin)}$ {unit}",
        )
    else:
        span = hi - lo or 1.0
        ax.set_ylim(lo - 0.08 * span, hi + 0.08 * span)


def _oscillator_trajectory(axes, result, names) -> None:
    """(a) the whole run, (b) its first `ZOOM_PERIODS` periods (when the run is longer)."""
    naxes = len(result.axes)
    x = _first_point(common.read(result, "vi_x"), naxes)
    t = common.read(result, "time")
    p = _params(result)
    period = 2 * np.pi * np.sqrt(p.get("m", 1.0) / p.get("k", 1.0))
    ref = [i for i, n in enumerate(names) if n in VARIATIONAL] or list(range(len(names)))
    finite_ref = x[ref][np.isfinite(x[ref])]
    bounded = float(np.max(np.abs(finite_ref))) if finite_ref.size else 0.0
    xunit = _unit(result, "vi_x")
    windows = [np.ones(t.size, bool)]
    if len(axes) > 1:
        windows.append(t <= ZOOM_PERIODS * period + 1e-12 * period)
    for k, (ax, keep) in enumerate(zip(axes, windows, strict=True)):
        few = keep.sum() <= 200
        for i, n in enumerate(names):
            xi = x[i][keep]
            top = np.max(np.abs(xi[np.isfinite(xi)])) if np.isfinite(xi).any() else np.nan
            ax.plot(
                t[keep],
                xi,
                ".-" if few else "-",
                ms=3,
                lw=1.0 if few else 0.6,
                color=SCHEME_COLORS[n],
                label=f"{SCHEME_LABELS[n]}\n" + rf"$\max|x| = {_num(top)}$ {xunit}",
                rasterized=not few,
                zorder=3 if n in VARIATIONAL else 2,
            )
        drawn = x[:, keep]
        _symlog_limits(ax, drawn[np.isfinite(drawn)], bounded, xunit)
        ax.set_xlabel(_time_label(result))
        ax.set_ylabel(common.with_unit("position $x$", xunit))
        ax.set_xlim(t[keep][0], t[keep][-1])
        ax.grid(alpha=0.3)
        if k == 0:
            ax.set_title("trajectory: the whole run")
            common.legend_outside(ax)
        else:
            ax.set_title(f"trajectory: the first {ZOOM_PERIODS} periods $2\\pi\\sqrt{{m/k}}$")


# ---- the circle's path -----------------------------------------------------------------------------


def _circle_path(ax, result, names) -> None:
    naxes = len(result.axes)
    x = _first_point(common.read(result, "vi_x"), naxes)
    y = _first_point(common.read(result, "vi_y"), naxes)
    unit = _unit(result, "vi_x")
    steps = (
        np.asarray(result.file["step"][...]) if "step" in result.file else np.arange(x.shape[-1])
    )
    p = _params(result)
    phi = np.linspace(0, 2 * np.pi, 721)
    # the unit circle first (the tests read it as the panel's first line), drawn above the paths
    ax.plot(np.cos(phi), np.sin(phi), label="unit circle $x^2 + y^2 = 1$", **CIRCLE_STYLE)
    for i, n in enumerate(names):
        ok = np.isfinite(x[i]) & np.isfinite(y[i])
        r = np.hypot(x[i][ok], y[i][ok])
        if r.size and np.max(np.abs(r - 1)) < 1e-6:
            rtext = rf"$|r - 1| \leq {_num(max(np.max(np.abs(r - 1)), 1e-300), 2)}$ {unit}"
        elif r.size:
            rtext = rf"${_num(r.min())} \leq r \leq {_num(r.max())}$ {unit}"
        else:
            rtext = "no finite step"
        label = f"{SCHEME_LABELS[n]}\n{rtext}"
        theta = np.degrees(np.unwrap(np.arctan2(y[i][ok], x[i][ok])))
        if theta.size > 1 and np.ptp(theta) < 360:  # a swing (a pendulum), not a revolution
            label += f"\nswings in ${theta.min():.1f}° \\leq \\theta \\leq {theta.max():.1f}°$"
        outside = np.flatnonzero(ok & (np.hypot(x[i], y[i]) > FRAME_RADIUS))
        if outside.size:
            label += (
                f"\nleaves the frame ($r > {FRAME_RADIUS:g}$ {unit}) at step {steps[outside[0]]}"
            )
        if not ok.all():
            label += f"\nnot finite from step {steps[np.flatnonzero(~ok)[0]]}"
        dots = ok.sum() > DOTS_ABOVE and n not in VARIATIONAL
        if dots:
            ax.plot(
                x[i],
                y[i],
                ".",
                ms=1.2,
                alpha=0.6,
                color=SCHEME_COLORS[n],
                label=label,
                rasterized=True,
                zorder=2,
            )
        elif ok.sum() > DOTS_ABOVE:  # on the circle: a thick line the dashed circle runs along
            ax.plot(
                x[i],
                y[i],
                "-",
                lw=3.0,
                color=SCHEME_COLORS[n],
                label=label,
                rasterized=True,
                zorder=3,
            )
        else:
            ax.plot(x[i], y[i], ".-", ms=3, lw=0.8, color=SCHEME_COLORS[n], label=label, zorder=3)
    x0, y0 = x[0][0], y[0][0]
    ax.scatter(
        [x0],
        [y0],
        s=30,
        marker="o",
        facecolor="white",
        edgecolor="black",
        zorder=7,
        label=f"start $(x_0, y_0) = ({x0:.3g}, {y0:.3g})$",
    )
    L = p.get("L", 0.0)
    ax.scatter(
        [L],
        [0.0],
        s=50,
        marker="+",
        color="black",
        zorder=7,
        linewidths=1.2,
        label=f"centre of the potential $(L, 0) = ({L:g}, 0)$",
    )
    framed = np.isfinite(x) & np.isfinite(y) & (np.hypot(x, y) <= FRAME_RADIUS)
    xs = np.concatenate([[-1, 1, L], x[framed]])
    ys = np.concatenate([[-1, 1], y[framed]])
    for lim, v in ((ax.set_xlim, xs), (ax.set_ylim, ys)):
        span = v.max() - v.min()
        lim(v.min() - 0.06 * span, v.max() + 0.06 * span)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(common.with_unit("$x$", unit))
    ax.set_ylabel(common.with_unit("$y$", _unit(result, "vi_y")))
    ax.set_title("path in the plane")
    ax.grid(alpha=0.3)
    common.legend_outside(ax, title=r"$r = \sqrt{x^2 + y^2}$, $\theta = \mathrm{atan2}(y, x)$")
    for handle in ax.get_legend().legend_handles:  # the dots of a long run, visible in the key
        if getattr(handle, "get_marker", lambda: None)() == "." and handle.get_markersize() < 3:
            handle.set_markersize(6)
            handle.set_alpha(1.0)


# ---- the energy ------------------------------------------------------------------------------------


def _energy_scale(e: np.ndarray) -> bool:
    """Whether the energies (every scheme) need a log axis: they span more than three decades."""
    finite = e[np.isfinite(e) & (e > 0)]
    return bool(finite.size and finite.max() / finite.min() > 1e3)


def _darker(colour: str, by: float = 0.45) -> tuple:
    """`colour` mixed with black: the rolling mean's, against the scheme's light energy line."""
    from matplotlib.colors import to_rgb

    return tuple((1 - by) * c for c in to_rgb(colour))


def _energy_lines(ax, result, names, which, window, with_means: bool, log: bool) -> None:
    """Schemes `which` (indices): the energy (light, when its rolling mean is drawn over it) and its
    rolling mean (a darker shade of the scheme's colour)."""
    naxes = len(result.axes)
    e = _first_point(common.read(result, "vi_energy"), naxes)
    t = common.read(result, "time")
    unit = _unit(result, "vi_energy")
    for i in which:
        n, series = names[i], e[i]
        count = _finite_prefix(series)
        head = series[:count]
        spread = float(np.ptp(head)) if count else np.nan
        constant = count and spread <= CONSTANT_RTOL * max(1.0, float(np.max(np.abs(head))))
        mean_drawn = with_means and count > 3 * window and not constant
        label = SCHEME_LABELS[n]
        if constant:
            label += f"\n$E$ constant to ${_num(max(spread, 1e-300), 2)}$ {unit}"
        elif log and count > 1 and head[0] > 0 and head[-1] / head[0] > 1e3:
            growth = (head[-1] / head[0]) ** (1.0 / (count - 1))
            label += f"\n$E$ grows $\\times {growth:.4g}$ per step,\nto ${_num(head[-1])}$ {unit}"
        ax.plot(
            t,
            series,
            lw=0.5 if mean_drawn else 1.2,
            alpha=0.35 if mean_drawn else 1.0,
            color=SCHEME_COLORS[n],
            label=label,
            rasterized=series.size > DOTS_ABOVE,
            zorder=2,
        )
        if mean_drawn:
            mean = rolling_mean(series, window)
            ax.plot(
                t[window - 1 : count],
                mean,
                lw=1.4,
                color=_darker(SCHEME_COLORS[n]),
                label=(
                    f"{SCHEME_LABELS[n]}:\nrolling mean over {window} steps,"
                    f"\n${_num(mean.min(), 4)}$ to ${_num(mean.max(), 4)}$ {unit}"
                ),
                zorder=4,
            )


def _energy_panels(axes, result, names, window) -> None:
    """(a) every scheme (log axis when needed); (b), when (a) is logarithmic, the variational
    schemes on a linear axis with their rolling means."""
    naxes = len(result.axes)
    e = _first_point(common.read(result, "vi_energy"), naxes)
    unit = _unit(result, "vi_energy")
    model = str(result.attrs.get("model", ""))
    e0 = _initial_energy(result, model)
    log = _energy_scale(e)
    variational = [i for i, n in enumerate(names) if n in VARIATIONAL]
    panels = [(axes[0], list(range(len(names))), not log, log)]
    if len(axes) > 1:
        panels.append((axes[1], variational, True, False))
    for k, (ax, which, means, logscale) in enumerate(panels):
        _energy_lines(ax, result, names, which, window, means, logscale)
        if e0 is not None:
            ax.axhline(
                e0,
                color="black",
                lw=0.9,
                ls=":",
                zorder=3,
                label=f"energy of the exact solution,\n$E_0 = {_num(e0)}$ {unit}",
            )
        if logscale:
            ax.set_yscale("log")
        ax.set_xlabel(_time_label(result))
        ax.set_ylabel(common.with_unit("total energy $E$", unit))
        if k == 0:
            ax.set_title("energy")
        else:
            ax.set_title("energy of the variational integrator, linear scale")
        ax.grid(alpha=0.3)
        t = common.read(result, "time")
        ax.set_xlim(t[0], t[-1])
        common.legend_outside(ax)


# ---- the figure ------------------------------------------------------------------------------------


def _caption(result, spec, names) -> str:
    """The suptitle: the config's description, then the parameters and the run in mathtext."""
    model = str(result.attrs.get("model", ""))
    p, it = _params(result), _integrate(result)
    parts = [
        f"${k} = {v:g}$" + (f" {PARAM_UNITS[k]}" if k in PARAM_UNITS else "")
        for k, v in sorted(p.items(), key=lambda kv: "mkL".find(kv[0]))
    ]
    run = []
    if "h" in it:
        run.append(f"$h = {float(it['h']):g}$ s")
    if "steps" in it:
        run.append(f"{int(float(it['steps'])):,} steps")
    if model == "circle":
        ic = (
            rf"from $\theta_0 = {float(it.get('theta0', 0.0)):g}$ rad, "
            rf"$\omega_0 = {float(it.get('omega0', 1.0)):g}$ rad/s"
        )
    else:
        ic = f"from $(x_0, v_0) = ({float(it.get('x0', 0.0)):g}, {float(it.get('v0', 1.0)):g})$"
    status = _first_point(common.read(result, "vi_status"), len(result.axes))
    bad = [
        f"{SCHEME_LABELS.get(n, n)}: {('failed step', 'blew up', 'folded step')[s - 1]}"
        for n, s in zip(names, status, strict=True)
        if s > 0
    ]
    head = common.title(result, spec, str(result.attrs.get("name", "")))
    line = ", ".join(parts) + ("; " + ", ".join(run) + " " + ic if run else "")
    return f"{head}\n{line}" + (f"  [{'; '.join(bad)}]" if bad else "")


def figure(result, spec=None, kind: str | None = None):
    """The trajectory and energy panels (`kind` "vi_trajectory" or "vi_energy": that one only)."""
    spec = spec or PlotSpec()
    kind = kind or spec.kind or "vi"
    names = _scheme_names(result)
    model = str(result.attrs.get("model", ""))
    e = _first_point(common.read(result, "vi_energy"), len(result.axes))
    groups = []  # columns of panels: (what, rows)
    if kind in ("vi", "vi_trajectory"):
        if model == "circle":
            groups.append(("path", 1))
        else:
            t = common.read(result, "time")
            p = _params(result)
            period = 2 * np.pi * np.sqrt(p.get("m", 1.0) / p.get("k", 1.0))
            groups.append(("trajectory", 2 if t[-1] > 2 * ZOOM_PERIODS * period else 1))
    if kind in ("vi", "vi_energy"):
        vi_panel = _energy_scale(e) and any(n in VARIATIONAL for n in names)
        groups.append(("energy", 2 if vi_panel else 1))
    rows = max(r for _, r in groups)
    width = {"path": 7.8, "trajectory": 9.6, "energy": 9.6}
    height = 5.6 if rows == 1 else 3.9 * rows
    fig, axs = plt.subplots(
        rows,
        len(groups),
        figsize=(sum(width[g] for g, _ in groups), height),
        squeeze=False,
    )
    drawn = []
    for col, (what, n_rows) in enumerate(groups):
        mine = [axs[r][col] for r in range(n_rows)]
        for r in range(n_rows, rows):
            axs[r][col].set_visible(False)
        if what == "path":
            _circle_path(mine[0], result, names)
        elif what == "trajectory":
            _oscillator_trajectory(mine, result, names)
        else:
            _energy_panels(mine, result, names, _window(result))
        drawn += mine
    if len(drawn) > 1:  # in the figure's order of panels (row by row)
        common.label_panels([ax for ax in fig.axes if any(ax is d for d in drawn)])
    if [g for g, _ in groups] == ["path"]:  # one path panel: the figure's height fits its shape
        x0, x1 = drawn[0].get_xlim()
        y0, y1 = drawn[0].get_ylim()
        fig.set_size_inches(
            width["path"], float(np.clip(4.4 * (y1 - y0) / (x1 - x0) + 1.5, 3.8, 6.6))
        )
    fig.suptitle(_caption(result, spec, names), fontsize=9)
    return common.finish(fig)
