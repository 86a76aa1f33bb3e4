"""Trajectory ensembles of the 3-point tube: 200,000 solves of (3.38), tau in [0, 5], 101 saved times,
rtol = atol = 1e-6, Dormand-Prince 5(4), the singular stops included.

The ensemble is a (u0, xi) grid times a grid of initial conditions (x0, xdot0); about one in six runs
into the singular point and stops early (status 2), the rest run to t1. Compared on the same problems
in one run (`--quick`: 2,000 of them):
- hosejax: the whole `hosejax sweep` command (a fresh process: start-up, tracing, XLA compile with the
  persistent compile cache off, the solves on 2 CPU devices, the HDF5 result written); the headline row.
  The kernel alone (compiled, inputs on the devices, results fetched) and the command with its compile
  cache warm (hosejax's default on a repeated sweep) are reported in that row and in the summary;
- the peer: a compiled per-trajectory Dormand-Prince in numba with 2 threads over the trajectories
  (`peer_dopri_numba`, the same error control, dense output and stop rules), timed after its compile
  (its compile time reported separately), and checked against hosejax's result file: max |dx| over the
  saved samples, statuses equal;
- scipy.integrate.solve_ivp (RK45, the same tolerances and output times) in a Python loop, timed on a
  random subset of the trajectories that run to t1 (scipy has no stop rules).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml
from scipy.integrate import solve_ivp

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import peer_dopri_numba as peer  # noqa: E402

TEXT = """\
name: bench_traj
model: tube3
grid:
  u0: {{start: 0.3, stop: 1.0, num: {n_u}}}
  xi: {{start: 0.5, stop: 5.0, num: {n_xi}}}
compute: [trajectories]
trajectories:
  t1: 5.0
  saveat: {{num: 101}}
  x0: {{start: -1.5, stop: 9.0, num: {n_x}}}
  xdot0: {{start: -4.0, stop: 4.0, num: {n_v}}}
  rtol: 1e-6
  atol: 1e-6
  solver: Dopri5
  chunk: {chunk}
