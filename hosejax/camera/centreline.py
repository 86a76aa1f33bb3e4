r"""Centreline detection (thesis §5.2, eq. (5.1)): per image row, the sub-pixel column of the tube's centre.

A frame is an (H, W) luminance array (`hosejax.camera.images`): row $s$ is the height $z = s$ (row 0 at
the top, $z$ grows downwards), column $c = 0, \dots, W-1$ the horizontal position in pixels. The tube is
brighter than the black backdrop. For each row:

1. the pixels brighter than a threshold (`auto_threshold`: Otsu's method) form runs of consecutive
   columns; the tube's extent is the **longest** run (ties: the leftmost). The longest run, rather than
   the run holding the brightest pixel, is not fooled by an isolated hot pixel or a small reflection;
2. a least-squares quadratic $P(c) = a c^2 + b c + k$ is fitted to the intensities over that run;
3. the centre is the vertex (5.1)
   $$ P'(c) = 2ac + b = 0, \qquad c_{\text{centre}} = -\frac{b}{2a}, $$
   in column units (sub-pixel), not the brightest pixel, which need not be the centre (Fig 5.2).

A row gets no centre (NaN, and `mask` False) when it has no run of at least `min_width` pixels, when the
fitted parabola has no peak ($a \ge 0$), or when the vertex lies outside the run. That is never an error:
`check_tube` decides, on the host, whether a frame has too few tube rows.

Fixed shape, no Python loops over rows: one `lax.scan` over the W columns of a row finds the longest run
and accumulates the intensity moments $T_k = \sum I_c\,(c - s_0)^k$ ($k \le 2$) over it as it goes
(the equivalent of a weighted least squares over the whole row with weight 1 on the run, 0 elsewhere).
The normal equations are then solved in closed form in the run's centred column (the sums of powers of
consecutive integers are known), which keeps them well conditioned. Under `vmap` each scan step works
on all rows at once; the stack of frames is one jitted call, compiled once per stack shape (the
threshold is traced). A per-column scan rather than cumulative max/min passes and argmax reductions:
on the CPU those cost several times more. Optional refinement (`refine`): see `centreline`.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from hosejax.camera.images import CameraError

__all__ = [
    "CPU_CHUNK",
    "auto_threshold",
    "otsu_threshold",
    "centreline",
    "row_centre",
    "check_tube",
]


def otsu_threshold(values, bins: int = 256) -> float:
    r"""Otsu's threshold of a set of intensities (host-side, numpy).

    The intensities are binned into `bins` equal bins between their minimum and maximum. For a split
    after bin $k$ with class weights $\omega_0, \omega_1 = 1 - \omega_0$ and class means $\mu_0, \mu_1$,
    the between-class variance is $\sigma_B^2 = \omega_0\omega_1(\mu_0 - \mu_1)^2$; the threshold is the
    upper edge of the bin $k$ that maximises it (Otsu 1979). Pixels strictly above it are "bright".
    Non-finite values are ignored; a constant image gives its value (then nothing is above it).
    """
    v = np.asarray(values, dtype=np.float64).ravel()
    v = v[np.isfinite(v)]
    if v.size == 0:
        raise CameraError("no finite pixel values to choose a threshold from")
    lo, hi = float(v.min()), float(v.max())
    if hi <= lo:
        return lo
    counts, edges = np.histogram(v, bins=bins, range=(lo, hi))
    centres = 0.5 * (edges[:-1] + edges[1:])
    p = counts / counts.sum()
    w0 = np.cumsum(p)[:-1]
    m0 = np.cumsum(p * centres)[:-1]
    mt = float(np.sum(p * centres))
    w1 = 1.0 - w0
    with np.errstate(divide="ignore", invalid="ignore"):
        sb = (mt * w0 - m0) ** 2 / (w0 * w1)
    sb = np.where((w0 > 0) & (w1 > 0), sb, -1.0)
    return float(edges[int(np.argmax(sb)) + 1])


def auto_threshold(frames, bins: int = 256) -> float:
    """A threshold between the backdrop and the tube, chosen automatically for a stack of frames.

    Otsu's method (`otsu_threshold`) on the intensity histogram of all the frames together, so every
    frame of an experiment is cut at the same level. Pass the rest frame along (e.g.
    `np.concatenate([frames, rest[None]])`) to include it.
    """
    return otsu_threshold(frames, bins=bins)


def _longest_run(row, threshold):
    r"""One pass over the columns: the longest run of pixels above `threshold` and its moments.

    Returns `(n, s0, T0, T1, T2)`: the run's length and first column (the leftmost of equally long runs;
    n = 0 if no pixel is above) and $T_k = \sum_{v=0}^{n-1} I_{s_0+v}\, v^k$, the intensity moments in
    the run's own column $v = c - s_0$. A `lax.scan` over the W columns: under `vmap` every step works on
    all rows at once, with no cumulative max/min or argmax passes over the image.
    """
    zero_i = jnp.zeros((), jnp.int32)
    zero_f = jnp.zeros((), row.dtype)

    def step(carry, inp):
        j, cl, cs, c0, c1, c2, bl, bs, b0, b1, b2 = carry
        a, val = inp
        cs = jnp.where(cl == 0, j, cs)  # a run starting here (only used where a)
        v = (j - cs).astype(row.dtype)
        cl = jnp.where(a, cl + 1, 0)
        c0 = jnp.where(a, c0 + val, zero_f)
        c1 = jnp.where(a, c1 + val * v, zero_f)
        c2 = jnp.where(a, c2 + val * v * v, zero_f)
        better = cl > bl
        bl, bs = jnp.where(better, cl, bl), jnp.where(better, cs, bs)
        b0, b1, b2 = (jnp.where(better, c, b) for c, b in ((c0, b0), (c1, b1), (c2, b2)))
        return (j + 1, cl, cs, c0, c1, c2, bl, bs, b0, b1, b2), None

    init = (zero_i,) * 3 + (zero_f,) * 3 + (zero_i,) * 2 + (zero_f,) * 3
    out, _ = lax.scan(step, init, (row > threshold, row))
    return out[6], out[7], out[8], out[9], out[10]


def _run_vertex(n, s0, T0, T1, T2):
    r"""Vertex (5.1) of the least-squares parabola over a contiguous run of n >= 3 pixels.

    In the run's centred column $u = c - s_0 - \mu$, $\mu = (n-1)/2$, the sums of $u^k$ are closed-form
    ($S_1 = S_3 = 0$, $S_0 = n$, $S_2 = n(n^2-1)/12$, $S_4 = n(n^2-1)(3n^2-7)/240$), so the normal
    equations of $P(u) = A u^2 + B u + K$ decouple: $B = T'_1/S_2$,
    $A = (S_0 T'_2 - S_2 T'_0)/D$ with $D = S_0 S_4 - S_2^2 = n^2(n^2-1)(n^2-4)/180 > 0$, and the
    vertex is $u^* = -B/(2A)$. $T'_k$ are the intensity moments in $u$ (shifted from the $T_k$ in
    $v = c - s_0$). Returns (centre column, A's numerator, whose sign is that of $a$).
    """
    nf = n.astype(T0.dtype)
    mu = 0.5 * (nf - 1.0)
    T1c = T1 - mu * T0
    T2c = T2 - 2.0 * mu * T1 + mu * mu * T0
    S2 = nf * (nf * nf - 1.0) / 12.0
    D = nf * nf * (nf * nf - 1.0) * (nf * nf - 4.0) / 180.0
    A_num = nf * T2c - S2 * T0
    safe = jnp.where(A_num < 0, A_num, -1.0)
    safe_S2 = jnp.where(S2 > 0, S2, 1.0)
    u = -(T1c / safe_S2) * D / (2.0 * safe)  # -B/(2A)
    return s0 + mu + u, A_num


def _window_vertex(row, c, half, h):
    r"""Weighted least-squares parabola over the window $[c - half, c + half]$, partial end pixels.

    Weight of column j: the length of $[j - 1/2, j + 1/2] \cap [c - half, c + half]$. Moments in
    $u = (j - c)/h$ accumulated by a scan over the columns; the 3x3 normal equations solved by Cramer's
    rule. Returns (vertex column, A, det); $a = A/h^2$ has the sign of A, det > 0 for >= 3 weights.
    """
    zero = jnp.zeros((), row.dtype)

    def step(carry, inp):
        j, S0, S1, S2, S3, S4, T0, T1, T2 = carry
        val = inp
        jf = j.astype(row.dtype)
        w = jnp.clip(jnp.minimum(jf + 0.5, c + half) - jnp.maximum(jf - 0.5, c - half), 0.0, 1.0)
        u = (jf - c) / h
        wu = w * u
        wu2 = wu * u
        return (
            j + 1,
            S0 + w,
            S1 + wu,
            S2 + wu2,
            S3 + wu2 * u,
            S4 + wu2 * u * u,
            T0 + w * val,
            T1 + wu * val,
            T2 + wu2 * val,
        ), None

    (_, S0, S1, S2, S3, S4, T0, T1, T2), _ = lax.scan(
        step, (jnp.zeros((), jnp.int32),) + (zero,) * 8, row
    )
    det = S4 * (S2 * S0 - S1 * S1) - S3 * (S3 * S0 - S1 * S2) + S2 * (S3 * S1 - S2 * S2)
    A = T2 * (S2 * S0 - S1 * S1) - S3 * (T1 * S0 - S1 * T0) + S2 * (T1 * S1 - S2 * T0)
    B = S4 * (T1 * S0 - T0 * S1) - T2 * (S3 * S0 - S1 * S2) + S2 * (S3 * T0 - T1 * S2)
    safe_A = jnp.where(A < 0, A, -1.0)
    return c + h * (-B / (2.0 * safe_A)), A, det


def row_centre(row, threshold, min_width: int = 3, refine: int = 0):
    r"""Centre (5.1) of the tube in one image row: `(centre, ok)`; `centre` is NaN where not `ok`.

    `row` is a (W,) array of intensities. See the module docstring for the algorithm (and `centreline`
    for `refine`); pure JAX, fixed-shape, for `vmap`.
    """
    n, s0, T0, T1, T2 = _longest_run(row, threshold)
    centre, A = _run_vertex(n, s0, T0, T1, T2)
    good = A < 0
    half = 0.5 * n.astype(row.dtype)  # the run covers columns s0 - 1/2 .. s1 + 1/2
    h = jnp.maximum(half, 1.0)
    mid = s0 + half - 0.5
    for _ in range(refine):
        # refit over a window of the run's width centred on the last vertex (partial end pixels)
        c = jnp.where(good & (jnp.abs(centre - mid) <= half), centre, mid)
        centre, A, det = _window_vertex(row, c, half, h)
        good = (A < 0) & (det > 0)
    s1 = s0 + n - 1
    ok = (n >= min_width) & good & (centre >= s0) & (centre <= s1)
    return jnp.where(ok, centre, jnp.nan), ok


#: Rows per step of the batch on the CPU: the per-column scans then work on arrays that stay in cache.
CPU_CHUNK = 2048


def _n_blocks(n: int, chunk: int, k: int) -> int:
    """Number of blocks for n rows, about chunk * k rows each: a divisor of n if one is near, so that
    no padding copy is needed."""
    target = max(1, -(-n // (chunk * k)))
    for d in range(target, min(2 * target, n) + 1):
        if n % d == 0 and (n // d) % k == 0:
            return d
    return target


@partial(jax.jit, static_argnames=("min_width", "refine", "n_blocks", "sharding"))
def _rows_centre(rows, threshold, min_width, refine, n_blocks, sharding):
    """`row_centre` over (N, W) rows: padded into `n_blocks` blocks, vmap over a block's rows,
    `lax.map` over the blocks (each block optionally sharded over devices)."""
    n, W = rows.shape
    per = -(-n // n_blocks)
    if sharding is not None:
        k = sharding.mesh.size
        per = -(-per // k) * k
    blocks = jnp.pad(rows, ((0, n_blocks * per - n), (0, 0))).reshape(n_blocks, per, W)
    if sharding is not None:
        blocks = lax.with_sharding_constraint(blocks, sharding)
    one = jax.vmap(row_centre, in_axes=(0, None, None, None))
    centre, ok = lax.map(lambda b: one(b, threshold, min_width, refine), blocks)
    return centre.reshape(-1)[:n], ok.reshape(-1)[:n]


def centreline(
    frames,
    threshold,
    min_width: int = 3,
    *,
    refine: int = 0,
    shard: bool = False,
    chunk: int | None = None,
):
    """Tube centre in every row of every frame: `(centre (F, H) float64, mask (F, H) bool)`.

    `frames` is (F, H, W) (an (H, W) image gives (H,) results); `threshold` an intensity (see
    `auto_threshold`); `min_width` the fewest consecutive bright pixels that count as the tube (>= 3, a
    parabola needs three points). `centre[f, s]` is the sub-pixel column of the vertex (5.1) in row `s`
    of frame `f`, in pixels (column c is the centre of the pixel with index c), NaN where `mask` is
    False (no tube found in that row: see the module docstring).

    `refine` (default 0, the thesis's fit): after the fit over the thresholded run, refit that many
    times over a window of the run's width centred on the last vertex, with partial weights for the end
    pixels. For a symmetric cross-section this removes most of the bias that comes from the run's
    discrete ends (for the anti-aliased cylinder profile of `hosejax.camera.synth` at Otsu's threshold,
    about 0.07 px worst case without, 0.02 px with refine=2).

    One jitted `vmap` over the rows (in blocks of `chunk` rows, default `CPU_CHUNK` on the CPU and all
    rows on an accelerator), compiled once per stack shape, `min_width` and `refine` (the threshold is
    traced). With `shard=True` and several local JAX devices the rows are split over them (off by
    default: on the 2-core CPU machines of the benchmarks it did not pay, the kernel being bound by
    memory traffic). Returns JAX arrays.
    """
    min_width = int(min_width)
    if min_width < 3:
        raise CameraError(
            f"min_width must be at least 3 pixels (a parabola needs 3), got {min_width}"
        )
    refine = int(refine)
    if refine < 0:
        raise CameraError(f"refine must be 0 or more, got {refine}")
    frames = jnp.asarray(frames, dtype=jnp.float64)
    if frames.ndim not in (2, 3) or frames.shape[-1] < 3:
        raise CameraError(
            f"frames must be (F, H, W) or (H, W) with W >= 3, got shape {frames.shape}"
        )
    lead = frames.shape[:-1]
    W = frames.shape[-1]
    rows = frames.reshape(-1, W)
    n = rows.shape[0]
    devices = jax.local_devices()
    sharding = None
    if shard and len(devices) > 1 and n >= len(devices):
        from jax.sharding import NamedSharding, PartitionSpec

        from hosejax import devices as hdev

        sharding = NamedSharding(hdev.batch_mesh(devices), PartitionSpec(None, "batch"))
    if chunk is None:
        chunk = CPU_CHUNK if devices[0].platform == "cpu" else n
    n_blocks = _n_blocks(n, max(1, int(chunk)), 1 if sharding is None else len(devices))
    centre, ok = _rows_centre(rows, jnp.float64(threshold), min_width, refine, n_blocks, sharding)
    return centre.reshape(lead), ok.reshape(lead)


def check_tube(mask, paths: Sequence, min_rows: int) -> None:
    """Host-side check that every frame shows the tube in at least `min_rows` rows.

    `mask` is the (F, H) mask from `centreline` (or (H,) for a single frame), `paths` the F file names.
    Raises `CameraError` naming the first frame with too few tube rows (and how many frames fail).
    """
    m = np.asarray(mask, dtype=bool)
    if m.ndim == 1:
        m = m[None]
    paths = [paths] if isinstance(paths, str) or not isinstance(paths, Sequence) else list(paths)
    counts = m.sum(axis=1)
    bad = np.flatnonzero(counts < min_rows)
    if bad.size:
        i = int(bad[0])
        name = paths[i] if i < len(paths) else f"#{i}"
        more = f" ({bad.size} of {m.shape[0]} frames are like this)" if bad.size > 1 else ""
        raise CameraError(
            f"frame {name}: the tube was found in only {int(counts[i])} of {m.shape[1]} rows "
            f"(need at least {min_rows}); check the threshold (--threshold) or the image{more}"
        )
