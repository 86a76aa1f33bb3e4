"""Three or more swept axes: 2-D slices over the first two axes, at a few values of the third and fourth
(the others at their middle value): the number of stable equilibria and the largest stable one.
`slices` returns the figures by name suffix ("stable", "largest_stable"; or "real").

Each panel is titled with its slice's values in mathtext with units, rounded to 3 significant digits
(`surfaces.value_text`); every panel has its axis labels; the counts have a discrete colour bar with
exactly the counts that occur (integer ticks); cells where the largest stable equilibrium does not
exist (no stable equilibrium there) are grey, and the figure says so."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap

from hosejax import drawing as common
from hosejax.plots.surfaces import value_text
from hosejax.spec import PlotSpec

#: a discrete map for counts 0-4
COUNTS = ListedColormap(["#f7f7f7", "#c6dbef", "#6baed6", "#2171b5", "#08306b"])
#: the colour of cells without a value (no stable equilibrium), and what the figure says of them
MISSING_COLOR = "0.72"
MISSING_NOTE = "grey: no stable equilibrium there"


def count_scale(q: np.ndarray):
    """`(cmap, norm, ticks)` of a discrete colour bar with exactly the counts in `q`."""
    return common.count_scale(q, COUNTS.colors)


def _picks(n: int, k: int = 3) -> list[int]:
    return sorted(set(np.linspace(0, n - 1, min(k, n)).round().astype(int).tolist()))


def slices(result, spec=None, name: str | None = None) -> dict:
    """`{tag: Figure}`, one grid of 2-D slices per quantity (the CLI writes NAME_TAG.png)."""
    spec = spec or PlotSpec()
    name = name or str(result.attrs.get("name", result.path.stem))
    axes = result.axes
    values = [result.axis(a) for a in axes]
    x, xlabel = common.equilibria(result)
    stable = common.read(result, "stable") if "stable" in result.file else None
    rows = _picks(len(values[2]))
    cols = _picks(len(values[3])) if len(axes) > 3 else [None]
    rest = {i: len(values[i]) // 2 for i in range(4, len(axes))}
    X, Y = np.meshgrid(values[0], values[1], indexing="ij")

    def take(arr, r, c):
        index = [slice(None), slice(None), r] + ([c] if c is not None else [])
        index += [rest[i] for i in range(4, len(axes))]
        return arr[tuple(index)]

    quantities = []
    if stable is not None:
        n_stable = (stable == 1).sum(axis=-1)
        largest = np.where(stable == 1, x, -np.inf).max(axis=-1)
        largest = np.where(np.isfinite(largest), largest, np.nan)
        quantities = [
            ("stable", n_stable, "number of stable equilibria", None),
            ("largest_stable", largest, f"largest stable {xlabel}", "viridis"),
        ]
    else:
        quantities = [("real", np.isfinite(x).sum(axis=-1), "number of real equilibria", None)]
    figures = {}
    fixed_rest = ", ".join(value_text(result, axes[i], values[i][j]) for i, j in rest.items())
    for tag, q, label, cmap in quantities:
        fig, axs = plt.subplots(
            len(rows),
            len(cols),
            figsize=(3.7 * len(cols) + 1.4, 3.1 * len(rows) + 0.5),
            squeeze=False,
            sharex=True,
            sharey=True,
        )
        # a fixed layout (cheaper than a constrained one on 9 panels): room for every panel's labels
        top = 1.0 - 0.62 / fig.get_figheight()
        fig.subplots_adjust(left=0.06, right=0.86, bottom=0.06, top=top, wspace=0.28, hspace=0.42)
        ticks = None
        if cmap is None:  # a count: discrete, only the counts that occur
            cmap, norm, ticks = count_scale(take_all(q, rows, cols, take))
        else:
            finite = q[np.isfinite(q)]
            lim = (np.percentile(finite, 1), np.percentile(finite, 99)) if finite.size else (0, 1)
            from matplotlib.colors import Normalize

            norm = Normalize(*lim)
            cmap = plt.get_cmap(cmap).with_extremes(bad=MISSING_COLOR)
        missing = False
        for i, r in enumerate(rows):
            for j, c in enumerate(cols):
                ax = axs[i, j]
                panel = take(q, r, c)
                missing |= bool(np.isnan(panel).any())
                mesh = ax.pcolormesh(
                    X, Y, np.ma.masked_invalid(panel), shading="nearest", cmap=cmap, norm=norm
                )
                head = value_text(result, axes[2], values[2][r])
                if c is not None:
                    head += ", " + value_text(result, axes[3], values[3][c])
                ax.set_title(head, fontsize=8)
                ax.set_xlabel(common.axis_label(axes[0], result), fontsize=8)
                ax.set_ylabel(common.axis_label(axes[1], result), fontsize=8)
                ax.tick_params(labelsize=7, labelbottom=True, labelleft=True)
        common.label_panels(axs.ravel(), fontsize=9)
        cbar = fig.colorbar(mesh, ax=axs, label=label, shrink=0.9, fraction=0.04, pad=0.03)
        if ticks is not None:
            cbar.set_ticks(ticks)
            cbar.set_ticklabels([str(int(k)) for k in ticks])
            cbar.ax.minorticks_off()
        head = f"{common.title(result, spec, name)}: {label}"
        if fixed_rest:
            head += f" ({fixed_rest})"
        if missing:
            head += f"\n{MISSING_NOTE}"
        fig.suptitle(head, fontsize=9)
        figures[tag] = fig  # laid out above: the colour bar spans the grid
    return figures


def take_all(q, rows, cols, take) -> np.ndarray:
    """The values of every panel, stacked (for a colour scale shared by the panels)."""
    return np.stack([take(q, r, c) for r in rows for c in cols])
