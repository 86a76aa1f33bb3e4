"""One swept axis: equilibria against the axis (Fig 3.2), with the real parts of the characteristic
roots beside them in the same branch colours (Figs 3.3-3.5). Each function returns its `Figure`.

What the figures mark (read from the result, never recomputed from the model):

- the saddle-node folds: the result's `fold_<axis>` and `fold_<axis>_x` when `folds` was computed,
  otherwise estimated from the samples where two branches appear or vanish together (the squared gap
  of a merging pair is linear in the parameter near a fold); each is annotated with its value, and on
  the Re r panel it sits on Re r = 0 (at a fold one characteristic root is zero);
- the exchange of stability at x0 = 0 (the transcritical crossing, where a root of the cubic passes
  through x = 0): the zero of branch 0's larger Re r, interpolated between the samples.

How the lines are drawn: colour is the branch, the style on the equilibria panel is its stability
(solid stable, dashed unstable) and on the Re r panel which root (solid the larger Re r, dotted the
smaller). A line is never drawn across a gap where its branch does not exist (NaN), nor across a fold
where a branch number passes to another root. Between two samples where a branch's pair of
characteristic roots changes between a complex pair (one real part) and two real roots, the roots
split at a square-root branch point: there, and where two real roots are about to meet, the segment
is drawn through the roots of the pair with its mean and discriminant interpolated linearly between
the samples, so that the split is a cusp at the branch point rather than a vertical jump."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from hosejax import drawing as common
from hosejax.plots.branches import (
    equilibrium_path,
    fold_brackets,
    fold_curve,
    fold_fit,
    folds_from_samples,
    root_paths,
    segment_breaks,
    stability_exchanges,
    styled,
)
from hosejax.spec import PlotSpec

#: the marker of the exchange of stability at x0 = 0 (the transcritical crossing)
TRANSCRITICAL_COLOR = common.OKABE_ITO["reddish_purple"]
#: the Re r axis frames every root unless some run this many times the central 98% span away
CLIP_FACTOR = 10.0
#: the legend's explanation of the two line styles of the Re r panel
ROOT_STYLES = (
    "solid: larger Re $r$, dotted: smaller Re $r$ (one line where they are a complex pair)"
)


def _mark_exchanges(ax, exchanges) -> None:
    """Diamonds at (value, 0) where x0 = 0 exchanges stability with another branch (transcritical)."""
    ax.scatter(
        exchanges,
        np.zeros_like(exchanges),
        marker="D",
        s=36,
        facecolor="white",
        edgecolor=TRANSCRITICAL_COLOR,
        linewidths=1.5,
        zorder=3.5,
        label="$x_0 = 0$ exchanges stability",
    )


# ---- the figures -------------------------------------------------------------------------------------


def _axes(ax, with_stability: bool):
    """The figure and its panels: new ones, or `ax` (one axes, or two with the stability panel)."""
    ncols = 2 if with_stability else 1
    if ax is None:
        fig, axs = plt.subplots(1, ncols, figsize=(6.4 * ncols, 5.6), squeeze=False)
        return fig, list(axs[0]), True
    axs = list(np.atleast_1d(np.asarray(ax, dtype=object)).ravel())
    if len(axs) != ncols:
        raise common.PlotError(
            f"this figure has {ncols} panel(s): pass {'two axes' if ncols == 2 else 'one axes'}"
        )
    return axs[0].figure, axs, False


def _folds(result, axis, v, x):
    """(values, double roots, exact): the result's folds if computed, else from the samples."""
    if "folds" in result.compute and f"fold_{axis}" in result.file:
        folds = common.read(result, f"fold_{axis}")
        fx = common.read(result, f"fold_{axis}_x")
        ok = np.isfinite(folds) & (folds >= np.nanmin(v)) & (folds <= np.nanmax(v))
        return folds[ok], fx[ok], True
    vf, xf = folds_from_samples(v, x)
    return vf, xf, False


def _fold_points(v, vf, k, side, pair, value, ok):
    """(sign, s, y) of up to two samples of each branch of `pair` nearest the fold in segment k (on
    the side `side` of the pair), where `ok(j, b)` holds; `value(j, b)` is the fitted quantity."""
    step = 1 if side == k + 1 else -1
    points = []
    for b, sign in zip(pair, (1.0, -1.0), strict=True):
        for j in (side, side + step):
            if not (0 <= j < len(v) and ok(j, b)):
                break
            points.append((sign, np.sqrt(abs(v[j] - vf)), value(j, b)))
    return points


