"""Centreline extraction (thesis §5.2, (5.1)): 69 frames of 480 x 320 pixels, frames/s.

The frames are a synthetic experiment (`hosejax.camera.synth`: a tube rotating rigidly with one node,
8-bit, camera noise sigma = 2 grey levels), the threshold Otsu's. Compared on the same frames in one run:
- hosejax: `hosejax.camera.centreline`, one jitted vmap over all rows (a per-column scan finds the
  longest bright run and its moments; closed-form least squares), from numpy frames (host-to-device copy
  included) and from frames already on the device, with the thesis's fit and with one refinement pass;
- the straightforward way the thesis's MATLAB code works: a Python loop over rows, numpy to find the
  runs above the threshold and numpy.polyfit for the quadratic, timed on a subset of the frames and
  checked against hosejax there.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from hosejax import camera as cam


def _numpy_row(row, threshold, min_width=3):
    """The thesis's algorithm, one row: the longest run above threshold, numpy.polyfit, the vertex."""
    above = np.concatenate([[False], row > threshold, [False]])
    d = np.diff(above.astype(np.int8))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    if starts.size == 0:
        return np.nan
    k = int(np.argmax(ends - starts))
    s0, s1 = starts[k], ends[k]
    if s1 - s0 < min_width:
        return np.nan
    cols = np.arange(s0, s1, dtype=np.float64)
    a, b, _ = np.polyfit(cols, row[s0:s1], 2)
    v = -b / (2.0 * a)
    return v if (a < 0 and s0 <= v <= s1 - 1) else np.nan


def _best(fn, repeats):
    fn()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        best = min(best, time.perf_counter() - t0)
    return best


def run(quick: bool = False) -> dict:
    n_frames, H, W = (23, 480, 320) if quick else (69, 480, 320)
    truth = cam.rigid_rotation(n_frames=n_frames, nodes=1, amplitude=40.0, length_px=440, height=H)
    frames = cam.render(truth["x"], truth["y"], width=W, noise=2.0, seed=7)["right"]
    threshold = cam.auto_threshold(frames)
    on_device = jnp.asarray(frames)
    rows = []
    t0 = time.perf_counter()
    centre, mask = jax.block_until_ready(cam.centreline(frames, threshold))
    first_s = time.perf_counter() - t0
    cases = [
        ("hosejax centreline, numpy frames in", lambda: cam.centreline(frames, threshold), ""),
        ("hosejax centreline, frames on device", lambda: cam.centreline(on_device, threshold), ""),
        (
            "hosejax centreline, refine=1, on device",
            lambda: cam.centreline(on_device, threshold, refine=1),
            "one symmetric-window refit",
        ),
    ]
    if len(jax.local_devices()) > 1:
        cases.append(
            (
                f"hosejax centreline, on device, sharded over {len(jax.local_devices())} devices",
                lambda: cam.centreline(on_device, threshold, shard=True),
                "",
            )
        )
    repeats = 2 if quick else 5
    for name, fn, note in cases:
        seconds = _best(fn, repeats)
        rows.append({"method": name, "rate": n_frames / seconds, "seconds": seconds, "note": note})

    # the numpy loop on a subset of the frames
    subset = np.arange(0, n_frames, max(1, n_frames // (2 if quick else 4)))
    t0 = time.perf_counter()
    ref = np.array([[_numpy_row(r, threshold) for r in frames[f]] for f in subset])
    dt_loop = time.perf_counter() - t0
    loop_rate = len(subset) / dt_loop
    rows.append(
        {
            "method": "numpy loop over rows + numpy.polyfit",
            "rate": loop_rate,
            "seconds": dt_loop,
            "note": f"timed on {len(subset)} of the {n_frames} frames ({len(subset) * H:,} rows)",
        }
    )
    for row in rows:
        row["ratio"] = row["rate"] / loop_rate
    ours = np.asarray(centre)[subset]
    ours_mask = np.asarray(mask)[subset]
    same_mask = bool(np.array_equal(ours_mask, np.isfinite(ref)))
    err = float(np.max(np.abs(ours[ours_mask] - ref[ours_mask]))) if ours_mask.any() else np.nan
    # accuracy against the known centre (rest line = the middle column)
    tube = np.broadcast_to(truth["tube_rows"], mask.shape)
    true_col = (W - 1) / 2.0 + truth["x"]
    acc = np.abs(np.asarray(centre)[tube] - true_col[tube])
    best = max(r["rate"] for r in rows[:-1])
    return {
        "description": f"tube centreline (5.1) in {n_frames} frames of {H}x{W} pixels "
        f"({n_frames * H:,} rows), 8-bit, noise sigma 2",
        "unit": "frames/s",
        "frames": n_frames,
        "rows": rows,
        "summary": [
            f"hosejax vs the numpy/polyfit row loop: x{best / loop_rate:,.0f} "
            f"(from numpy frames: x{rows[0]['rate'] / loop_rate:,.0f})",
            f"agreement with the loop on {len(subset) * H:,} rows: same tube rows: {same_mask}, "
            f"max |centre difference| = {err:.1e} px",
            f"against the true centre: tube found in {int(np.asarray(mask)[tube].sum()):,} of "
            f"{int(tube.sum()):,} tube rows, RMS error {np.sqrt(np.mean(acc**2)):.3f} px, "
            f"max {acc.max():.2f} px",
            f"first call (compile + run): {first_s:.2f} s; threshold (Otsu) {threshold:.1f}",
        ],
    }
