"""Batched DMD (thesis §5.5): 64 trials of (600, 69) snapshot matrices, hosejax vs a PyDMD loop.

The trials are synthetic camera runs like the thesis's (69 photos, 1 s apart, 5.5.2): a hanging tube's
centreline, 200 points stacked as [x; y; z] (5.25), carrying a mean shape and four rotating,
slowly decaying bending modes with random frequencies (0.3-2.5 rad/s) and phases, plus 1% noise.
Compared in one run, on the same trials, with the same rank settings (a fixed rank 10, the optimal
hard threshold, and full rank):
- hosejax `dmd_batch` (jit(vmap), one device) and `dmd_sharded` (the trials split over the CPU
  devices, a loop on each), projected (svd) DMD, results fetched to the host;
- PyDMD `DMD(svd_rank=10 | 0 | -1).fit` in a Python loop (the same algorithm, Schmid 2010);
and at rank 10 on 4096 trials (128 with --quick) the kernels alone and the whole `hosejax koopman`
command (a fresh process reading a snapshot file and writing koopman.h5) vs reading the file and a
PyDMD loop, one BLAS thread each.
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


def _times(fn, reps: int) -> list[float]:
    out = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def _best(fn, reps: int) -> float:
    """The median of `reps` runs (the machine is shared: medians, with the spread where reported)."""
    return float(np.median(_times(fn, reps)))


def _spread(ts) -> str:
    return f"median {np.median(ts):.2f} s (min {min(ts):.2f}, max {max(ts):.2f}, {len(ts)} runs)"


def write_snapshot_file(path, S, dt: float = 1.0):
    """A snapshot file as `hosejax track` writes it, from (trials, 3N, m) matrices [x; y; z]."""
    import types

    from hosejax.camera.pipeline import Snapshots, write_snapshots

    trials, n, m = S.shape
    xyz = S.reshape(trials, 3, n // 3, m).transpose(0, 3, 2, 1).copy()  # (trial, frame, point, 3)
    rows = 4  # the raw camera centrelines are not read by hosejax koopman
    one = types.SimpleNamespace(left="left", right="right", rest_left="rest", rest_right="rest")
    snaps = Snapshots(
        xyz=xyz,
        valid=np.ones(xyz.shape[:3], bool),
        time=dt * np.arange(m),
        centre_left=np.zeros((trials, m, rows)),
        centre_right=np.zeros((trials, m, rows)),
        rest_left=np.zeros((trials, rows)),
        rest_right=np.zeros((trials, rows)),
        threshold_left=np.zeros(trials),
        threshold_right=np.zeros(trials),
        arc_step=np.ones(trials),
        trials=[one],  # the folder names only (one: 4096 of them exceed an HDF5 attribute)
        dt=dt,
        angle_deg=0.0,
        scale=None,
        units="px",
    )
    return write_snapshots(path, snaps, force=True)


def command_run(quick: bool) -> dict:
    """The whole `hosejax koopman --rank 10` command (a fresh process: start-up, reading the snapshot
    file, compiling, the kernel, writing koopman.h5) vs the same file read with h5py and a PyDMD loop
    (one BLAS thread); and the kernels alone on the same trials, in this process."""
    import os
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    from threadpoolctl import threadpool_limits

    from hosejax.camera.pipeline import read_snapshots, snapshot_matrix

    trials, reps = (128, 2) if quick else (4096, 3)
    S = camera_trials(trials, 200, 69, seed=1)
    settings = DMDSettings("svd", rank=10)
    with tempfile.TemporaryDirectory() as tmp:
        snap = write_snapshot_file(Path(tmp) / "snapshots.h5", S)
        out = Path(tmp) / "koopman.h5"
        hosejax = [sys.executable, "-m", "hosejax", "koopman", str(snap), "--rank", "10"]
        hosejax += ["--out", str(out), "--force", "-q"]

        def ours():
            out.unlink(missing_ok=True)  # not timed: removing a 2.7 GB file takes seconds itself
            t0 = time.perf_counter()
            subprocess.run(hosejax, check=True, stdout=subprocess.DEVNULL, env=os.environ.copy())
            return time.perf_counter() - t0

        def theirs():
            X = snapshot_matrix(read_snapshots(snap)["xyz"])
            _pydmd_loop(X, 10)

        t_cmd = [ours() for _ in range(reps)]
        with threadpool_limits(limits=1, user_api="blas"):
            t_py_cmd = _times(theirs, reps)
            jax.tree.map(np.asarray, dmd_batch(S, settings))  # compile
            t_kernel = _times(lambda: jax.tree.map(np.asarray, dmd_batch(S, settings)), reps)
            t_py = _times(lambda: _pydmd_loop(S, 10), reps)
    med = {
        k: float(np.median(v))
        for k, v in (("cmd", t_cmd), ("py_cmd", t_py_cmd), ("kernel", t_kernel), ("py", t_py))
    }
    rows = [
        {
            "method": f"{trials} trials, rank 10, 1 BLAS thread: {name}",
            "rate": trials / med[k],
            "seconds": med[k],
            "ratio": med[ref] / med[k],
            "note": _spread(ts),
        }
        for name, k, ref, ts in (
            ("hosejax dmd_batch kernel", "kernel", "py", t_kernel),
            ("PyDMD DMD loop", "py", "py", t_py),
            ("hosejax koopman command (read, DMD, write koopman.h5)", "cmd", "py_cmd", t_cmd),
            ("h5py read + PyDMD DMD loop", "py_cmd", "py_cmd", t_py_cmd),
        )
    ]
    return {
        "rows": rows,
        "summary": [
            f"{trials} trials of (600, 69), rank 10: kernel x{med['py'] / med['kernel']:.1f} "
            f"(goal x10), whole command x{med['py_cmd'] / med['cmd']:.1f} (goal x4) vs a PyDMD loop"
        ],
    }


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
    command = command_run(quick)
    rows += command["rows"]
    return {
        "description": f"{trials} trials of ({n}, {m}) snapshot matrices, projected (svd) DMD",
        "unit": "trials/s",
        "trials": trials,
        "shape": [n, m],
        "rows": rows,
        "eigenvalue_agreement": agreement,
        "ranks": ranks,
        "summary": [
            "ratio = PyDMD loop time / this row's time, same rank setting and BLAS threads; "
            "times are medians of repeated runs",
            *command["summary"],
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
