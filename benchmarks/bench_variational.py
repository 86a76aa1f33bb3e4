"""The variational integrator (1.23) for a batch of 1000 harmonic oscillators, 10^5 steps each.

Compared on the same initial conditions (x_0 random, x_1 = x_0 + h v_0) in one run:
- hosejax `schemes.oscillator_vi`, the explicit recursion (1.23) in a jitted lax.scan, vmapped over the
  batch;
- hosejax `variational.integrate_pair` with `thesis_oscillator` (1.21): the general DEL stepper that
  solves each step by Newton's method with autodiff Jacobians, vmapped over the batch;
- a numpy loop over the steps, vectorized over the 1000 oscillators (the ratio baseline);
- a pure-Python loop over one oscillator, timed on fewer steps and reported per oscillator-step.
Only the final states are kept (save_every = n_steps), so memory stays small. The rate counts
oscillator-steps per second; compilation is excluded (compiled first), the best of a few repeats is
reported, and the final states of the three batched methods are checked to agree.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from hosejax.integrate import variational
from hosejax.models.vi import discrete, schemes
from hosejax.models.vi.oscillator import OscillatorParams

BATCH = 1000
M, K, H = 1.0, 1.0, 0.5


def _best(fn, repeat):
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def numpy_loop(x0, x1, n_steps):
    """(1.23) with numpy arrays over the batch, one Python iteration per step."""
    c = 2.0 - K * H * H / M
    x_prev, x_cur = x0.copy(), x1.copy()
    for _ in range(n_steps - 1):
        x_prev, x_cur = x_cur, c * x_cur - x_prev
    return x_prev, x_cur


def python_loop(x0, x1, n_steps):
    """(1.23) for one oscillator in plain Python floats."""
    c = 2.0 - K * H * H / M
    x_prev, x_cur = float(x0), float(x1)
    for _ in range(n_steps - 1):
        x_prev, x_cur = x_cur, c * x_cur - x_prev
    return x_cur


def run(quick: bool = False) -> dict:
    n_steps = 10_000 if quick else 100_000
    repeat = 3
    rng = np.random.default_rng(0)
    x0 = rng.uniform(-1, 1, BATCH)
    v0 = rng.uniform(-1, 1, BATCH)
    x1 = x0 + H * v0
    work = BATCH * n_steps
    p = OscillatorParams(m=M, k=K)
    rows = []

    scheme = jax.jit(
        jax.vmap(lambda a, b: schemes.oscillator_vi(a, b, H, n_steps, p, save_every=n_steps))
    )
    xa, xb = jnp.asarray(x0), jnp.asarray(x1)
    t0 = time.perf_counter()
    jax.block_until_ready(scheme(xa, xb))
    compile_a = time.perf_counter() - t0
    dt_a, out_a = _best(lambda: jax.block_until_ready(scheme(xa, xb)), repeat)
    final_a = np.asarray(out_a)[:, -1]

    ld = discrete.thesis_oscillator(p)
    stepper = jax.jit(
        jax.vmap(lambda a, b: variational.integrate_pair(ld, a, b, H, n_steps, save_every=n_steps))
    )
    t0 = time.perf_counter()
    jax.block_until_ready(stepper(xa, xb))
    compile_b = time.perf_counter() - t0
    dt_b, out_b = _best(lambda: jax.block_until_ready(stepper(xa, xb)), repeat)
    final_b = np.asarray(out_b.q)[:, -1]
    status_b = np.asarray(out_b.status)
    iters_b = int(np.asarray(out_b.iterations).max())

    dt_c, out_c = _best(lambda: numpy_loop(x0, x1, n_steps), repeat)
    final_c = out_c[1]

    dt_d, out_d = _best(lambda: python_loop(x0[0], x1[0], n_steps), repeat)

    rows.append(
        {
            "method": "hosejax scheme (1.23), jitted scan, vmap over batch",
            "rate": work / dt_a,
            "seconds": dt_a,
            "compile_s": compile_a,
        }
    )
    rows.append(
        {
            "method": "hosejax general DEL stepper (Newton), vmap over batch",
            "rate": work / dt_b,
            "seconds": dt_b,
            "compile_s": compile_b,
            "note": f"Newton iterations per step <= {iters_b}",
        }
    )
    rows.append(
        {
            "method": "numpy loop over steps, vectorized over batch",
            "rate": work / dt_c,
            "seconds": dt_c,
        }
    )
    rows.append(
        {
            "method": "pure Python loop, one oscillator (extrapolated)",
            "rate": n_steps / dt_d,
            "seconds": dt_d * BATCH,
            "note": f"timed on 1 oscillator x {n_steps:,} steps; seconds extrapolated to the batch",
        }
    )
    baseline = work / dt_c
    for row in rows:
        row["ratio"] = row["rate"] / baseline

    scale = max(1.0, float(np.max(np.abs(final_c))))
    diff_ab = float(np.max(np.abs(final_a - final_b))) / scale
    diff_ac = float(np.max(np.abs(final_a - final_c))) / scale
    diff_ad = abs(out_d - float(final_a[0])) / scale
    agree = max(diff_ab, diff_ac, diff_ad) < 1e-9 and bool(np.all(status_b == 0))
    summary = [
        f"{BATCH} oscillators x {n_steps:,} steps (h = {H}, m = k = 1); rates in oscillator-steps/s",
        f"scheme (1.23) vs numpy: x{rows[0]['ratio']:,.1f}; general Newton stepper vs numpy: "
        f"x{rows[1]['ratio']:,.2f}; pure Python vs numpy: x{rows[3]['ratio']:,.3f}",
        f"final states agree: max |scheme - DEL stepper| = {diff_ab:.1e}, "
        f"|scheme - numpy| = {diff_ac:.1e}, |scheme - Python| = {diff_ad:.1e} (relative to max |x|); "
        f"stepper status all converged: {bool(np.all(status_b == 0))}",
    ]
    if not agree:
        summary.append("WARNING: the methods disagree beyond 1e-9")
    return {
        "description": f"variational integrator (1.23), {BATCH} oscillators x {n_steps:,} steps",
        "unit": "steps/s",
        "rows": rows,
        "summary": summary,
        "agreement": {
            "scheme_vs_stepper": diff_ab,
            "scheme_vs_numpy": diff_ac,
            "scheme_vs_python": diff_ad,
            "ok": agree,
        },
    }
