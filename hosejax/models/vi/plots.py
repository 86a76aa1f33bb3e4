"""The §1 figures: trajectories and energies of the time-stepping schemes (Figs 1.1-1.6).

Oscillator: x(t) per scheme (Fig 1.1) and the total energy (Fig 1.2). Circle: the path in the (x, y)
plane with the unit circle (Figs 1.3, 1.4, 1.6a) and the energy, with its rolling mean over
`integrate.rolling_window` steps (Figs 1.5, 1.6b). A scheme that blows up is drawn until it leaves the
frame; the energy axis turns logarithmic when the energies span more than three decades. `figure`
returns the `Figure`.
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


def _scheme_names(result) -> list[str]:
    raw = result.file["scheme"][...]
    return [s.decode() if isinstance(s, bytes) else str(s) for s in raw]


def _first_point(arr, naxes):
    return arr[(0,) * naxes]


def _window(result) -> int:
    import yaml

    try:
        block = yaml.safe_load(str(result.attrs["config"]))["integrate"]
        return int(float(block.get("rolling_window", 100)))
    except Exception:
        return 100


def _trajectory_panel(ax, result, names):
    naxes = len(result.axes)
    x = _first_point(common.read(result, "vi_x"), naxes)
    t = common.read(result, "time")
    model = result.attrs.get("model")
    reference = [i for i, n in enumerate(names) if n in ("variational", "polar", "del")]
    if model == "circle":
        y = _first_point(common.read(result, "vi_y"), naxes)
        phi = np.linspace(0, 2 * np.pi, 400)
        ax.plot(np.cos(phi), np.sin(phi), color="0.75", lw=4, zorder=0, label="unit circle")
        for i, n in enumerate(names):
            ax.plot(x[i], y[i], ".-", ms=2, lw=0.6, color=SCHEME_COLORS[n], label=SCHEME_LABELS[n])
        ax.set_aspect("equal")
        finite = np.abs(np.concatenate([x[np.isfinite(x)], y[np.isfinite(y)]]))
        lim = min(max(1.3, np.percentile(finite, 95) * 1.1 if finite.size else 1.3), 4.0)
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        ax.set_title("path in the plane")
    else:
        for i, n in enumerate(names):
            ax.plot(t, x[i], lw=0.9, color=SCHEME_COLORS[n], label=SCHEME_LABELS[n])
        ref = x[reference] if reference else x
        amp = np.nanmax(np.abs(ref[np.isfinite(ref)])) if np.isfinite(ref).any() else 1.0
        ax.set_ylim(-3 * amp, 3 * amp)  # a scheme that explodes runs off the frame
        ax.set_xlabel("time t = n h")
        ax.set_ylabel("x")
        ax.set_title("trajectory")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")


def _energy_panel(ax, result, names, window):
    naxes = len(result.axes)
    e = _first_point(common.read(result, "vi_energy"), naxes)
    t = common.read(result, "time")
    for i, n in enumerate(names):
        ax.plot(t, e[i], lw=0.7, color=SCHEME_COLORS[n], label=SCHEME_LABELS[n])
        ok = np.isfinite(e[i])
        if ok.sum() > 3 * window:
            series = e[i][ok]
            mean = np.convolve(series, np.ones(window) / window, mode="valid")
            ax.plot(
                t[ok][window - 1 :],
                mean,
                lw=1.8,
                ls="--",
                color=SCHEME_COLORS[n],
                label=f"rolling mean over {window} steps",
            )
    finite = e[np.isfinite(e) & (e > 0)]
    if finite.size and finite.max() / finite.min() > 1e3:
        ax.set_yscale("log")
    ax.set_xlabel("time t = n h")
    ax.set_ylabel("total energy")
    ax.set_title("energy")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")


def figure(result, spec=None, kind: str | None = None):
    """The trajectory and energy panels (`kind` "vi_trajectory" or "vi_energy": that one only)."""
    spec = spec or PlotSpec()
    kind = kind or spec.kind or "vi"
    names = _scheme_names(result)
    panels = {"vi_trajectory": ["trajectory"], "vi_energy": ["energy"]}.get(
        kind, ["trajectory", "energy"]
    )
    fig, axs = plt.subplots(1, len(panels), figsize=(6.4 * len(panels), 5.2), squeeze=False)
    for ax, panel in zip(axs[0], panels, strict=True):
        if panel == "trajectory":
            _trajectory_panel(ax, result, names)
        else:
            _energy_panel(ax, result, names, _window(result))
    status = _first_point(common.read(result, "vi_status"), len(result.axes))
    bad = [
        f"{n}: {('failed step', 'blew up', 'folded step')[s - 1]}"
        for n, s in zip(names, status, strict=True)
        if s > 0
    ]
    where = ", ".join(f"{a}={result.axis(a)[0]:g}" for a in result.axes)
    fig.suptitle(
        f"{common.title(result, spec, str(result.attrs.get('name', '')))}\n{common.fixed_text(result)}"
        + (f", {where}" if where else "")
        + (f"  [{'; '.join(bad)}]" if bad else ""),
        fontsize=9,
    )
    return common.finish(fig)
