"""The m-point refinement study (`study: refinement`): how the equilibria and their stability change with
the number of segments n, at fixed segment length h and at fixed tube length L = n_0 h.

Four panels: (a) the u0 where x = 0 loses stability against n, both scalings, with the first Hopf point;
(b) the number of stable equilibria against u0 per n; (c) the largest real part of the eigenvalues at
x = 0 against u0 per n; (d) the number of equilibria found against u0 per n. `figure` returns the
`Figure`.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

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

    fig, axs = plt.subplots(2, 2, figsize=(12, 8.6))
    ax = axs[0, 0]
    for j, s in enumerate(scalings):
        ls, marker, label = SCALING_STYLE.get(s, ("-", "o", s))
        ax.plot(
            ns,
            threshold[:, j],
            ls=ls,
            marker=marker,
            color="black",
            label=f"x = 0 loses stability, {label}",
        )
        if np.isfinite(hopf[:, j]).any():
            ax.plot(
                ns,
                hopf[:, j],
                ls=ls,
                marker=marker,
                mfc="none",
                color=common.OKABE_ITO["vermillion"],
                label=f"first Hopf point, {label}",
            )
    ax.set_xlabel("number of segments $n$")
    ax.set_ylabel(common.axis_label(axis, result))
    ax.set_title("(a) stability thresholds")
    ax.set_xticks(ns)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)

    panels = (
        (axs[0, 1], n_stable, "stable equilibria", "(b) number of stable equilibria", False),
        (axs[1, 0], lead, "largest Re $r$ at $x = 0$", "(c) leading eigenvalue of $x = 0$", False),
        (axs[1, 1], n_eq, "equilibria found", "(d) number of equilibria in the search box", True),
    )
    for ax, data, ylabel, title, log in panels:
        for i, n in enumerate(ns):
            for j, s in enumerate(scalings):
                ls = SCALING_STYLE.get(s, ("-",))[0]
                ax.plot(
                    v,
                    data[i, j],
                    ls=ls,
                    color=colors[i],
                    lw=1.4,
                    label=f"n = {n}" if j == 0 else None,
                )
        if data is lead:
            ax.axhline(0.0, color="gray", lw=1.0)
            finite = lead[np.isfinite(lead)]
            if finite.size:
                lo, hi = np.percentile(finite, [1, 99])
                pad = 0.1 * (hi - lo + 1e-9)
                ax.set_ylim(lo - pad, hi + pad)
        if log:
            ax.set_yscale("log")
        common.style_axis(ax, result, axis, ylabel, title)
    fig.suptitle(
        f"{common.title(result, spec, 'm-point refinement study')}\n"
        f"solid: fixed h; dashed: fixed L = n_0 h; {common.fixed_text(result)}",
        fontsize=9,
    )
    return common.finish(fig)
