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
PyDMD loop, one BLAS thread each; where the command's time goes, stage by stage; and the flops of the
method of snapshots against the machine's matrix-multiply rate (numpy, 1 and all threads).
`python benchmarks/bench_koopman.py snapshots FILE` writes the 4096-trial snapshot file and
`... pydmd FILE` runs the reference (h5py read + PyDMD loop) as a process of its own, to time the two
commands from outside.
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


def matmul_peak(size: int = 2000, reps: int = 3) -> dict:
    """The machine's double-precision matrix-multiply rate (Gflop/s): the best of `reps` numpy
    products of two size x size matrices (2 size**3 flops) on 1 BLAS thread and on all cores."""
    import os

    from threadpoolctl import threadpool_limits

    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(size, size)), rng.normal(size=(size, size))
    out = {}
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    for threads in sorted({1, cores or 1}):
        with threadpool_limits(limits=threads, user_api="blas"):
            a @ b  # warm-up
            best = min(_times(lambda: a @ b, reps))
        out[threads] = 2.0 * size**3 / best / 1e9
    return out


def gram_path_flops(n: int, m: int, r: int) -> dict:
    """Flops of one trial of the method of snapshots (svd, rank r), by stage: the Gram matrix S^T S
    as a general product (2 m^2 n), the symmetric eigensolve of X^T X (q = m-1: tridiagonal
    reduction 4/3 q^3, divide and conquer and back-transformation about 10/3 q^3; LAPACK's own
    counts vary with the spectrum), the reduced operator P^T (X^T Y) P (2 q^2 r + 2 q r^2) and its
    eigenpairs (~25 r^3), and the modes [Re C, Im C]^T X^T (2 (2r) q n) with their norms (4 r n)."""
    q = m - 1
    return {
        "gram": 2.0 * m * m * n,
        "eigh": (4.0 / 3.0 + 10.0 / 3.0) * q**3,
        "reduced": 2.0 * q * q * r + 2.0 * q * r * r + 25.0 * r**3,
        "modes": 2.0 * (2 * r) * q * n + 4.0 * r * n,
    }


