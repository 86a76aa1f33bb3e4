"""Trajectory ensembles (Fig 3.1): x(tau) for every initial condition, coloured by the equilibrium each
settled on; diverged or singular trajectories dashed up to where they stopped, with a cross there.
`trajectories` returns the `Figure` (drawn on `ax` if one is given)."""

from __future__ import annotations

import numpy as np
from matplotlib.lines import Line2D

from hosejax import drawing as common
from hosejax.spec import PlotSpec

STOPPED_COLOR = common.OKABE_ITO["vermillion"]
STATUS_LABELS = {1: "diverged", 2: "singular (A + 1 + βZx = 0)", 3: "step limit", 4: "failed"}


def trajectories(result, spec=None, ax=None):
    spec = spec or PlotSpec()
    own = ax is None
    t = result.axis("time")
    x, ylabel = common.trajectories(result)  # (*axes, ic, time)
    status = common.read(result, "traj_status")
    settled = common.read(result, "traj_settled_branch")
    t_end = common.read(result, "traj_t_end")
    naxes = len(result.axes)
    # one panel: the first grid point (a sweep over parameters has one ensemble per point)
    index = (0,) * naxes
    x, status, settled, t_end = x[index], status[index], settled[index], t_end[index]
    x_eq = common.equilibria(result)[0][index] if "x_eq" in result.file else None
    stable = common.read(result, "stable")[index] if "stable" in result.file else None

    fig, ax = common.new_figure(ax, figsize=(8, 5.2))
    for i in range(x.shape[0]):
        if status[i] == 0:
            c = common.color(int(settled[i])) if settled[i] >= 0 else "0.5"
            ax.plot(t, x[i], color=c, lw=1.1)
        else:
            ok = np.isfinite(x[i])
            ax.plot(t[ok], x[i][ok], color=STOPPED_COLOR, lw=1.1, ls="--")
            if ok.any():
                ax.plot(t[ok][-1], x[i][ok][-1], "x", color=STOPPED_COLOR, ms=7)
    handles = []
    for b in sorted({int(b) for b in settled if b >= 0}):
        handles.append(
            Line2D([], [], color=common.color(b), label=f"settled on {common.branch_label(b)}")
        )
    if ((settled < 0) & (status == 0)).any():
        handles.append(Line2D([], [], color="0.5", label="not settled by t1"))
    for code in sorted({int(s) for s in status if s != 0}):
        n = int((status == code).sum())
        handles.append(
            Line2D(
                [],
                [],
                color=STOPPED_COLOR,
                ls="--",
                marker="x",
                label=f"{STATUS_LABELS.get(code, code)} ({n}), drawn until it stopped",
            )
        )
    if x_eq is not None:
        for b, xe in enumerate(x_eq):
            if np.isfinite(xe):
                style = "-" if stable is not None and stable[b] == 1 else ":"
                ax.axhline(xe, color=common.color(b), lw=0.8, ls=style, alpha=0.7)
    ax.set_xlabel(r"time $\tau = t/T$")
    ax.set_ylabel(ylabel)
    # frame the trajectories that completed and the equilibria; stopped ones run off the frame
    ok_values = x[status == 0]
    framed = ok_values[np.isfinite(ok_values)]
    if x_eq is not None:
        framed = np.concatenate([framed, x_eq[np.isfinite(x_eq)]])
    if framed.size:
        lo, hi = framed.min(), framed.max()
        pad = 0.08 * (hi - lo + 1e-9)
        ax.set_ylim(lo - pad, hi + pad)
    ax.grid(alpha=0.3)
    ax.legend(handles=handles, fontsize=8, loc="best")
    where = ", ".join(f"{a}={result.axis(a)[0]:g}" for a in result.axes)
    ax.set_title(
        f"{common.title(result, spec, 'trajectories')}\n{common.fixed_text(result)}"
        + (f", {where}" if where else ""),
        fontsize=9,
    )
    return common.finish(fig, own)
