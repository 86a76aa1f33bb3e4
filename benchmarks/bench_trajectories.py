"""Trajectory ensembles of the 3-point tube: >= 10^4 solves of (3.38), rtol = atol = 1e-6.

The ensemble is a (u0, xi) grid times a set of initial conditions; a few run into the singular point
and stop early (status 2), the rest run to t1. Compared on the same problems in one run:
- hosejax: the sweep engine's trajectory kernel (diffrax Tsit5 under vmap, one compile), sharded over
  1 and over 2 CPU devices, results fetched to the host;
- scipy.integrate.solve_ivp (RK45, the same tolerances and output times) in a Python loop, timed on a
  random subset of the same problems, and checked against hosejax there.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np
from scipy.integrate import solve_ivp

from hosejax.models import MODELS
from hosejax.models.tube3.params import Tube3Params
from hosejax.sweep import runner, tasks
from hosejax.sweep.config import parse_config

TEXT = """\
name: bench_traj
model: tube3
grid:
  u0: {{start: 0.3, stop: 1.0, num: {n_u}}}
  xi: {{start: 0.5, stop: 5.0, num: {n_xi}}}
compute: [trajectories]
trajectories:
  t1: 5.0
  saveat: {{num: 51}}
  x0: {{start: -1.5, stop: 9.0, num: {n_x}}}
  xdot0: {{start: -4.0, stop: 4.0, num: {n_v}}}
  rtol: 1e-6
  atol: 1e-6
  chunk: {chunk}
"""


def run(quick: bool = False) -> dict:
    sizes = (
        dict(n_u=5, n_xi=4, n_x=5, n_v=5, chunk=500)
        if quick
        else dict(n_u=10, n_xi=10, n_x=10, n_v=10, chunk=1000)
    )
    cfg = parse_config(TEXT.format(**sizes))
    (group,) = tasks.groups(cfg)
    n = group.size
    gk = tasks.group_kernel(cfg, group)
    rows_all = gk.inputs(0, n)
    rows = []
    results = {}
    for ndev in (1, 2):
        devices = jax.local_devices()[:ndev]
        if len(devices) < ndev:
            continue
        mesh = runner.hdev.batch_mesh(devices)
        batch = -(-group.per_task // ndev) * ndev
        run_kernel, compile_s, shardings = runner._compile(
            gk.fn, mesh, (jnp.zeros((batch, rows_all.shape[1])), *gk.statics), {0}
        )

        def all_tasks(run_kernel=run_kernel, shardings=shardings, batch=batch):
            outs = []
            for k in range(group.n_tasks):
                a, b = group.task_range(k)
                block = runner._padded(rows_all[a:b], batch)
                outs.append((a, b, run_kernel(jax.device_put(block, shardings[0]), *gk.statics)))
            return {
                name: np.concatenate([np.asarray(o[name])[: b - a] for a, b, o in outs])
                for name in ("traj_x", "traj_status")
            }

        all_tasks()
        best = float("inf")
        for _ in range(2):
            t0 = time.perf_counter()
            out = all_tasks()
            best = min(best, time.perf_counter() - t0)
        results[ndev] = out
        rows.append(
            {
                "method": f"hosejax diffrax Tsit5 ensemble, {ndev} device{'s' if ndev > 1 else ''}",
                "rate": n / best,
                "seconds": best,
                "compile_s": compile_s,
            }
        )
    status = results[1]["traj_status"]
    counts = {int(c): int((status == c).sum()) for c in np.unique(status)}

    # scipy on a random subset of the same problems (of those that ran to t1: scipy has no stop events)
    rng = np.random.default_rng(1)
    ok = np.flatnonzero(status == 0)
    subset = rng.choice(ok, size=min(len(ok), 300 if quick else 2000), replace=False)
    names = cfg.axis_names
    ts = cfg.trajectories.saveat
    fixed = MODELS[cfg.model].fixed_params(cfg).to_dict()
    t0 = time.perf_counter()
    errs = []
    for i in subset:
        row = rows_all[i]
        p = Tube3Params(**{**fixed, **{nm: row[j] for j, nm in enumerate(names)}})
        consts = _numpy_field(p)
        sol = solve_ivp(
            consts, (0.0, 5.0), row[-2:], method="RK45", rtol=1e-6, atol=1e-6, t_eval=ts
        )
        errs.append(np.max(np.abs(sol.y[0] - results[1]["traj_x"][i])))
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
    best_hosejax = max(r["rate"] for r in rows[:-1])
    one = rows[0]["rate"]
    two = rows[1]["rate"] if len(rows) > 2 else one
    return {
        "description": f"{n:,} trajectories of (3.38), t in [0, 5], rtol = atol = 1e-6",
        "unit": "solves/s",
        "solves": n,
        "rows": rows,
        "summary": [
            f"hosejax vs the scipy loop: x{best_hosejax / scipy_rate:,.0f}; 2 devices vs 1: x{two / one:.2f}",
            f"vs the ~2.6e5 solves/s of a compiled per-trajectory Dormand-Prince on these cores: "
            f"x{best_hosejax / 2.6e5:.2f} (a vmapped adaptive solve steps all trajectories in lockstep, "
            "as many steps as the slowest one, and diffrax's per-step bookkeeping costs far more than "
            "the 2-state right-hand side)",
            f"agreement with scipy (RK45 at the same tolerances): max |dx| = {max(errs):.1e}",
            f"statuses of the {n:,} trajectories: {counts} (0 ok, 2 singular: stopped early)",
        ],
    }


def _numpy_field(p: Tube3Params):
    """(3.38) as a plain numpy right-hand side for scipy (the same equations, no JAX in the loop)."""
    h, T, mu0, rho, F1, alpha, beta, xi, u0 = (
        float(getattr(p, k)) for k in ("h", "T", "mu0", "rho", "F1", "alpha", "beta", "xi", "u0")
    )
    A, Z, V0 = alpha / (rho * F1), h * h / F1, u0 * T / h
    P, M0 = xi * T * T / (rho * h * h * F1), mu0 * beta * T * T / (rho * F1)
    bZ = beta * Z

    def f(t, y):
        x, v = y
        ratio = 1 - 0.5 * bZ * x * x
        v1 = V0 * ratio + bZ * x * v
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
        return [v, -rest / (A + 1 + bZ * x)]

    return f
