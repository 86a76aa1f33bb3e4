"""The m-point refinement study (`study: refinement`): how the equilibria and their stability change with
the number of segments n, at fixed segment length h and at fixed tube length L = n_0 h.

Four panels: (a) the u0 where x = 0 loses stability against n, both scalings, with the first Hopf point
(the values at the finest n written beside them); (b) the number of stable equilibria against u0 per
n; (c) the largest real part of the eigenvalues at x = 0 against u0 per n; (d) the number of
equilibria found against u0 per n. The colour is n and the line style the scaling (solid: fixed h,
dashed: fixed L), one key beside the panels; counts have integer ticks. `figure` returns the
`Figure`.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D

from hosejax import drawing as common
from hosejax.spec import PlotSpec

SCALING_STYLE = {
    "fixed_h": ("-", "o", "fixed $h$"),
    "fixed_length": ("--", "s", "fixed $L = n_0 h$"),
}


def is_refinement(result) -> bool:
    return "x0_threshold" in result.file


def figure(result, spec=None):
    spec = spec or PlotSpec()
    (axis,) = result.axes
    v = result.axis(axis)
    ns = np.asarray(result.file["n_segments"][...], dtype=int)
    scalings = [s.decode() if isinstance(s, bytes) else str(s) for s in result.file["scaling"][...]]
    threshold = common.read(result, "x0_threshold")  # (n, scaling)
    hopf = common.read(result, "hopf_first")
    n_stable = common.read(result, "n_stable")  # (n, scaling, axis)
    lead = common.read(result, "lead_re_x0")
    n_eq = common.read(result, "n_equilibria")
    colors = plt.cm.viridis(np.linspace(0.0, 0.85, len(ns)))
    unit = common.unit_text(str(result.file[axis].attrs.get("units", "")))
    unit = "" if unit in ("", "1") else f" {unit}"

    fig, axs = plt.subplots(2, 2, figsize=(12.5, 9))
    ax = axs[0, 0]
    for j, s in enumerate(scalings):
        ls, marker, label = SCALING_STYLE.get(s, ("-", "o", s))
        ax.plot(ns, threshold[:, j], ls=ls, marker=marker, color="black",
                label=f"$x = 0$ loses stability, {label}")  # fmt: skip
        rows = [(threshold[:, j], "black")]
        if np.isfinite(hopf[:, j]).any():
            ax.plot(ns, hopf[:, j], ls=ls, marker=marker, mfc="none",
                    color=common.OKABE_ITO["vermillion"],
                    label=f"first Hopf point, {label}")  # fmt: skip
            rows.append((hopf[:, j], common.OKABE_ITO["vermillion"]))
        for values, colour in rows:  # the value at the finest n, written beside it
            ok = np.nonzero(np.isfinite(values))[0]
            if ok.size:
                k = ok[-1]
                ax.annotate(f"{values[k]:.4f}{unit}", xy=(ns[k], values[k]), xytext=(6, -3 if
                            j == 0 else 5), textcoords="offset points", fontsize=7,
                            color=colour, va="center")  # fmt: skip
    missing = [int(n) for n, h in zip(ns, hopf, strict=True) if not np.isfinite(h).any()]
    if missing and np.isfinite(hopf).any():  # say why the Hopf curves stop short
        lo, hi = float(v.min()), float(v.max())
        which = ", ".join(map(str, missing))
        ax.text(0.02, 0.55, f"no Hopf point in ${lo:g} \\leq u_0 \\leq {hi:g}$ at $n = {which}$",
                transform=ax.transAxes, fontsize=7, color=common.OKABE_ITO["vermillion"])  # fmt: skip
    ax.set_xlabel("number of segments $n$")
    ax.set_ylabel(common.axis_label(axis, result))
    ax.set_title("(a) stability thresholds")
    ax.set_xticks(ns)
    ax.set_xlim(ns[0] - 0.5, ns[-1] + 1.5)  # room for the values written at the right
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="center right")

    panels = (
        (axs[0, 1], n_stable, "number of stable equilibria", "(b) stable equilibria", False),
        (axs[1, 0], lead, r"largest $\mathrm{Re}\,r$ at $x = 0$",
         "(c) leading eigenvalue of $x = 0$", False),
        (axs[1, 1], n_eq, "number of equilibria found", "(d) equilibria in the search box", True),
    )  # fmt: skip
    for ax, values, ylabel, title, log in panels:
        for i, n in enumerate(ns):
            for j, s in enumerate(scalings):
                ls = SCALING_STYLE.get(s, ("-",))[0]
                ax.plot(v, values[i, j], ls=ls, color=colors[i], lw=1.4,
                        label=f"$n = {n}$" if j == 0 else None)  # fmt: skip
        if values is lead:
            ax.axhline(0.0, color="gray", lw=1.0)
            ax.annotate(r"$\mathrm{Re}\,r = 0$", xy=(1.0, 0.0), xycoords=("axes fraction", "data"),
                        xytext=(-4, 4), textcoords="offset points", ha="right", fontsize=8,
                        color="0.35")  # fmt: skip
            finite = lead[np.isfinite(lead)]
            if finite.size:
                lo, hi = np.percentile(finite, [1, 99])
                pad = 0.1 * (hi - lo + 1e-9)
                ax.set_ylim(lo - pad, hi + pad)
        else:
            if log:
                ax.set_yscale("log")
            common.integer_ticks(ax.yaxis, log)
        ax.set_xlabel(common.axis_label(axis, result))
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.grid(alpha=0.3)
        if result.spacing(axis) == "log":
            ax.set_xscale("log")
    # one key for (b)-(d), outside the panels: the colour is n, the line style the scaling
    handles = [
        Line2D([], [], color=colors[i], lw=1.8, label=f"$n = {n}$") for i, n in enumerate(ns)
    ]
    handles += [
        Line2D([], [], color="0.3", ls=SCALING_STYLE.get(s, ("-",))[0], lw=1.4,
               label=SCALING_STYLE.get(s, ("-", "o", s))[2])
        for s in scalings
    ]  # fmt: skip
    fig.legend(handles=handles, loc="center right", fontsize=8, title="(b)–(d)",
               title_fontsize=8, bbox_to_anchor=(1.0, 0.5))  # fmt: skip
    fig.suptitle(
        f"{common.title(result, spec, 'm-point refinement study')}\n"
        f"{common.params_text(result)}; fixed $L = n_0 h$ with $n_0 = {int(ns[0])}$",
        fontsize=9,
    )
    fig.tight_layout(rect=(0.0, 0.0, 0.88, 1.0))
    return common.finish(fig, tight=False)
