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
from hosejax.spec import PlotSpec

#: the marker of the exchange of stability at x0 = 0 (the transcritical crossing)
TRANSCRITICAL_COLOR = common.OKABE_ITO["reddish_purple"]
#: points drawn inside a segment where a pair of roots meets or splits
SPLIT_POINTS = 16
#: a segment of a real pair is subdivided when its squared gap changes by more than this factor
SPLIT_RATIO = 4.0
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


# ---- where lines break, folds and stability exchanges (from the samples) -----------------------------


def _real_count(x: np.ndarray) -> np.ndarray:
    """Real roots of the cubic (branches 1..) at each sample."""
    return np.isfinite(x[:, 1:]).sum(axis=1)


def _merging_pair(row: np.ndarray) -> tuple[int, int] | None:
    """The two cubic branches (of 1..) closest together at a sample with three real roots."""
    idx = [b for b in range(1, len(row)) if np.isfinite(row[b])]
    if len(idx) < 3:
        return None
    idx.sort(key=lambda b: -row[b])
    gaps = [row[idx[i]] - row[idx[i + 1]] for i in range(len(idx) - 1)]
    i = int(np.argmin(gaps))
    return idx[i], idx[i + 1]


def fold_brackets(x: np.ndarray) -> list[tuple[int, int, tuple[int, int]]]:
    """`(k, side, pair)` for each pair of neighbouring samples k, k+1 between which the number of real
    equilibria changes by two (a fold): `side` is the sample (k or k+1) with the pair, `pair` the
    two branches that merge there."""
    count = _real_count(x)
    out = []
    for k in np.flatnonzero(np.abs(np.diff(count)) == 2):
        side = int(k) if count[k] > count[k + 1] else int(k) + 1
        pair = _merging_pair(x[side])
        if pair is not None:
            out.append((int(k), side, pair))
    return out


def segment_breaks(x: np.ndarray) -> np.ndarray:
    """(n - 1, branches) True where the segment between samples k and k+1 of a branch must not be
    drawn: across a fold where the branch number passes from one of the merging roots to another
    root (NaN gaps break a line by themselves)."""
    breaks = np.zeros((max(len(x) - 1, 0), x.shape[1]), bool)
    for k, _side, pair in fold_brackets(x):
        for b in pair:
            if np.isfinite(x[k, b]) and np.isfinite(x[k + 1, b]):
                breaks[k, b] = True
    return breaks