def _fold_ends(v, x, flags, folds, fold_x):
    """({branch: [(k, side, rows)]}, [(k, side, vf, pair)]): the ends of the merging branches at
    each fold (rows (v, x, flag) on `fold_curve`, through the double root) and the folds found."""
    ends: dict = {}
    found = []
    for k, side, pair in fold_brackets(x):
        lo, hi = sorted((v[k], v[k + 1]))
        near = [i for i, f in enumerate(folds) if lo <= f <= hi]
        if not near:
            continue
        vf, xf = float(folds[near[0]]), float(fold_x[near[0]])
        found.append((k, side, vf, pair))
        if not np.isfinite(x[side, list(pair)]).all():
            continue
        points = _fold_points(
            v, vf, k, side, pair, lambda j, b: x[j, b], lambda j, b: np.isfinite(x[j, b])
        )
        coeffs = fold_fit(points, yf=xf)
        for b, sign in zip(pair, (1.0, -1.0), strict=True):
            vs, ys = fold_curve(v[side], vf, coeffs, sign)
            rows = [(a, c, flags[side, b]) for a, c in zip(vs, ys, strict=True)]
            ends.setdefault(b, []).append((k, side, rows))
    return ends, found


def _root_ends(v, eig, eig_im, found):
    """{branch: [(k, side, rows)]}: the two merging branches' roots run on to the fold, where they
    meet (`fold_fit` of each root, larger with larger; the one nearer zero is exactly zero there: at
    a fold one characteristic root vanishes). Only through samples where the pairs are real."""
    out: dict = {}
    for k, side, vf, pair in found:

        def real(j, b):
            return bool(np.isfinite(eig[j, b]).all() and not np.any(eig_im[j, b] != 0))

        if not (real(side, pair[0]) and real(side, pair[1])):
            continue
        fits = []
        for m in (0, 1):
            points = _fold_points(v, vf, k, side, pair, lambda j, b, m=m: eig[j, b, m], real)
            fits.append((points, fold_fit(points)))
        zero = int(np.argmin([abs(f[1][0]) for f in fits]))
        fits[zero] = (fits[zero][0], fold_fit(fits[zero][0], yf=0.0))
        for b, sign in zip(pair, (1.0, -1.0), strict=True):
            vs, hi = fold_curve(v[side], vf, fits[0][1], sign)
            _, lo = fold_curve(v[side], vf, fits[1][1], sign)
            out.setdefault(b, []).append((k, side, list(zip(vs, hi, lo, strict=True))))
    return out


def _annotate(ax, x, y, text, offset, color):
    ax.annotate(
        text,
        xy=(x, y),
        xytext=offset,
        textcoords="offset points",
        fontsize=8,
        color=color,
        ha="left" if offset[0] >= 0 else "right",
        va="center",
        arrowprops=dict(arrowstyle="-", color=color, lw=0.8),
    )


def _frame_roots(ax, eig, extra=()):
    """The Re r limits: every root and marker, unless some run far out (a singular equilibrium):
    then the central 98% of the roots, padded, and a note that the frame clips."""
    finite = eig[np.isfinite(eig)]
    if not finite.size:
        return
    lo, hi = float(finite.min()), float(finite.max())
    p1, p99 = np.percentile(finite, [1, 99])
    span = max(p99 - p1, 1e-9)
    clipped = (hi - lo) > CLIP_FACTOR * span
    if clipped:
        lo, hi = p1, p99
    lo, hi = min([lo, 0.0, *extra]), max([hi, 0.0, *extra])
    pad = 0.06 * (hi - lo + 1e-9)
    ax.set_ylim(lo - pad, hi + pad)
    if clipped:
        ax.text(
            0.99,
            0.01,
            "roots beyond the frame not shown",
            transform=ax.transAxes,
            ha="right",
            va="bottom",
            fontsize=7,
            color="0.3",
        )


def _log_axis(ax, result, axis):
    if result.spacing(axis) == "log":
        ax.set_xscale("log")


