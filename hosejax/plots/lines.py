"""One swept axis: equilibria against the axis (Fig 3.2), with the real parts of the characteristic
roots beside them in the same branch colours (Figs 3.3-3.5). Each function returns its `Figure`."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from hosejax import drawing as common
from hosejax.spec import PlotSpec


def _axes(ax, with_stability: bool):
    """The figure and its panels: new ones, or `ax` (one axes, or two with the stability panel)."""
    ncols = 2 if with_stability else 1
    if ax is None:
        fig, axs = plt.subplots(1, ncols, figsize=(6.2 * ncols, 4.6), squeeze=False)
        return fig, list(axs[0]), True
    axs = list(np.atleast_1d(np.asarray(ax, dtype=object)).ravel())
    if len(axs) != ncols:
        raise common.PlotError(
            f"this figure has {ncols} panel(s): pass {'two axes' if ncols == 2 else 'one axes'}"
        )
    return axs[0].figure, axs, False


def equilibria(result, spec=None, with_stability: bool = False, ax=None):
    """Equilibria against the one swept axis; with the real parts of the roots beside them if
    `with_stability` (then `ax`, if given, is a pair of axes)."""
    spec = spec or PlotSpec()
    if "dof" in result.dims("x_eq"):
        return equilibria_scatter(result, spec, with_stability, ax=ax)
    (axis,) = result.axes
    v = result.axis(axis)
    x, xlabel = common.equilibria(result)
    stable = common.read(result, "stable") if with_stability else None
    branches = common.selected_branches(spec, x.shape[-1])
    fig, axs, own = _axes(ax, with_stability)
    ax = axs[0]
    for b in branches:
        c = common.color(b)
        if stable is None:
            ax.plot(v, x[:, b], color=c, lw=1.8, label=common.branch_label(b))
        else:
            ax.plot(
                v,
                np.where(stable[:, b] == 1, x[:, b], np.nan),
                color=c,
                label=f"{common.branch_label(b)}, stable",
                **common.STABLE_STYLE,
            )
            ax.plot(
                v,
                np.where(stable[:, b] == 0, x[:, b], np.nan),
                color=c,
                label=f"{common.branch_label(b)}, unstable",
                **common.UNSTABLE_STYLE,
            )
    if "folds" in result.compute:
        folds = common.read(result, f"fold_{axis}")
        fx = common.read(result, f"fold_{axis}_x")
        ok = np.isfinite(folds)
        ax.plot(
            folds[ok], fx[ok], "o", ms=7, mfc="none", mec=common.FOLD_COLOR, label="saddle-node"
        )
    common.style_axis(ax, result, axis, xlabel, "equilibria")
    if with_stability:
        ax = axs[1]
        eig = common.read(result, "eig_re")
        for b in branches:
            for m in range(eig.shape[-1]):
                ax.plot(
                    v,
                    eig[:, b, m],
                    color=common.color(b),
                    lw=1.6 if m == 0 else 1.0,
                    ls="-" if m == 0 else ":",
                    label=f"{common.branch_label(b)}" if m == 0 else None,
                )
        ax.axhline(0.0, color="gray", lw=1.0)
        common.style_axis(
            ax,
            result,
            axis,
            "Re $r$ (both roots)",
            "linear stability: stable where both Re $r$ < 0",
        )
        finite = eig[np.isfinite(eig)]
        if finite.size:  # keep the zero line readable when roots run far out
            lo, hi = np.percentile(finite, [1, 99])
            pad = 0.1 * (hi - lo + 1e-9)
            ax.set_ylim(min(lo - pad, -pad), max(hi + pad, pad))
    if own:
        fig.suptitle(
            f"{common.title(result, spec, result.attrs.get('name', ''))}\n{common.fixed_text(result)}",
            fontsize=9,
        )
    return common.finish(fig, own)


def equilibria_scatter(result, spec=None, with_stability: bool = False, ax=None):
    """The m-point tube: its branches are numbered per point (by descending mean stretch), not followed
    along the axis, so every equilibrium is a dot: the mean stretch of x_1..x_{n-1} and, beside it, the
    largest real part of its eigenvalues; blue where stable, orange where unstable."""
    spec = spec or PlotSpec()
    (axis,) = result.axes
    v = result.axis(axis)
    x, xlabel = common.equilibria(result)  # (axis, branch)
    stable = common.read(result, "stable") if with_stability else np.zeros(x.shape, np.int8)
    V = np.broadcast_to(v[:, None], x.shape)
    fig, axs, own = _axes(ax, with_stability)
    n_dof = result.file["x_eq"].shape[-1]

    def dots(ax, y):
        for flag, style in (
            (0, dict(color=common.UNSTABLE_COLOR, s=5, label="unstable")),
            (1, dict(color=common.STABLE_COLOR, s=14, label="stable")),
        ):
            if not with_stability and flag == 1:
                continue
            pick = (stable == flag) if with_stability else np.isfinite(y)
            pick &= np.isfinite(y)
            ax.scatter(V[pick], y[pick], lw=0, **style)

    dots(axs[0], x)
    common.style_axis(axs[0], result, axis, xlabel, f"equilibria ({n_dof + 1} segments)")
    if with_stability:
        lead = common.read(result, "eig_re")[..., 0]
        dots(axs[1], lead)
        axs[1].axhline(0.0, color="black", lw=1.0)
        common.style_axis(
            axs[1], result, axis, "largest Re $r$", "linear stability: stable where Re $r$ < 0"
        )
        finite = lead[np.isfinite(lead)]
        if finite.size:
            lo, hi = np.percentile(finite, [1, 99])
            pad = 0.1 * (hi - lo + 1e-9)
            axs[1].set_ylim(min(lo - pad, -pad), max(hi + pad, pad))
    if own:
        fig.suptitle(
            f"{common.title(result, spec, result.attrs.get('name', ''))}\n{common.fixed_text(result)}",
            fontsize=9,
        )
    return common.finish(fig, own)
