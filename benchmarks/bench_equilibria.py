"""Equilibria + linear stability of the 3-point tube on a >= 10^6-point (u0, xi) grid.

Compared on the same points in one run:
- hosejax: the sweep engine's compiled grid kernel (equilibria of (3.45) + autodiff stability (3.50)),
  sharded over 1 and over 2 CPU devices, results fetched to the host (no HDF5);
- the same kernel as it was before issue 18 (`kernel_before`), for the ratio;
- hosejax end to end: `run_sweep` including streaming to HDF5 (its `points_per_s`: compile excluded);
- a per-point numpy loop in the thesis's style: numpy.roots of (3.45), then the linearization of each
  real root from the (corrected) hand formulas (3.51)-(3.53) and numpy.roots of (3.50);
- the best vectorized numpy: a closed-form cubic over all points at once, and batched companion-matrix
  eigenvalues (numpy.linalg.eigvals on (N, 3, 3)), each with the vectorized linearization.
The loop is timed on a random subset of the same points (it is ~1e4 points/s) and checked against
hosejax there.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from hosejax.grid import points as grid_points
from hosejax.models import MODELS
from hosejax.models.shared import with_values
from hosejax.models.tube3 import equations as tube3
from hosejax.models.tube3 import kernels
from hosejax.numerics import polynomial as poly
from hosejax.sweep import runner
from hosejax.sweep.config import parse_config

H, T, MU0, RHO, F1, ALPHA, BETA = 0.1, 1.0, 1.0, 11.0, 2.0, 1.0, 3.0

#: issue 18's goals on 2 CPU cores (points/s)
GOAL_KERNEL, GOAL_SWEEP = 1e7, 5e6


# ---- the kernel as it was before issue 18, kept callable for the ratio ----------------------------


def _fence_before(tree, flag):
    """The fence before issue 18: integer outputs were the same in both branches, so XLA hoisted them
    out of the conditional and recomputed them (and the roots under them) in every consumer."""

    def same(v):
        return jax.tree.map(lambda a: a + 0.0 if jnp.issubdtype(a.dtype, jnp.floating) else a, v)

    return jax.lax.cond(flag, lambda v: v, same, tree)


def _cubic_before(a3, a2, a1, a0):
    """`polynomial.cubic_roots_unstacked` before issue 18: three cosines, no fences inside."""
    a3, a2, a1, a0 = (jnp.asarray(v, jnp.float64) for v in (a3, a2, a1, a0))
    a3s = jnp.where(a3 == 0, 1.0, a3)
    b, c, d = a2 / a3s, a1 / a3s, a0 / a3s
    shift = b / 3.0
    p = c - b * b / 3.0
    q = 2.0 * b**3 / 27.0 - b * c / 3.0 + d
    three_real = (4.0 * p**3 + 27.0 * q * q) <= 0
    p_neg = jnp.where(p < 0, p, -1.0)
    m = 2.0 * jnp.sqrt(-p_neg / 3.0)
    theta = jnp.arccos(jnp.clip(3.0 * q / (p_neg * m), -1.0, 1.0)) / 3.0
    tri = [
        jnp.where(p < 0, m * jnp.cos(theta - 2.0 * jnp.pi * k / 3.0), 0.0) - shift for k in range(3)
    ]
    r0, r1, r2 = poly._sort3_desc(*poly._newton_polish(b, c, d, tri, iterations=1))
    half_q = 0.5 * q
    rad = jnp.sqrt(jnp.maximum(half_q * half_q + p**3 / 27.0, 0.0))
    big = -poly._sign_nonneg(half_q) * jnp.cbrt(jnp.abs(half_q) + rad)
    small = jnp.where(big == 0, 0.0, -p / (3.0 * jnp.where(big == 0, 1.0, big)))
    (real,) = poly._newton_polish(b, c, d, [big + small - shift], iterations=1)
    pair_re = 0.5 * (-b - real)
    pair_prod = jnp.where(real != 0, -d / jnp.where(real != 0, real, 1.0), c + real * (b + real))
    pair_im = jnp.sqrt(jnp.maximum(pair_prod - pair_re * pair_re, 0.0))
    first = real >= pair_re
    re3 = (
        jnp.where(three_real, r0, jnp.where(first, real, pair_re)),
        jnp.where(three_real, r1, pair_re),
        jnp.where(three_real, r2, jnp.where(first, pair_re, real)),
    )
    im3 = (
        jnp.where(three_real, 0.0, jnp.where(first, 0.0, pair_im)),
        jnp.where(three_real, 0.0, jnp.where(first, pair_im, -pair_im)),
        jnp.where(three_real, 0.0, jnp.where(first, -pair_im, 0.0)),
    )
    q_re0, q_im0, q_re1, q_im1 = poly.quadratic_roots_unstacked(a2, a1, a0)
    lin = jnp.where(a1 == 0, jnp.nan, -a0 / jnp.where(a1 == 0, 1.0, a1))
    deg3 = a3 != 0
    deg2 = (~deg3) & (a2 != 0)
    nan = jnp.full_like(a3, jnp.nan)
    re = (
        jnp.where(deg3, re3[0], jnp.where(deg2, q_re0, lin)),
        jnp.where(deg3, re3[1], jnp.where(deg2, q_re1, nan)),
        jnp.where(deg3, re3[2], nan),
    )
    im = (
        jnp.where(deg3, im3[0], jnp.where(deg2, q_im0, 0.0)),
        jnp.where(deg3, im3[1], jnp.where(deg2, q_im1, nan)),
        jnp.where(deg3, im3[2], nan),
    )
    kind = tuple(
        jnp.where(
            jnp.isnan(r), jnp.int8(poly.ABSENT), jnp.where(deg3, poly._kind(i3), poly._kind(i))
        )
        for r, i, i3 in zip(re, im, im3, strict=True)
    )
    im = tuple(jnp.where(k == poly.ABSENT, jnp.nan, i) for i, k in zip(im, kind, strict=True))
    return re, im, kind


def kernel_before(cfg):
    """The grid kernel before issue 18 (one fence, after the roots; whole shards): same values to
    rounding (the three cosines: a few ulp), kept for the before/after ratio."""
    names = cfg.axis_names

    def one(values, fixed):
        p = with_values(fixed, names, values)
        re, im, kind = _cubic_before(*tube3.cubic_coefficient_terms(p))
        zero = jnp.zeros_like(re[0])
        eq = ((zero, *re), (zero, *im), (jnp.int8(poly.REAL), *kind))
        xs, ims, kinds = _fence_before(eq, fixed.h > 0)
        per = [tube3.branch_stability(x, i, k, p) for x, i, k in zip(xs, ims, kinds, strict=True)]
        return {
            "x_eq": tuple(jnp.where(k == 0, x, jnp.nan) for x, k in zip(xs, kinds, strict=True)),
            "x_eq_imag": ims,
            **{key: tuple(b[key] for b in per) for key in ("eig_re", "eig_im", "stable")},
        }

    return jax.vmap(one, in_axes=(0, None))


def groups(u0, xi):
    Z = H * H / F1
    V0 = u0 * T / H
    P = xi * T * T / (RHO * H * H * F1)
    Zt = 0.5 * V0 * V0 * BETA * Z
    M0 = MU0 * BETA * T * T / (RHO * F1)
    return Z, V0, P, Zt, M0


def cubic(u0, xi):
    Z, V0, P, Zt, M0 = groups(u0, xi)
    return np.stack(
        [
            Zt * (0.75 * BETA * Z + 2.5),
            6 * Zt + 0 * u0,
            1.5 * (P - V0 * V0 + Zt),
            P + Zt - M0 - 3 * V0 * V0,
        ],
        -1,
    )


def linearization(x, u0, xi):
    """(c2, c1, c0) of (3.50) at equilibrium x from (3.51)-(3.53), corrected (README errata)."""
    Z, V0, P, Zt, M0 = groups(u0, xi)
    bZ = BETA * Z
    A = ALPHA / (RHO * F1)
    c2 = A + 1 + bZ * x
    c1 = V0 * (2 + 2 * bZ * x - bZ * x * x - 1.5 * bZ * bZ * x**3)
    c0 = (
        6 * Zt * x * (1 + x) ** 2
        - 3 * V0 * V0 * (1 + x)
        + 3 * Zt * x * x * (1 + x)
        + P * (3 * x + 1)
        + Zt * (1 + x) ** 3
        - M0
    ) - 3 * V0 * V0 * bZ * x * (1 - 0.5 * bZ * x * x)
    return c2, c1, c0


def loop_point(u0, xi):
    out = []
    for r in [0.0, *np.roots(cubic(u0, xi))]:
        if abs(np.imag(r)) > 0:
            out.append(None)
            continue
        x = float(np.real(r))
        roots = np.roots(linearization(x, u0, xi))
        out.append((x, roots, bool(np.all(roots.real < 0))))
    return out


def vectorized_eigvals(u0, xi):
    c = cubic(u0, xi)
    comp = np.zeros((len(u0), 3, 3))
    comp[:, 0, :] = -c[:, 1:] / c[:, :1]
    comp[:, 1, 0] = comp[:, 2, 1] = 1.0
    roots = np.linalg.eigvals(comp)
    return _vector_stability(roots, u0, xi)


def vectorized_closed_form(u0, xi):
    a, b, c, d = cubic(u0, xi).T
    b, c, d = b / a, c / a, d / a
    p = c - b * b / 3
    q = 2 * b**3 / 27 - b * c / 3 + d
    disc = -(4 * p**3 + 27 * q * q)
    with np.errstate(invalid="ignore", divide="ignore"):
        m = 2 * np.sqrt(np.maximum(-p, 0) / 3)
        theta = np.arccos(np.clip(3 * q / (p * m), -1, 1)) / 3
        trig = m[:, None] * np.cos(theta[:, None] - 2 * np.pi * np.arange(3) / 3)
        s = np.sqrt(np.maximum(q * q / 4 + p**3 / 27, 0))
        big = -np.sign(q) * np.cbrt(np.abs(q) / 2 + s)
        small = np.where(big == 0, 0, -p / (3 * big))
    real = big + small
    pair = -real / 2 + 1j * np.sqrt(3) / 2 * np.abs(big - small)
    card = np.stack([real + 0j, pair, np.conj(pair)], -1)
    roots = np.where((disc >= 0)[:, None], trig + 0j, card) - (b / 3)[:, None]
    return _vector_stability(roots, u0, xi)


def _vector_stability(roots, u0, xi):
    roots = np.concatenate([np.zeros((len(u0), 1)), roots], axis=1)
    real = np.abs(roots.imag) < 1e-9 * (1 + np.abs(roots.real))
    x = np.where(real, roots.real, 0.0)
    c2, c1, c0 = linearization(x, u0[:, None], xi[:, None])
    sq = np.sqrt((c1 * c1 - 4 * c2 * c0).astype(complex))
    r1, r2 = (-c1 + sq) / (2 * c2), (-c1 - sq) / (2 * c2)
    stable = np.where(real, (r1.real < 0) & (r2.real < 0), False)
    return np.where(real, x, np.nan), r1, r2, stable


def _best(fn, repeat):
    best = float("inf")
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _spread(n, seconds):
    """Median rate and its range over repeats (the machine may be shared: the median, not the best)."""
    rates = np.sort(n / np.asarray(seconds))
    return float(np.median(rates)), f"median of {len(rates)}, range {rates[0]:.3g}-{rates[-1]:.3g}"


def run(quick: bool = False) -> dict:
    n_u, n_xi = (400, 250) if quick else (1000, 1000)
    text = (
        "name: bench\nmodel: tube3\ngrid:\n"
        f"  u0: {{start: 0.01, stop: 1.0, num: {n_u}}}\n"
        f"  xi: {{start: 0.01, stop: 15.0, num: {n_xi}}}\n"
        "compute: [equilibria, stability]\nchunk: 262144\n"
    )
    cfg = parse_config(text)
    n = cfg.size
    pts = grid_points([a.values for a in cfg.axes], 0, n)
    u0, xi = pts[:, 0], pts[:, 1]
    fixed = MODELS[cfg.model].fixed_params(cfg)
    chunk = min(cfg.chunk, n)
    rows, results = [], {}

    variants = [(ndev, "", kernels.make_grid_kernel(cfg)) for ndev in (1, 2)]
    variants.append((2, ", before issue 18", kernel_before(cfg)))
    timed = []
    for ndev, label, kernel in variants:
        devices = jax.local_devices()[:ndev]
        if len(devices) < ndev:
            continue
        mesh = runner.hdev.batch_mesh(devices)
        batch = -(-chunk // ndev) * ndev
        run_kernel, compile_s, shardings = runner._compile(
            kernel, mesh, (jnp.zeros((batch, 2)), fixed), {0}
        )
        method = f"hosejax kernel, {ndev} device{'s' if ndev > 1 else ''}{label}"

        def all_chunks(run_kernel=run_kernel, shardings=shardings, batch=batch):
            outs = []
            for start in range(0, n, chunk):
                block = runner._padded(pts[start : start + chunk], batch)
                outs.append(run_kernel(jax.device_put(block, shardings[0]), fixed))
            return [np.asarray(o["x_eq"]) for o in outs]

        outs = all_chunks()
        if not label:
            results[ndev] = np.concatenate(outs)[:n] if n % chunk == 0 else None
        timed.append((method, all_chunks, compile_s, []))
    for _ in range(3 if quick else 5):  # interleaved, so that load from elsewhere hits all alike
        for _method, fn, _c, seconds in timed:
            t0 = time.perf_counter()
            fn()
            seconds.append(time.perf_counter() - t0)
    for method, _fn, compile_s, seconds in timed:
        rate, spread = _spread(n, seconds)
        rows.append(
            {
                "method": method,
                "rate": rate,
                "seconds": n / rate,
                "compile_s": compile_s,
                "note": spread,
            }
        )

    sweep_rates, totals = [], []
    from hosejax import limits

    limits.no_hugepage_stalls()  # as `hosejax sweep` does first
    for _ in range(3):
        with tempfile.TemporaryDirectory() as tmp:
            cfg_out = parse_config(text + f"output: {Path(tmp) / 'b.h5'}\n")
            t0 = time.perf_counter()
            summary = runner.run_sweep(cfg_out)
            totals.append(time.perf_counter() - t0)
            sweep_rates.append(summary.points_per_s)
    sweep_rate, spread = _spread(1.0, 1.0 / np.asarray(sweep_rates))
    rows.append(
        {
            "method": "hosejax sweep to HDF5 (2 devices)",
            "rate": sweep_rate,
            "seconds": n / sweep_rate,
            "note": f"{spread}; whole run incl. compile: {np.median(totals):.1f} s",
        }
    )

    dt_closed, (x_closed, *_rest) = _best(lambda: vectorized_closed_form(u0, xi), 1)
    rows.append(
        {
            "method": "numpy vectorized, closed-form cubic",
            "rate": n / dt_closed,
            "seconds": dt_closed,
        }
    )
    dt_eig, (x_eig, *_rest) = _best(lambda: vectorized_eigvals(u0, xi), 1)
    rows.append(
        {"method": "numpy vectorized, batched eigvals", "rate": n / dt_eig, "seconds": dt_eig}
    )

    rng = np.random.default_rng(0)
    subset = rng.choice(n, size=2000 if quick else 20000, replace=False)
    t0 = time.perf_counter()
    loop_results = [loop_point(u0[i], xi[i]) for i in subset]
    dt_loop = time.perf_counter() - t0
    rows.append(
        {
            "method": "numpy per-point loop (thesis style)",
            "rate": len(subset) / dt_loop,
            "seconds": dt_loop,
            "note": f"timed on {len(subset):,} of the same points",
        }
    )

    # agreement on the subset: the loop, the vectorized numpy and hosejax give the same equilibria
    hx = jax.device_get(kernels.make_grid_kernel(cfg)(jnp.asarray(pts[subset]), fixed))["x_eq"]
    hx = np.stack(hx, axis=1)
    lx = np.array([[np.nan if r is None else r[0] for r in row] for row in loop_results])
    diff_loop = np.nanmax(np.abs(np.sort(hx, 1) - np.sort(lx, 1)))
    diff_vec = np.nanmax(np.abs(np.sort(hx, 1) - np.sort(x_eig[subset], 1)))

    loop_rate = len(subset) / dt_loop
    for row in rows:
        row["ratio"] = row["rate"] / loop_rate
    kernel = {r["method"]: r["rate"] for r in rows}
    best_numpy = max(n / dt_closed, n / dt_eig)
    one = kernel.get("hosejax kernel, 1 device")
    two = kernel.get("hosejax kernel, 2 devices")
    before = kernel.get("hosejax kernel, 2 devices, before issue 18")
    summary_lines = [
        f"{n:,} grid points; hosejax kernel vs the per-point loop: x{max(one, two or 0) / loop_rate:,.0f}; "
        f"vs the best vectorized numpy: x{max(one, two or 0) / best_numpy:,.1f}",
        f"2 devices vs 1: x{(two or one) / one:.2f}",
        f"equilibria agree: max |hosejax - loop| = {diff_loop:.1e}, |hosejax - numpy eigvals| = {diff_vec:.1e}",
        f"goals on 2 cores: kernel {max(one, two or 0):.3g} of {GOAL_KERNEL:.0e} points/s "
        f"({max(one, two or 0) / GOAL_KERNEL:.0%}), sweep to HDF5 {sweep_rate:.3g} of {GOAL_SWEEP:.0e} "
        f"({sweep_rate / GOAL_SWEEP:.0%})",
    ]
    if before and two:
        summary_lines.append(f"2-device kernel vs the same before issue 18: x{two / before:.2f}")
    return {
        "description": f"equilibria + stability of the 3-point tube on {n:,} (u0, xi) points",
        "unit": "points/s",
        "points": n,
        "rows": rows,
        "summary": summary_lines,
        "agreement": {"loop": float(diff_loop), "numpy_eigvals": float(diff_vec)},
    }
