"""Where the lines of a one-axis figure break, and the paths they are drawn along, from the samples of
a result alone (never recomputed from the model): the folds where two branches appear or vanish
together (the squared gap of a merging pair is linear in the parameter near a fold), the exchange of
stability at x0 = 0 (the zero of branch 0's larger Re r), the square-root paths of two branches into
their fold, and the characteristic roots' paths through a branch point, where a complex pair becomes
two real roots (drawn through the pair's mean and discriminant interpolated between the samples, so
that the split is a cusp rather than a vertical jump). `hosejax.plots.lines` draws them."""

from __future__ import annotations

import numpy as np

#: points drawn inside a segment where a pair of roots meets or splits
SPLIT_POINTS = 16
#: a segment of a real pair is subdivided when its squared gap changes by more than this factor
SPLIT_RATIO = 4.0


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
