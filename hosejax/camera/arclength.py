r"""Material points from image rows: arc-length resampling of the centrelines (thesis (5.23)-(5.24)).

An image row is a height, not a point of the tube: as the tube moves, row $s$ shows different material.
Following §5.5.1, each frame's centreline $(x(s), y(s), z(s) = s)$, parametrised by the row $s$
($z' = 1$), gets its arc length from the top (row 0, the fixed end)
$$ \mathcal L(s) = \int_0^s \sqrt{x'(\sigma)^2 + y'(\sigma)^2 + 1}\,d\sigma \qquad (5.23) $$
and is resampled at equal steps of arc length, $\mathcal L^{-1}(k\,\Delta)$, $k = 0, 1, \dots$ (5.24).
For an (inextensible) tube, index $k$ is then the same material point, at arc length $k\Delta$ from the
top, in every frame: the rows of the snapshot matrix (5.25).

Discretisation: between tube rows $x, y$ are linear (gaps in the mask, e.g. a row where a camera missed
the tube, are bridged linearly; rows above the first tube row take its value); on each row step the
slopes are the differences $\Delta x, \Delta y$, so the trapezoid rule for (5.23) is exact for that
piecewise-linear curve: $\mathcal L(s+1) - \mathcal L(s) = \sqrt{\Delta x^2 + \Delta y^2 + 1}$. The
inverse (5.24) and then $z, x, y$ are linear interpolations in $\mathcal L$. Rows after the last tube row
are not used: points beyond a frame's total arc length are NaN with `valid` False.

Pure JAX, batched over frames with `vmap`, fixed-shape; compiled once per (F, H) and `n_points`.
Measurement noise in $x, y$ lengthens $\mathcal L$ (by about $\tfrac12\mathrm{E}[\Delta x^2 + \Delta y^2]$
per row); `resample(..., smooth=...)` measures the length on a smoothed centreline instead.
"""

from __future__ import annotations

import math
from functools import partial

import jax
import jax.numpy as jnp
from jax import lax

__all__ = ["fill_gaps", "smooth_rows", "arc_length", "default_step", "resample"]


def fill_gaps(v, mask):
    """Values of `v` (H,) at the rows where `mask` holds, linearly interpolated across the other rows.

    Before the first and after the last masked row the nearest masked value is repeated. All NaN when
    `mask` has no True row.
    """
    H = v.shape[0]
    idx = jnp.arange(H)
    prev = lax.cummax(jnp.where(mask, idx, -1))
    nxt = lax.cummin(jnp.where(mask, idx, H), reverse=True)
    p = jnp.where(prev < 0, nxt, prev)
    q = jnp.where(nxt >= H, prev, nxt)
    any_ok = jnp.any(mask)
    p = jnp.clip(p, 0, H - 1)
    q = jnp.clip(q, 0, H - 1)
    vp, vq = v[p], v[q]
    span = q - p
    frac = jnp.where(span > 0, (idx - p) / jnp.where(span > 0, span, 1), 0.0)
    return jnp.where(any_ok, vp + frac * (vq - vp), jnp.nan)


def smooth_rows(v, mask, sigma: float):
    r"""Gaussian smoothing of `v` (H,) along the rows, over the rows where `mask` holds.

    Normalised convolution: $\sum_j K(i-j) m_j v_j / \sum_j K(i-j) m_j$ with
    $K(d) = e^{-d^2/(2\sigma^2)}$ cut at $|d| \le \lceil 3\sigma\rceil$, so gaps and the ends need no
    padding. NaN where no masked row is within reach. `sigma` in rows (static).
    """
    r = max(1, math.ceil(3.0 * sigma))
    d = jnp.arange(-r, r + 1, dtype=jnp.float64)
    k = jnp.exp(-0.5 * (d / sigma) ** 2)
    m = mask.astype(jnp.float64)
    num = jnp.convolve(jnp.where(mask, v, 0.0), k, mode="same")
    den = jnp.convolve(m, k, mode="same")
    return jnp.where(den > 0, num / jnp.where(den > 0, den, 1.0), jnp.nan)


def _frame_length(x, y, mask, smooth):
    """Arc length (5.23) at every row (H,), the total length to the last tube row, and the filled x, y."""
    mask = mask & jnp.isfinite(x) & jnp.isfinite(y)
    xf, yf = fill_gaps(x, mask), fill_gaps(y, mask)
    if smooth > 0:
        xs, ys = (fill_gaps(smooth_rows(v, mask, smooth), mask) for v in (x, y))
    else:
        xs, ys = xf, yf
    ds = jnp.sqrt(jnp.diff(xs) ** 2 + jnp.diff(ys) ** 2 + 1.0)
    L = jnp.concatenate([jnp.zeros((1,), ds.dtype), jnp.cumsum(ds)])
    last = jnp.max(jnp.where(mask, jnp.arange(x.shape[0]), -1))
    total = jnp.where(last >= 0, L[jnp.maximum(last, 0)], jnp.nan)
    return L, total, xf, yf