def equilibria(result, spec=None, with_stability: bool = False, ax=None):
    """Equilibria against the one swept axis; with the real parts of the roots beside them if
    `with_stability` (then `ax`, if given, is a pair of axes).

    The equilibria panel has one line per branch (per branch and stability with `with_stability`;
    lines of a stability a branch never has stay empty and out of the legend), then the saddle-node
    markers; the Re r panel has the two root lines of each branch and the zero line. The folds and
    the exchange of stability at x0 = 0 are markers (the latter a scatter) annotated with their
    values."""
    spec = spec or PlotSpec()
    if "dof" in result.dims("x_eq"):
        return equilibria_scatter(result, spec, with_stability, ax=ax)
    (axis,) = result.axes
    v = result.axis(axis)
    x, xlabel = common.equilibria(result)
    stable = common.read(result, "stable") if with_stability else None
    branches = common.selected_branches(spec, x.shape[-1])
    fig, axs, own = _axes(ax, with_stability)
    folds, fold_x, exact = _folds(result, axis, v, x)
    flags = stable if stable is not None else np.where(np.isfinite(x), 1, -1)
    ends, found = _fold_ends(v, x, flags, folds, fold_x)
    breaks = segment_breaks(x)
    ax = axs[0]
    for b in branches:
        c = common.color(b)
        xs, ys, fs = equilibrium_path(v, x[:, b], flags[:, b], breaks[:, b], ends.get(b, ()))
        if stable is None:
            ax.plot(xs, ys, color=c, lw=1.8, label=common.branch_label(b))
        else:
            ax.plot(
                xs,
                styled(ys, fs, 1),
                color=c,
                label=f"{common.branch_label(b)}, stable",
                zorder=2.2,
                **common.STABLE_STYLE,
            )
            ax.plot(
                xs,
                styled(ys, fs, 0),
                color=c,
                label=f"{common.branch_label(b)}, unstable",
                **common.UNSTABLE_STYLE,
            )
    if folds.size:
        ax.plot(
            folds,
            fold_x,
            "o",
            ms=7,
            mfc="none",
            mec=common.FOLD_COLOR,
            mew=1.5,
            zorder=3,
            label="saddle-node",
        )
        for vf, xf in zip(folds, fold_x, strict=True):
            approx = "" if exact else r"$\approx$ "
            _annotate(
                ax,
                vf,
                xf,
                f"saddle-node\n{approx}{common.value_text(axis, vf, common.unit_of(result, axis))}",
                (16, -14),
                common.FOLD_COLOR,
            )
    exchanges = np.zeros(0)
    if with_stability and 0 in branches:
        exchanges = stability_exchanges(
            v, common.read(result, "eig_re"), common.read(result, "eig_im")
        )
        if exchanges.size:
            _mark_exchanges(ax, exchanges)
            for vc in exchanges:
                _annotate(
                    ax,
                    vc,
                    0.0,
                    f"transcritical\n{common.value_text(axis, vc, common.unit_of(result, axis), '.5g')}",
                    (14, -30),
                    TRANSCRITICAL_COLOR,
                )
    ax.set_xlabel(common.axis_label(axis, result))
    ax.set_ylabel(xlabel)
    ax.set_title("equilibria")
    ax.grid(alpha=0.3)
    _log_axis(ax, result, axis)
    common.legend_below(ax, ncol=2 if with_stability else 3)
    if with_stability:
        ax = axs[1]
        eig = common.read(result, "eig_re")
        eig_im = common.read(result, "eig_im")
        root_ends = _root_ends(v, eig, eig_im, found) if exact else {}
        for b in branches:
            xs, larger, smaller = root_paths(
                v, eig[:, b], eig_im[:, b], breaks[:, b], root_ends.get(b, ())
            )
            for m, y in enumerate((larger, smaller)):
                ax.plot(
                    xs,
                    y,
                    color=common.color(b),
                    lw=1.6 if m == 0 else 1.1,
                    ls="-" if m == 0 else ":",
                    label=common.branch_label(b) if m == 0 else f"_{common.branch_label(b)}",
                )
        ax.axhline(0.0, color="gray", lw=1.0)
        if folds.size:
            ax.scatter(
                folds,
                np.zeros_like(folds),
                marker="o",
                s=44,
                facecolor="none",
                edgecolor=common.FOLD_COLOR,
                linewidths=1.5,
                zorder=3,
                label="saddle-node: a root $r = 0$",
            )
        if exchanges.size:
            _mark_exchanges(ax, exchanges)
        ax.set_xlabel(common.axis_label(axis, result))
        ax.set_ylabel("Re $r$ (both roots)")
        ax.set_title("linear stability: stable where both Re $r$ < 0")
        ax.grid(alpha=0.3)
        _log_axis(ax, result, axis)
        _frame_roots(ax, eig)
        common.legend_below(ax, ncol=3, title=ROOT_STYLES)
        common.label_panels(axs)
    if own:
        fig.suptitle(
            f"{common.title(result, spec, result.attrs.get('name', ''))}\n{common.params_text(result)}",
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
            if not with_stability:
                style = dict(style, label="equilibrium")
            ax.scatter(V[pick], y[pick], lw=0, **style)

    dots(axs[0], x)
    axs[0].set_xlabel(common.axis_label(axis, result))
    axs[0].set_ylabel(xlabel)
    axs[0].set_title(f"equilibria ({n_dof + 1} segments)")
    axs[0].grid(alpha=0.3)
    _log_axis(axs[0], result, axis)
    common.legend_below(axs[0], ncol=2)
    if with_stability:
        lead = common.read(result, "eig_re")[..., 0]
        dots(axs[1], lead)
        axs[1].axhline(0.0, color="black", lw=1.0)
        axs[1].set_xlabel(common.axis_label(axis, result))
        axs[1].set_ylabel("largest Re $r$")
        axs[1].set_title("linear stability: stable where Re $r$ < 0")
        axs[1].grid(alpha=0.3)
        _log_axis(axs[1], result, axis)
        _frame_roots(axs[1], lead)
        common.legend_below(axs[1], ncol=2)
        common.label_panels(axs)
    if own:
        fig.suptitle(
            f"{common.title(result, spec, result.attrs.get('name', ''))}\n{common.params_text(result)}",
            fontsize=9,
        )
    return common.finish(fig, own)
