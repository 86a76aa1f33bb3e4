"""Trajectory ensembles (Fig 3.1): x(tau) for every initial condition, coloured by the equilibrium each
settled on; diverged or singular trajectories dashed up to where they stopped, with a cross there. The
equilibria are thin horizontal lines (solid stable, dotted unstable) with their values written at the
right edge. The legend, outside the panel, lists only what is drawn: one entry per group of
trajectories (its first line carries the label) and per kind of equilibrium line.
`trajectories` returns the `Figure` (drawn on `ax` if one is given)."""

from __future__ import annotations

import numpy as np

from hosejax import drawing as common
from hosejax.spec import PlotSpec

STOPPED_COLOR = common.OKABE_ITO["vermillion"]
STATUS_LABELS = {
    1: "diverged",
    2: r"singular ($A + 1 + \beta Z x = 0$)",
    3: "step limit",
    4: "failed",
}


def _runs(n: int) -> str:
    return f"{n} run" if n == 1 else f"{n} runs"


def _unit_note(result, name: str) -> str:
    """ " (dimensionless)" for a variable declared in units of 1, else " [unit]"."""
    unit = common.unit_of(result, name) if name in result.file else ""
    if unit in ("", "1"):
        return " (dimensionless)"
    return f" [{common.unit_text(unit)}]"


def trajectories(result, spec=None, ax=None):
    spec = spec or PlotSpec()
    own = ax is None
    t = result.axis("time")
    x, ylabel = common.trajectories(result)  # (*axes, ic, time)
    status = common.read(result, "traj_status")
    settled = common.read(result, "traj_settled_branch")
    naxes = len(result.axes)
    # one panel: the first grid point (a sweep over parameters has one ensemble per point)
    index = (0,) * naxes
    x, status, settled = x[index], status[index], settled[index]
    x_eq = common.equilibria(result)[0][index] if "x_eq" in result.file else None
    stable = common.read(result, "stable")[index] if "stable" in result.file else None

    fig, ax = common.new_figure(ax, figsize=(9, 6.4))
    labelled: set = set()

    def once(key, text):
        if key in labelled:
            return None
        labelled.add(key)
        return text

    for i in range(x.shape[0]):
        if status[i] == 0:
            b = int(settled[i])
            if b >= 0:
                value = ""
                if b != 0 and x_eq is not None and np.isfinite(x_eq[b]):
                    value = f" ($x_0 = {x_eq[b]:.4g}$)"
                n = int(((settled == b) & (status == 0)).sum())
                label = once(
                    ("settled", b), f"settled on {common.branch_label(b)}{value}, {_runs(n)}"
                )
                ax.plot(t, x[i], color=common.color(b), lw=1.1, label=label)
            else:
                n = int(((settled < 0) & (status == 0)).sum())
                label = once("unsettled", f"not settled by the end, {_runs(n)}")
                ax.plot(t, x[i], color="0.5", lw=1.1, label=label)
        else:
            code = int(status[i])
            ok = np.isfinite(x[i])
            n = int((status == code).sum())
            label = once(
                ("stopped", code),
                f"{STATUS_LABELS.get(code, str(code))}, {_runs(n)}, drawn until it stopped",
            )
            ax.plot(t[ok], x[i][ok], color=STOPPED_COLOR, lw=1.1, ls="--", label=label)
            if ok.any():
                ax.plot(t[ok][-1], x[i][ok][-1], "x", color=STOPPED_COLOR, ms=7)
    if x_eq is not None:
        for b, xe in enumerate(x_eq):
            if not np.isfinite(xe):
                continue
            is_stable = stable is not None and stable[b] == 1
            kind = "stable" if is_stable else ("unstable" if stable is not None else "")
            label = once(("eq", kind), f"{kind} equilibrium".strip() if kind else "equilibrium")
            ax.axhline(
                xe,
                color=common.color(b),
                lw=0.9,
                ls="-" if is_stable or stable is None else ":",
                alpha=0.8,
                label=label,
            )
            ax.annotate(
                f"{xe:.4g}",
                xy=(1.0, xe),
                xycoords=("axes fraction", "data"),
                xytext=(3, 0),
                textcoords="offset points",
                fontsize=7,
                color=common.color(b),
                va="center",
                ha="left",
                annotation_clip=True,
            )
    ax.set_xlabel(r"time $\tau = t/T$" + _unit_note(result, "time"))
    ax.set_ylabel(ylabel + _unit_note(result, "traj_x"))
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
    handles = [h for h in ax.lines if h.get_label() and not h.get_label().startswith("_")]
    if handles:
        ax.legend(
            handles=handles,
            loc="upper center",
            bbox_to_anchor=(0.5, -0.13),
            ncol=2,
            fontsize=8,
            frameon=False,
        )
    where = ", ".join(
        f"${common.SYMBOLS.get(a, a).strip('$')} = {result.axis(a)[0]:g}$" for a in result.axes
    )
    ax.set_title(
        f"{common.title(result, spec, 'trajectories')}\n{common.params_text(result)}"
        + (f"; first grid point: {where}" if where else ""),
        fontsize=9,
    )
    return common.finish(fig, own)
