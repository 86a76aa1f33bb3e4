"""Two swept axes: equilibrium surfaces (Figs 3.6, 3.7), stability surfaces with the plane Re r = 0
(Figs 3.8, 3.9), and a map of the number of real equilibria with the saddle-node curves. Each function
returns its `Figure`; `ax`, if given, is the panel to draw on (a 3-D one for the surfaces)."""

from __future__ import annotations

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.lines import Line2D

from hosejax import drawing as common
from hosejax.spec import PlotSpec


def _grid(result):
    a0, a1 = result.axes
    v0, v1 = result.axis(a0), result.axis(a1)
    X, Y = np.meshgrid(v0, v1, indexing="ij")
    return a0, a1, X, Y


def _finish_3d(ax, result, a0, a1, zlabel):
    ax.set_xlabel(common.axis_label(a0, result))
    ax.set_ylabel(common.axis_label(a1, result))
    ax.set_zlabel(zlabel)
    ax.view_init(elev=24, azim=-128)


def equilibrium_surface(result, spec=None, ax=None):
    spec = spec or PlotSpec()
    own = ax is None
    a0, a1, X, Y = _grid(result)
    x, xlabel = common.equilibria(result)
    branches = common.selected_branches(spec, x.shape[-1])
    fig, ax = common.new_figure_3d(ax)
    handles = []
    for b in branches:
        Zb = x[..., b]
        if not np.isfinite(Zb).any():
            continue
        ax.plot_surface(
            X,
            Y,
            Zb,
            color=common.color(b),
            alpha=0.55 if b else 0.25,
            linewidth=0,
            antialiased=True,
            rstride=max(1, X.shape[0] // 60),
            cstride=max(1, X.shape[1] // 60),
        )
        handles.append(Line2D([], [], color=common.color(b), lw=6, label=common.branch_label(b)))
    _finish_3d(ax, result, a0, a1, xlabel)
    ax.legend(handles=handles, fontsize=8, loc="upper left")
    ax.set_title(
        f"{common.title(result, spec, 'equilibrium surfaces')}\n{common.fixed_text(result)}",
        fontsize=9,
    )
    return common.finish(fig, own)


def stability_surface(result, spec=None, ax=None):
    spec = spec or PlotSpec()
    own = ax is None
    a0, a1, X, Y = _grid(result)
    eig = common.read(result, "eig_re")
    branches = common.selected_branches(spec, eig.shape[-2])
    fig, ax = common.new_figure_3d(ax)
    handles = []
    values = []
    for b in branches:
        for m in range(eig.shape[-1]):
            Zb = eig[..., b, m]
            if not np.isfinite(Zb).any():
                continue
            values.append(Zb[np.isfinite(Zb)])
            ax.plot_surface(
                X,
                Y,
                Zb,
                color=common.color(b),
                alpha=0.6 if m == 0 else 0.3,
                linewidth=0,
                rstride=max(1, X.shape[0] // 60),
                cstride=max(1, X.shape[1] // 60),
            )
        handles.append(
            Line2D([], [], color=common.color(b), lw=6, label=f"{common.branch_label(b)}: Re r")
        )
    ax.plot_wireframe(
        X,
        Y,
        np.zeros_like(X),
        color="0.55",
        linewidth=0.4,
        rstride=max(1, X.shape[0] // 12),
        cstride=max(1, X.shape[1] // 12),
    )
    ax.plot_surface(X, Y, np.zeros_like(X), color="0.9", alpha=0.25, linewidth=0)
    handles.append(Line2D([], [], color="0.55", lw=1, label="plane Re r = 0 (grid)"))
    if values:
        allv = np.concatenate(values)
        lo, hi = np.percentile(allv, [1, 99])
        ax.set_zlim(min(lo, -0.1 * abs(hi)), max(hi, 0.1 * abs(lo)))
    _finish_3d(ax, result, a0, a1, "Re $r$")
    ax.legend(handles=handles, fontsize=8, loc="upper left")
    ax.set_title(
        f"{common.title(result, spec, 'stability surfaces')}\n"
        "a branch is stable where all its surfaces lie below the gridded plane Re r = 0",
        fontsize=9,
    )
    return common.finish(fig, own)


def fold_map(result, spec=None, ax=None):
    spec = spec or PlotSpec()
    own = ax is None
    a0, a1, X, Y = _grid(result)
    x, _ = common.equilibria(result)
    n_real = np.isfinite(x[..., 1:]).sum(axis=-1)
    fold_axis = str(result.attrs["fold_axis"])
    other = a1 if fold_axis == a0 else a0
    folds = common.read(result, f"fold_{fold_axis}")  # (other, fold)
    ov = result.axis(other)
    fig, ax = common.new_figure(ax, figsize=(7, 5))
    cmap = ListedColormap(["#f2f2f2", "#cfe2f3", "#fde9c9", "#d9ead3"])
    mesh = ax.pcolormesh(X, Y, n_real, shading="nearest", cmap=cmap, vmin=-0.5, vmax=3.5)
    cbar = fig.colorbar(mesh, ax=ax, ticks=[0, 1, 2, 3])
    cbar.set_label("real roots of the cubic (3.45)")
    for k in range(folds.shape[-1]):
        f = folds[:, k]
        if fold_axis == a0:
            ax.plot(f, ov, "k-", lw=1.6, label="saddle-node" if k == 0 else None)
        else:
            ax.plot(ov, f, "k-", lw=1.6, label="saddle-node" if k == 0 else None)
    ax.set_xlabel(common.axis_label(a0, result))
    ax.set_ylabel(common.axis_label(a1, result))
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(
        f"{common.title(result, spec, 'folds')}: saddle-node curves along {fold_axis}", fontsize=9
    )
    return common.finish(fig, own)