"""

FULL = dict(n_u=20, n_xi=10, n_x=25, n_v=40, chunk=50000)  # 200,000 trajectories
QUICK = dict(n_u=5, n_xi=4, n_x=10, n_v=10, chunk=2000)  # 2,000


def _sweep_command(config: Path, out: Path) -> list[str]:
    return [
        sys.executable,
        "-m",
        "hosejax",
        "sweep",
        str(config),
        "--out",
        str(out),
        "--force",
        "--json",
        "-q",
    ]


def _run_sweep(config: Path, out: Path, cache: str) -> tuple[float, dict]:
    """Wall seconds of one whole `hosejax sweep` process, and its JSON summary."""
    env = {**os.environ, "HOSEJAX_CACHE_DIR": cache}
    t0 = time.perf_counter()
    done = subprocess.run(
        _sweep_command(config, out), env=env, capture_output=True, text=True, check=True
    )
    seconds = time.perf_counter() - t0
    return seconds, json.loads(done.stdout.strip().splitlines()[-1])


def _kernel(cfg_text: str) -> dict:
    """The sweep's trajectory kernel alone, in this process: compile, then the best of 2 runs."""
    import jax

    from hosejax.sweep import runner, tasks
    from hosejax.sweep.config import parse_config

    cfg = parse_config(cfg_text)
    (group,) = tasks.groups(cfg)
    gk = tasks.group_kernel(cfg, group)
    rows_all = gk.inputs(0, group.size)
    devices = jax.local_devices()
    mesh = runner.hdev.batch_mesh(devices)
    batch = -(-group.per_task // len(devices)) * len(devices)
    import jax.numpy as jnp

    run_kernel, compile_s, shardings = runner._compile(
        gk.fn, mesh, (jnp.zeros((batch, rows_all.shape[1])), *gk.statics), {0}
    )

    def all_tasks():
        for k in range(group.n_tasks):
            a, b = group.task_range(k)
            block = runner._padded(rows_all[a:b], batch)
            out = run_kernel(jax.device_put(block, shardings[0]), *gk.statics)
            np.asarray(out["traj_x"])
            np.asarray(out["traj_status"])

    best = float("inf")
    for _ in range(2):
        t0 = time.perf_counter()
        all_tasks()
        best = min(best, time.perf_counter() - t0)
    return {"seconds": best, "compile_s": compile_s, "devices": len(devices)}


def _peer_compile_seconds(cache: Path) -> float:
    """Seconds numba takes to compile the peer from scratch (a fresh process, an empty cache)."""
    code = (
        "import sys, time; sys.path.insert(0, sys.argv[1]); import peer_dopri_numba as p; "
        "t = time.perf_counter(); p.compile_peer(); print(time.perf_counter() - t)"
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    done = subprocess.run(
        [sys.executable, "-c", code, str(HERE)], env=env, capture_output=True, text=True, check=True
    )
    return float(done.stdout.strip().splitlines()[-1])


def run(quick: bool = False) -> dict:
    sizes = QUICK if quick else FULL
    cfg_text = TEXT.format(**sizes)
    config = yaml.safe_load(cfg_text)
    x0, v0, g, ts, settings = peer.ensemble(config)
    n = len(x0)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cfg_path = tmp / "bench_traj.yaml"
        cfg_path.write_text(cfg_text)
        out = tmp / "bench_traj.h5"

        # (a) hosejax: the whole command, no compile cache (compile included) ...
        cold_s, summary = _run_sweep(cfg_path, out, "off")
        # ... and with its compile cache warm (a repeated sweep: the second of two runs)
        cache = str(tmp / "xla-cache")
        _run_sweep(cfg_path, out, cache)
        warm_s, _ = _run_sweep(cfg_path, out, cache)
        import h5py

        with h5py.File(out) as f:
            hx = f["traj_x"][...].reshape(n, -1)
            hs = f["traj_status"][...].reshape(n)
        kernel = _kernel(cfg_text)

        # (b) the numba peer, after its compile: its compile timed in a fresh process with an empty
        # numba cache (here `compile_peer` may only load the machine code from numba's cache)
        peer_compile_s = _peer_compile_seconds(tmp / "numba-cache")
        peer.compile_peer(threads=2)
        peer_s = float("inf")
        for _ in range(2):
            t0 = time.perf_counter()
            theirs = peer.solve(x0, v0, g, ts, threads=2, **settings)
            peer_s = min(peer_s, time.perf_counter() - t0)

    rows.append(
        {
            "method": "hosejax sweep, the whole command (start-up, compile, 2 CPU devices, HDF5 written)",
            "rate": n / cold_s,
            "seconds": cold_s,
            "compile_s": summary["compile_s"],
            "kernel_seconds": kernel["seconds"],
            "kernel_rate": n / kernel["seconds"],
            "warm_cache_seconds": warm_s,
            "note": f"kernel alone {n / kernel['seconds']:,.0f} solves/s; "
            f"with the compile cache warm {n / warm_s:,.0f} solves/s",
        }
    )
    rows.append(
        {
            "method": "numba Dormand-Prince per trajectory, prange over 2 threads (after its compile)",
            "rate": n / peer_s,
            "seconds": peer_s,
            "compile_s": peer_compile_s,
            "note": f"compile {peer_compile_s:.1f} s (not counted)",
        }
    )

    # agreement hosejax vs the peer (the same method and error control: equal to rounding, step for
    # step, except where a rounding-level difference flips a step decision)
    both = np.isfinite(hx) & np.isfinite(theirs["x"])
    max_dx = float(np.max(np.abs(hx - theirs["x"]), where=both, initial=0.0))
    same_status = float(np.mean(hs == theirs["status"]))
    same_nan = float(np.mean(np.isnan(hx) == np.isnan(theirs["x"])))

    # (c) scipy on a random subset of those that ran to t1
    rng = np.random.default_rng(1)
    ok = np.flatnonzero(hs == 0)
    subset = rng.choice(ok, size=min(len(ok), 300 if quick else 2000), replace=False)
    t0 = time.perf_counter()
    errs = []
    for i in subset:
        sol = solve_ivp(
            _numpy_field(g[i]),
            (0.0, 5.0),
            [x0[i], v0[i]],
            method="RK45",
            rtol=1e-6,
            atol=1e-6,
            t_eval=ts,
        )
        errs.append(np.max(np.abs(sol.y[0] - hx[i])))
    dt_scipy = time.perf_counter() - t0
    scipy_rate = len(subset) / dt_scipy
    rows.append(
        {
            "method": "scipy solve_ivp RK45 loop",
            "rate": scipy_rate,
            "seconds": dt_scipy,
            "note": f"timed on {len(subset):,} of the same problems",
        }
    )
    for row in rows:
        row["ratio"] = row["rate"] / scipy_rate
    counts = {int(c): int((hs == c).sum()) for c in np.unique(hs)}
    whole, numba_row = rows[0], rows[1]
    return {
        "description": f"{n:,} trajectories of (3.38), t in [0, 5], 101 saved times, "
        "rtol = atol = 1e-6, Dormand-Prince 5(4)",
        "unit": "solves/s",
        "solves": n,
        "rows": rows,
        "summary": [
            f"hosejax's whole command vs the numba peer after its compile: "
            f"x{whole['rate'] / numba_row['rate']:.2f} ({whole['seconds']:.1f} s, of which XLA compile "
            f"{whole['compile_s']:.1f} s, vs {numba_row['seconds']:.1f} s; the peer's compile "
            f"{numba_row['compile_s']:.1f} s not counted)",
            f"with its compile cache warm (a repeated sweep): {warm_s:.1f} s, "
            f"x{(n / warm_s) / numba_row['rate']:.2f} the peer",
            f"kernel alone ({kernel['devices']} CPU devices): {n / kernel['seconds']:,.0f} solves/s, "
            f"x{(n / kernel['seconds']) / numba_row['rate']:.2f} the peer",
            f"agreement with the peer: max |dx| = {max_dx:.1e} over the saved samples, statuses equal "
            f"for {same_status:.2%}, NaN samples (after a stop) equal for {same_nan:.2%}",
            f"agreement with scipy (RK45 at the same tolerances): max |dx| = {max(errs):.1e}",
            f"statuses of the {n:,} trajectories: {counts} (0 ok, 2 singular: stopped early)",
        ],
    }


def _numpy_field(gi):
    """(3.38) as a plain numpy right-hand side for scipy (the same equations as
    `tube3.equations.residual`, from the groups A, βZ, V0, P, M0)."""
    A, bZ, V0, P, M0 = (float(v) for v in gi)

    def f(t, y):
        x, v = y
        ratio = 1 - 0.5 * bZ * x * x  # (3.14)
        v1 = V0 * ratio + bZ * x * v  # (3.39)
        rest = (
            (bZ + 0.5 * A + 0.5) * v * v
            - bZ * V0 * x * v
            + 2 * v1 * v
            + 1.5 * v1 * v1
            - 1.5 * V0 * V0 * ratio * (1 + x) ** 2
            + 1.5 * P * x * x
            + P * x
            + 0.5 * V0 * V0 * bZ * x * (1 + x) ** 3
            - M0 * x
        )
        return [v, -rest / (A + 1 + bZ * x)]  # (3.38)

    return f