@partial(jax.jit, static_argnames=("smooth",))
def arc_length(x, y, mask, smooth: float = 0.0):
    """Arc length (5.23) from row 0 at every row, `(L (F, H), total (F,))`.

    `x`, `y`: (F, H) rest-corrected horizontal positions (pixels, `hosejax.camera.stereo.to_xyz`),
    `mask`: (F, H) rows where the tube was found. `total[f]` is the length down to frame f's last tube
    row (NaN for a frame without tube rows). `L` is in pixels; rows past the last tube row continue
    straight down (they are not used by `resample`). `smooth`: see `resample`.
    """
    L, total, _, _ = jax.vmap(_frame_length, in_axes=(0, 0, 0, None))(x, y, mask, smooth)
    return L, total


@partial(jax.jit, static_argnames=("n_points", "smooth"))
def default_step(x, y, mask, n_points, smooth: float = 0.0):
    """The common arc-length step: the shortest total length of all frames / (n_points - 1).

    Frames without tube rows are left out; NaN if no frame has any.
    """
    _, total = arc_length(x, y, mask, smooth)
    return jnp.min(jnp.where(jnp.isfinite(total), total, jnp.inf)) / (n_points - 1)


def _frame_resample(x, y, mask, s, smooth):
    L, total, xf, yf = _frame_length(x, y, mask, smooth)
    z = jnp.arange(x.shape[0], dtype=L.dtype)
    valid = s <= total * (1.0 + 1e-12) + 1e-9  # False for a NaN total
    xyz = jnp.stack([jnp.interp(s, L, xf), jnp.interp(s, L, yf), jnp.interp(s, L, z)], axis=-1)
    return jnp.where(valid[:, None], xyz, jnp.nan), valid


@partial(jax.jit, static_argnames=("n_points", "smooth"))
def _resample(x, y, mask, n_points, step, smooth):
    s = step * jnp.arange(n_points, dtype=jnp.float64)
    return jax.vmap(_frame_resample, in_axes=(0, 0, 0, None, None))(x, y, mask, s, smooth)


def resample(x, y, mask, n_points: int, step=None, *, smooth: float = 0.0):
    r"""Points at equal arc-length steps along every frame's centreline (5.24).

    `x`, `y`: (F, H) horizontal positions in pixels (rest-corrected, `to_xyz`); `mask`: (F, H) bool,
    the rows where the tube was found in both cameras (rows with non-finite x or y are dropped too).
    Row $s$ is the height $z = s$, downwards from row 0 (the fixed top).

    Returns `(xyz (F, n_points, 3), valid (F, n_points))`: `xyz[f, k] = (x, y, z)` at arc length
    $k\cdot$`step` from row 0 in frame f, with ONE step for all frames, so index k is the same material
    point in every frame. Default step: the shortest total arc length of all frames / (n_points - 1),
    so every frame reaches the last point. Points beyond a frame's last tube row are NaN, `valid` False.
    JAX arrays; compiled once per (F, H), n_points and smooth (step is traced).

    `smooth` (rows, default 0 = off): measure the arc length (5.23) on the centreline smoothed along
    the rows with a Gaussian of this standard deviation (`smooth_rows`); the returned x, y are still
    the unsmoothed ones, at the heights so found. Noise in x, y adds about
    $\tfrac12\mathrm{E}[\Delta x^2 + \Delta y^2]$ to every row's length, and its frame-to-frame
    fluctuation moves the material points near the free end by a pixel or so; a few rows of smoothing
    removes most of that (the arc length of a smooth tube changes little).
    """
    n_points = int(n_points)
    if n_points < 2:
        raise ValueError(f"n_points must be at least 2, got {n_points}")
    x = jnp.asarray(x, dtype=jnp.float64)
    y = jnp.asarray(y, dtype=jnp.float64)
    mask = jnp.asarray(mask, dtype=bool)
    if x.ndim == 1:
        xyz, valid = resample(x[None], y[None], mask[None], n_points, step, smooth=smooth)
        return xyz[0], valid[0]
    if step is None:
        step = default_step(x, y, mask, n_points, float(smooth))
    return _resample(x, y, mask, n_points, jnp.float64(step), float(smooth))