def folds_from_samples(v: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fold values and double roots estimated from the samples (when the result has no `folds`): the
    squared gap of the merging pair is smooth in the parameter and vanishes at the fold, so the
    parabola through it at the (up to) three samples nearest the fold, on the side where the pair
    exists, is solved for its zero; the double root is the pair's mean there, extrapolated the same
    way."""
    values, roots = [], []
    for k, side, (a, b) in fold_brackets(x):
        step = 1 if side == k + 1 else -1
        idx = []
        for j in (side, side + step, side + 2 * step):
            if 0 <= j < len(v) and np.isfinite(x[j, a]) and np.isfinite(x[j, b]):
                idx.append(j)
            else:
                break
        gap = (x[idx, a] - x[idx, b]) ** 2
        mid = 0.5 * (x[idx, a] + x[idx, b])
        other = k + 1 if side == k else k
        lo, hi = sorted((v[side], v[other]))
        vf = 0.5 * (lo + hi)
        if len(idx) >= 2:
            deg = min(len(idx) - 1, 2)
            coef = np.polyfit(v[idx] - v[side], gap, deg)
            cands = [r.real + v[side] for r in np.roots(coef) if abs(r.imag) < 1e-12]
            cands = [c for c in cands if lo <= c <= hi]
            if cands:
                vf = min(cands, key=lambda c: abs(c - v[side]))
        xf = float(np.polyval(np.polyfit(v[idx] - v[side], mid, len(idx) - 1), vf - v[side]))
        values.append(vf)
        roots.append(xf)
    return np.asarray(values, float), np.asarray(roots, float)


def stability_exchanges(v: np.ndarray, eig_re: np.ndarray, eig_im: np.ndarray) -> np.ndarray:
    """Where x0 = 0 (branch 0) gains or loses stability by a real root crossing zero (the
    transcritical crossing): the zeros of the product of its two roots (c0/c2 of (3.50), smooth in
    the parameter, where the roots themselves may have a branch point nearby), interpolated by the
    parabola through the samples on either side and the next one."""
    re, im = eig_re[:, 0], eig_im[:, 0]
    prod = re[:, 0] * re[:, 1] - im[:, 0] * im[:, 1]
    out = []
    for k in range(len(v) - 1):
        a, b = prod[k], prod[k + 1]
        if not (np.isfinite(a) and np.isfinite(b)) or (a < 0) == (b < 0) or a == b:
            continue
        t = a / (a - b)
        j = k + 2 if k + 2 < len(v) and np.isfinite(prod[k + 2]) else k - 1
        if 0 <= j < len(v) and np.isfinite(prod[j]):
            tj = (v[j] - v[k]) / (v[k + 1] - v[k])
            roots = np.roots(np.polyfit([0.0, 1.0, tj], prod[[k, k + 1, j]], 2))
            roots = [r.real for r in roots if abs(r.imag) < 1e-12 and 0 <= r.real <= 1]
            if roots:
                t = min(roots, key=lambda r: abs(r - t))
        out.append(v[k] + (v[k + 1] - v[k]) * t)
    return np.asarray(out, float)


# ---- the drawn paths -------------------------------------------------------------------------------


def fold_fit(points, yf=None):
    """`(yf, a, c, d)` of y = yf + sign (a s + d s^3) + c s^2 (s = sqrt|v - vf|): the two branches that
    meet at a fold (sign +1 and -1), through `points` ((sign, s, y): up to two samples of each
    branch nearest the fold), with as many terms (in that order) as there are points, so that it
    passes through them. `yf` given (the double root) is kept."""
    sign, sig, y = (np.asarray(c, float) for c in zip(*points, strict=True))
    columns = [sign * sig, sig**2, sign * sig**3]
    if yf is None:
        columns.insert(0, np.ones_like(sig))
    else:
        y = y - yf
    columns = columns[: len(y)]
    coef = list(np.linalg.lstsq(np.stack(columns, axis=1), y, rcond=None)[0])
    if yf is None:
        coef += [0.0] * (4 - len(coef))
    else:
        coef = [yf, *coef, *[0.0] * (3 - len(coef))]
    y0, a, c, d = (float(t) for t in coef)
    return y0, a, c, d


def fold_curve(v_side, vf, coeffs, sign):
    """Points from a sample at `v_side` (excluded) to the fold at `vf` (included), in that order:
    (v, y) on y = yf + sign a s + c s^2 + sign d s^3 (`fold_fit`), equally spaced in s."""
    yf, a, c, d = coeffs
    s0 = np.sqrt(abs(v_side - vf))
    s = s0 * (1.0 - np.linspace(0.0, 1.0, SPLIT_POINTS)[1:])
    vs = vf + (v_side - vf) * (s / s0) ** 2 if s0 > 0 else np.full_like(s, vf)
    return vs, yf + sign * a * s + c * s**2 + sign * d * s**3


def _insert_ends(k, ends, add, nan_row, sample_k_ok, sample_k1_ok, broken):
    """Add the fold points `ends` ((k, side, rows)) of segment k around a break: rows after sample k
    (side k), then the break, then rows before sample k+1 (side k+1, reversed). Returns whether
    anything was inserted."""
    after = [rows for kk, side, rows in ends if kk == k and side == k and sample_k_ok]
    before = [rows for kk, side, rows in ends if kk == k and side == k + 1 and sample_k1_ok]
    for rows in after:
        for row in rows:
            add(*row)
    if broken or after or before:
        add(*nan_row)
    for rows in before:
        for row in rows[::-1]:
            add(*row)
    return bool(after or before)


def equilibrium_path(v, y, flags, breaks, ends=()):
    """`(xs, ys, flags)` of one branch's line: the samples, NaN (flag -1) where a segment must not be
    drawn (`breaks`, (n - 1,)), and the branch's end at a fold: `ends` ((k, side, rows)): the rows
    (v, y, flag) from sample `side` (k or k+1) to the fold inside segment k (`fold_curve`)."""
    xs, ys, fs = [], [], []

    def add(a, b, f):
        xs.append(a)
        ys.append(b)
        fs.append(f)

    for k in range(len(v)):
        add(v[k], y[k], flags[k])
        if k < len(v) - 1:
            ok_k, ok_k1 = np.isfinite(y[k]), np.isfinite(y[k + 1])
            _insert_ends(k, ends, add, (np.nan, np.nan, -1), ok_k, ok_k1, breaks[k])
    return np.asarray(xs, float), np.asarray(ys, float), np.asarray(fs, int)


def styled(ys, fs, flag):
    """The part of a path with stability `flag` (1 stable, 0 unstable), the unstable part joined to
    its stable neighbours so that the branch runs on where its stability changes."""
    keep = fs == flag
    if flag == 0:
        near = np.zeros_like(keep)
        near[1:] |= keep[:-1]
        near[:-1] |= keep[1:]
        keep |= near & (fs == 1)
    return np.where(keep, ys, np.nan)


def root_paths(v, re, im, breaks, ends=()):
    """`(xs, larger, smaller)`: one branch's two Re r lines, sharing their abscissae. NaN where the
    branch does not exist or `breaks` ((n - 1,)) says so. Where the pair changes between complex and
    real inside a segment, the branch point (the pair's discriminant, interpolated, is zero) and the
    two real roots leaving it are inserted; a real pair whose squared gap changes by more than
    `SPLIT_RATIO` inside a segment is subdivided the same way. `ends` ((k, side, rows)): the rows
    (v, larger, smaller) from sample `side` to a fold inside segment k, as in `equilibrium_path`."""
    n = len(v)
    mean = 0.5 * (re[:, 0] + re[:, 1])
    complex_ = np.abs(im[:, 0]) > 0
    disc = np.where(complex_, -((im[:, 0] - im[:, 1]) ** 2), (re[:, 0] - re[:, 1]) ** 2)
    ok = np.isfinite(re).all(axis=1)
    xs, hi, lo = [], [], []

    def add(x, a, b):
        xs.append(x)
        hi.append(a)
        lo.append(b)

    def third(k):  # a third sample for a quadratic through segment k, or None
        for j, seg in ((k - 1, k - 1), (k + 2, k + 1)):
            if 0 <= j < n and ok[j] and not breaks[seg]:
                return j
        return None

    def interpolant(k, values):  # quadratic (linear without a third sample) in t on segment k
        j = third(k)
        if j is None:
            return lambda t: values[k] + t * (values[k + 1] - values[k])
        tj = (v[j] - v[k]) / (v[k + 1] - v[k])
        nodes, vals = np.array([0.0, 1.0, tj]), values[[k, k + 1, j]]
        coef = np.polyfit(nodes, vals, 2)
        return lambda t: np.polyval(coef, t)

    def branch_point(k):  # t in (0, 1) where the interpolated discriminant vanishes
        te = disc[k] / (disc[k] - disc[k + 1])
        j = third(k)
        if j is not None:
            tj = (v[j] - v[k]) / (v[k + 1] - v[k])
            coef = np.polyfit([0.0, 1.0, tj], disc[[k, k + 1, j]], 2)
            roots = [r.real for r in np.roots(coef) if abs(r.imag) < 1e-12 and 0 < r.real < 1]
            if roots:
                te = min(roots, key=lambda r: abs(r - te))
        return te

    def pair(t, k, m_of, d_of):  # the roots at fraction t of segment k, from the mean and disc
        half = 0.5 * np.sqrt(max(float(d_of(t)), 0.0))
        m = float(m_of(t))
        return m + half, m - half

    for k in range(n):
        add(v[k], re[k, 0] if ok[k] else np.nan, re[k, 1] if ok[k] else np.nan)
        if k == n - 1:
            break
        if not (ok[k] and ok[k + 1]) or breaks[k]:
            _insert_ends(k, ends, add, (np.nan, np.nan, np.nan), ok[k], ok[k + 1], True)
            continue
        dv = v[k + 1] - v[k]
        m_of, d_of = interpolant(k, mean), interpolant(k, disc)
        if complex_[k] != complex_[k + 1]:
            te = branch_point(k)  # the branch point: disc = 0
            s = np.linspace(0.0, 1.0, SPLIT_POINTS)[1:-1]
            if complex_[k]:  # complex, then real: from the branch point on, the roots split
                ts = [te, *(te + (1.0 - te) * s**2)]
            else:  # real, then complex: the roots meet at the branch point
                ts = [*(te * (1.0 - (1.0 - s) ** 2)), te]
            for t in ts:
                add(v[k] + t * dv, *pair(t, k, m_of, d_of))
        elif not complex_[k]:
            d0, d1 = disc[k], disc[k + 1]
            if min(d0, d1) * SPLIT_RATIO < max(d0, d1):
                for t in np.linspace(0.0, 1.0, SPLIT_POINTS)[1:-1]:
                    add(v[k] + t * dv, *pair(t, k, m_of, d_of))
    return np.asarray(xs, float), np.asarray(hi, float), np.asarray(lo, float)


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