def command_breakdown(snap, out, settings) -> dict:
    """Where `hosejax koopman`'s time goes, stage by stage, in this process (as the command runs
    them): reading the snapshot file, the kept points and mean shape, the DMD (its host matrix
    products, the XLA program, the QR fallback), the warnings, writing koopman.h5, the summary."""
    import contextlib
    import importlib
    import io

    from hosejax import limits
    from hosejax.camera.pipeline import read_snapshots
    from hosejax.koopman import files
    from hosejax.koopman import snapshots as snapshotsmod

    dmdmod = importlib.import_module(
        "hosejax.koopman.dmd"
    )  # the module (the package's dmd is the function)

    t = {}
    limits.no_hugepage_stalls()  # as the command does first
    t0 = time.perf_counter()
    snaps = read_snapshots(snap)
    t["read snapshot file (h5py)"] = time.perf_counter() - t0
    xyz = snaps["xyz"]
    ntrial, nframe, npoint, _ = xyz.shape
    t0 = time.perf_counter()
    frame_sum = np.add.reduce(xyz, axis=1)
    np.isfinite(np.add.reduce(frame_sum, axis=0)).all()
    np.all(snaps["valid"], axis=(0, 1))
    t["kept points, mean shape"] = time.perf_counter() - t0
    rows = xyz.reshape(ntrial, nframe, 3 * npoint)
    dt = np.full(ntrial, snaps["dt"])
    totals = []
    with dmdmod.one_blas_thread():
        for _ in range(2):  # the first call compiles (or loads from the compilation cache)
            stages = {}
            t0 = time.perf_counter()
            snapshotsmod.gram_batch(rows, settings, dt, "rank", timings=stages)
            totals.append(time.perf_counter() - t0)
    for k, v in stages.items():
        t[f"DMD: {k}"] = v
    t["DMD: the rest (assembling the result)"] = totals[1] - sum(stages.values())
    t["DMD: compiling (first call minus second)"] = max(totals[0] - totals[1], 0.0)
    del snaps, rows, xyz
    a = files.analyse(snap, settings)  # the whole analysis once more, for the stages after it
    t0 = time.perf_counter()
    files.warnings_by_trial(_legacy(a), a["dt"], settings, [f"trial {i}" for i in range(ntrial)])
    t["warnings (all trials)"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    files.write_koopman(out, a, settings, force=True)
    t["write koopman.h5"] = time.perf_counter() - t0
    from hosejax.cli import koopman as cli

    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        cli.print_summary(a, settings, out)
    t["print the summary"] = time.perf_counter() - t0
    return t


def _legacy(a: dict) -> dict:
    from hosejax.koopman.results import LEGACY_KEYS

    return {k: a[k] for k in LEGACY_KEYS}


def command_run(quick: bool) -> dict:
    """The whole `hosejax koopman --rank 10` command (a fresh process: start-up, reading the snapshot
    file, compiling, the kernel, writing koopman.h5) vs the same file read with h5py and a PyDMD loop
    (one BLAS thread); the kernels alone on the same trials, in this process; where the command's
    time goes; and the flops of the method of snapshots against the machine's matrix-multiply rate."""
    import os
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    from threadpoolctl import threadpool_limits

    from hosejax.camera.pipeline import read_snapshots, snapshot_matrix

    trials, reps = (128, 2) if quick else (4096, 3)
    n, m, r = 600, 69, 10
    S = camera_trials(trials, 200, m, seed=1)
    settings = DMDSettings("svd", rank=r)
    with tempfile.TemporaryDirectory() as tmp:
        snap = write_snapshot_file(Path(tmp) / "snapshots.h5", S)
        out = Path(tmp) / "koopman.h5"
        hosejax = [sys.executable, "-m", "hosejax", "koopman", str(snap), "--rank", str(r)]
        hosejax += ["--out", str(out), "--force", "-q"]

        def ours():
            out.unlink(missing_ok=True)  # not timed
            t0 = time.perf_counter()
            subprocess.run(hosejax, check=True, stdout=subprocess.DEVNULL, env=os.environ.copy())
            return time.perf_counter() - t0

        def theirs():
            X = snapshot_matrix(read_snapshots(snap)["xyz"])
            _pydmd_loop(X, r)

        ours()  # warm-up: the compilation cache, the file in the page cache
        t_cmd = [ours() for _ in range(reps)]
        breakdown = command_breakdown(snap, out, settings)
        with threadpool_limits(limits=1, user_api="blas"):
            t_py_cmd = _times(theirs, reps)
            fetch = dict(mode_columns="rank")
            jax.tree.map(np.asarray, dmd_batch(S, settings, **fetch))  # compile
            t_kernel = _times(
                lambda: jax.tree.map(np.asarray, dmd_batch(S, settings, **fetch)), reps
            )
            t_py = _times(lambda: _pydmd_loop(S, r), reps)
    med = {
        k: float(np.median(v))
        for k, v in (("cmd", t_cmd), ("py_cmd", t_py_cmd), ("kernel", t_kernel), ("py", t_py))
    }
    rows = [
        {
            "method": f"{trials} trials, rank {r}, 1 BLAS thread: {name}",
            "rate": trials / med[k],
            "seconds": med[k],
            "ratio": med[ref] / med[k],
            "note": _spread(ts),
        }
        for name, k, ref, ts in (
            ("hosejax dmd_batch kernel (modes of rank columns)", "kernel", "py", t_kernel),
            ("PyDMD DMD loop", "py", "py", t_py),
            ("hosejax koopman command (read, DMD, write koopman.h5)", "cmd", "py_cmd", t_cmd),
            ("h5py read + PyDMD DMD loop", "py_cmd", "py_cmd", t_py_cmd),
        )
    ]
    flops = gram_path_flops(n, m, r)
    per_trial = sum(flops.values())
    peak = matmul_peak()
    cores = max(peak)
    rate = trials * per_trial / med["kernel"] / 1e9
    in_process = sum(breakdown.values())
    parts = ", ".join(f"{k} {v:.2f} s" for k, v in breakdown.items())
    return {
        "rows": rows,
        "breakdown_s": breakdown,
        "flops_per_trial": flops,
        "matmul_gflops": peak,
        "summary": [
            f"{trials} trials of ({n}, {m}), rank {r}: kernel x{med['py'] / med['kernel']:.1f} "
            f"(goal x10), whole command x{med['py_cmd'] / med['cmd']:.1f} (goal x4) vs a PyDMD loop",
            f"the whole command, {med['cmd']:.2f} s (median of {reps} fresh processes): {parts}; "
            f"the rest, {med['cmd'] - in_process:.2f} s, is start-up (Python, importing JAX and "
            "scipy, the compilation cache)",
            f"the method of snapshots: {per_trial / 1e6:.1f} Mflop a trial ("
            + ", ".join(f"{k} {v / 1e6:.2f}" for k, v in flops.items())
            + f"), {trials * per_trial / 1e9:.1f} Gflop for the batch: {rate:.1f} Gflop/s in the "
            f"kernel, {100 * rate / peak[cores]:.0f}% of the machine's matrix-multiply rate "
            f"(numpy, 2000 x 2000: {peak[1]:.1f} Gflop/s on 1 thread, {peak[cores]:.1f} on "
            f"{cores}); at that rate the batch would take {trials * per_trial / peak[cores] / 1e9:.2f} s",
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
            "hosejax's svd-DMD is the method of snapshots (one 69 x 69 Gram matrix S^T S a trial, "
            "a 68 x 68 symmetric eigensolve, modes X (P W) of only the kept columns), falling back "
            "per trial to QR + SVD of R where cond(X) > 1e3; PyDMD runs an SVD of the 600 x 68 "
            "X (and a second one for its condition-number check) per trial",
        ],
    }


def _main(argv=None) -> int:
    """`python benchmarks/bench_koopman.py snapshots FILE [TRIALS]`: write the benchmark's snapshot
    file (default 4096 trials); `... pydmd FILE`: read it with h5py and run the PyDMD loop at rank 10,
    one BLAS thread (the reference the whole command is timed against, as a process of its own)."""
    import argparse
    from pathlib import Path

    parser = argparse.ArgumentParser(description=_main.__doc__)
    parser.add_argument("what", choices=("snapshots", "pydmd"))
    parser.add_argument("file")
    parser.add_argument("trials", nargs="?", type=int, default=4096)
    args = parser.parse_args(argv)
    if args.what == "snapshots":
        write_snapshot_file(Path(args.file), camera_trials(args.trials, 200, 69, seed=1))
        return 0
    from threadpoolctl import threadpool_limits

    from hosejax.camera.pipeline import read_snapshots, snapshot_matrix

    with threadpool_limits(limits=1, user_api="blas"):
        _pydmd_loop(snapshot_matrix(read_snapshots(Path(args.file))["xyz"]), 10)
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
