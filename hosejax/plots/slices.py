"""Three or more swept axes: 2-D slices over the first two axes, at a few values of the third and fourth
(the others at their middle value): the number of stable equilibria and the largest stable one.
`slices` returns the figures by name suffix ("stable", "largest_stable"; or "real")."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap

from hosejax import drawing as common
from hosejax.spec import PlotSpec

#: a discrete map for counts 0-4
COUNTS = ListedColormap(["#f7f7f7", "#c6dbef", "#6baed6", "#2171b5", "#08306b"])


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
            ("stable", n_stable, "number of stable equilibria", COUNTS, (-0.5, 4.5)),
            ("largest_stable", largest, f"largest stable: {xlabel}", "coolwarm", None),
        ]
    else:
        quantities = [
            ("real", np.isfinite(x).sum(axis=-1), "number of real equilibria", COUNTS, (-0.5, 4.5))
        ]
    figures = {}
    fixed_rest = ", ".join(f"{axes[i]}={values[i][j]:g}" for i, j in rest.items())
    for tag, q, label, cmap, lim in quantities:
        fig, axs = plt.subplots(
            len(rows),
            len(cols),
            figsize=(3.6 * len(cols) + 1.2, 3.0 * len(rows)),
            squeeze=False,
            sharex=True,
            sharey=True,
        )
        if lim is None:
            finite = q[np.isfinite(q)]
            lim = (np.percentile(finite, 1), np.percentile(finite, 99)) if finite.size else (0, 1)
        for i, r in enumerate(rows):
            for j, c in enumerate(cols):
                ax = axs[i, j]
                mesh = ax.pcolormesh(
                    X, Y, take(q, r, c), shading="nearest", cmap=cmap, vmin=lim[0], vmax=lim[1]
                )
                head = f"{axes[2]}={values[2][r]:g}"
                if c is not None:
                    head += f", {axes[3]}={values[3][c]:g}"
                ax.set_title(head, fontsize=8)
                if i == len(rows) - 1:
                    ax.set_xlabel(common.axis_label(axes[0], result))
                if j == 0:
                    ax.set_ylabel(common.axis_label(axes[1], result))
        fig.colorbar(mesh, ax=axs, label=label, shrink=0.9)
        fig.suptitle(
            f"{common.title(result, spec, name)}: {label}"
            + (f" ({fixed_rest})" if fixed_rest else ""),
            fontsize=9,
        )
        figures[tag] = common.finish(fig, tight=False)  # the colorbar spans the grid
    return figures
