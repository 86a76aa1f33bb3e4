"""Batched DMD (thesis §5.5): 64 trials of (600, 69) snapshot matrices, hosejax vs a PyDMD loop.

The trials are synthetic camera runs like the thesis's (69 photos, 1 s apart, 5.5.2): a hanging tube's
centreline, 200 points stacked as [x; y; z] (5.25), carrying a mean shape and four rotating,
slowly decaying bending modes with random frequencies (0.3-2.5 rad/s) and phases, plus 1% noise.
Compared in one run, on the same trials, with the same rank settings (a fixed rank 10, the optimal
hard threshold, and full rank):
- hosejax `dmd_batch` (jit(vmap), one device) and `dmd_sharded` (the trials split over the CPU
  devices, a loop on each), projected (svd) DMD, results fetched to the host;
- PyDMD `DMD(svd_rank=10 | 0 | -1).fit` in a Python loop (the same algorithm, Schmid 2010).
Each is timed with the BLAS library's default threads and, where threadpoolctl is installed, with one
BLAS thread (both tools: batch parallelism then has the cores to itself). The eigenvalues of every
trial are matched against PyDMD's.
"""

from __future__ import annotations

import time
import warnings

import jax
import numpy as np
from pydmd import DMD
from scipy.optimize import linear_sum_assignment

from hosejax.koopman import DMDSettings, dmd_batch, dmd_sharded

SETTINGS = (
    ("rank 10", DMDSettings("svd", rank=10), 10),
    ("auto rank", DMDSettings("svd", auto=True), 0),
    ("full rank", DMDSettings("svd"), -1),
)


def camera_trials(trials: int, points: int, m: int, seed: int = 0) -> np.ndarray:
    """(trials, 3*points, m) synthetic tube centrelines [x; y; z], dt = 1 s."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, points)[:, None]
    t = np.arange(m)[None, :]
    out = np.empty((trials, 3 * points, m))
    for i in range(trials):
        x = 0.05 * s**2 * np.ones_like(t)  # mean shape
        y = np.zeros_like(x)
        for j in range(4):
            shape = np.sin((j + 0.5) * np.pi * s) * rng.uniform(0.2, 1.0)
            phase = rng.uniform(0, 2 * np.pi) + rng.uniform(0.3, 2.5) * t
            decay = np.exp(rng.uniform(-0.03, 0.0) * t)
            x = x + shape * decay * np.cos(phase)
            y = y + shape * decay * np.sin(phase)
        z = s * np.ones_like(t)
        clean = np.concatenate([x, y, z])
        out[i] = clean + 0.01 * np.abs(clean).max() * rng.normal(size=clean.shape)
    return out


def _best(fn, reps: int) -> float:
    best = float("inf")
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _pydmd_loop(S, svd_rank):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its condition-number check; the same trials for both
        return [DMD(svd_rank=svd_rank).fit(x) for x in S]


def _blas_settings():
    """(label, context manager factory) pairs: the default, and 1 BLAS thread if we can set it."""
    import contextlib

    out = [("default BLAS threads", contextlib.nullcontext)]
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return out
    out.append(("1 BLAS thread", lambda: threadpool_limits(limits=1, user_api="blas")))
    return out


def run(quick: bool = False) -> dict:
    trials, points, m = (16, 100, 40) if quick else (64, 200, 69)
    reps = 2 if quick else 3
    S = camera_trials(trials, points, m)
    n = S.shape[1]
    rows, agreement, ranks, compile_s = [], {}, {}, {}
    for label, settings, svd_rank in SETTINGS:
        t0 = time.perf_counter()
        batch = jax.tree.map(np.asarray, dmd_batch(S, settings))
        dmd_sharded(S, settings)["rank"].block_until_ready()
        compile_s[label] = time.perf_counter() - t0
        models = _pydmd_loop(S, svd_rank)
        errs, rs = [], batch["rank"]
        for i, model in enumerate(models):
            ours = batch["eigenvalues"][i, : rs[i]]
            assert len(model.eigs) == rs[i], (label, i, len(model.eigs), rs[i])
            cost = np.abs(ours[:, None] - model.eigs[None, :])
            a, b = linear_sum_assignment(cost)
            errs.append(cost[a, b].max())
        agreement[label] = max(errs)
        ranks[label] = sorted(set(rs.tolist()))
    for blas, limits in _blas_settings():
        with limits():
            for label, settings, svd_rank in SETTINGS:
                t_batch = _best(lambda s=settings: jax.tree.map(np.asarray, dmd_batch(S, s)), reps)
                t_shard = _best(
                    lambda s=settings: jax.tree.map(np.asarray, dmd_sharded(S, s)), reps
                )
                t_pydmd = _best(lambda r=svd_rank: _pydmd_loop(S, r), reps)
                ndev = len(jax.local_devices())
                for method, seconds in (
                    ("hosejax dmd_batch (1 device)", t_batch),
                    (f"hosejax dmd_sharded ({ndev} devices)", t_shard),
                    ("PyDMD DMD loop", t_pydmd),
                ):
                    rows.append(
                        {
                            "method": f"{label}, {blas}: {method}",
                            "rate": trials / seconds,
                            "seconds": seconds,
                            "ratio": t_pydmd / seconds,
                        }
                    )
    best = {}
    for label, _, _ in SETTINGS:
        mine = [r for r in rows if r["method"].startswith(label) and "hosejax" in r["method"]]
        theirs = [r for r in rows if r["method"].startswith(label) and "PyDMD" in r["method"]]
        best[label] = max(r["rate"] for r in mine) / max(r["rate"] for r in theirs)
    return {
        "description": f"{trials} trials of ({n}, {m}) snapshot matrices, projected (svd) DMD",
        "unit": "trials/s",
        "trials": trials,
        "shape": [n, m],
        "rows": rows,
        "eigenvalue_agreement": agreement,
        "ranks": ranks,
        "summary": [
            "ratio = PyDMD loop time / this row's time, same rank setting and BLAS threads",
            "best hosejax vs best PyDMD: "
            + ", ".join(f"{k} x{v:.1f}" for k, v in best.items())
            + " (goal was x10)",
            "max |lambda_hosejax - lambda_PyDMD| over all trials: "
            + ", ".join(f"{k} {v:.1e}" for k, v in agreement.items()),
            "ranks used: " + ", ".join(f"{k} {v}" for k, v in ranks.items()),
            "first call (compile) of dmd_batch + dmd_sharded: "
            + ", ".join(f"{k} {v:.1f} s" for k, v in compile_s.items()),
            "both tools spend the time in the same LAPACK calls (an SVD of X, an eigensolve of up "
            "to 68 x 68, a least-squares fit): hosejax saves PyDMD's second SVD (its condition-"
            "number check), the 600-row complex lstsq and the Python overhead, and spreads trials "
            "over the cores; with the BLAS's own threads on, small LAPACK calls oversubscribe "
            "the 2 cores",
        ],
    }
