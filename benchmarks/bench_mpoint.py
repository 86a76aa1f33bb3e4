"""Equilibria + linear stability of the m-point tube (n = 16 segments, 15 dofs) on 10^4 parameter points.

The workload: a 100 x 100 (u0, xi) grid, u0 in [0.05, 1.0], xi in [0.5, 5.0], the other parameters
`Tube3Params()` defaults, `MPoint(16, "uniform")`. At every point: every real equilibrium in the search
box by multi-start Newton (x = 0 first, then `Search.start_points(15)`, the same Halton starts at every
point), and at each distinct one the eigenvalues of the Jacobian of the first-order system
y = [x, x'] at x' = 0. Compared on the same points with the same starts in one run:
- hosejax: `mpoint.analyze_batch` (the starts of all the points of a chunk through one Newton queue, a
  converged start stops) under one `jax.jit`, in chunks, results fetched to numpy: in one process on one
  device, and in 2 processes (one per core, each with one CPU device and half of the points; several
  CPU devices in one process deadlock XLA:CPU's LAPACK calls, see `hosejax.models.mpoint.model`); and,
  on the first chunks only, `mpoint.analyze` vmapped over the points (every start runs all
  `max_iterations`), the path before the queue, checked against `analyze_batch` there;
- what a user would write without hosejax: for each point and each start `scipy.optimize.root`
  (method "hybr", xtol 1e-13 so that it reaches ftol) on the single-point `mpoint.steady_residual`
  and its `jax.jacfwd`, each jitted once (parameters passed as arguments, so nothing recompiles) and
  called from Python with numpy conversion; converged roots kept and de-duplicated with the same box, `ftol` and relative `xtol` as
  `hosejax.numerics.roots.find_roots`; then `numpy.linalg.eigvals` of the jitted Jacobian of
  `mpoint.vector_field` at each distinct root. The loop is timed on a random subset of the same points
  and checked against hosejax there (roots matched within 1e-6, eigenvalues compared on the matches).
A breakdown of the hosejax cost goes into the summary: the pieces of one damped Newton iteration
(Jacobian, solve, line search), the mean number of iterations a start takes in the queue, and the
stability of one root (Jacobian of the first-order field, eigvals), measured on their own.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import time

import jax
import jax.numpy as jnp
import numpy as np
from scipy.optimize import root

from hosejax.models.mpoint import equations as mpoint
from hosejax.models.tube3.params import Tube3Params
from hosejax.numerics.roots import Search, newton_queue

N_SEGMENTS = 16
MATCH_TOL = 1e-6
#: hybr stops on the relative change of x; at its default 1.49e-8 most runs end with |R| ~ 1e-8..1e-3,
#: far above `Search.ftol` = 1e-10 (the residual is stiff), so a user asking for ftol tightens it
XTOL_HYBR = 1e-13


def _points(n_u: int, n_xi: int) -> Tube3Params:
    """The (u0, xi) grid as one Tube3Params whose every field has shape (n_u * n_xi,)."""
    u0, xi = np.meshgrid(np.linspace(0.05, 1.0, n_u), np.linspace(0.5, 5.0, n_xi), indexing="ij")
    return dataclasses.replace(Tube3Params(), u0=u0.ravel(), xi=xi.ravel()).broadcast()


def _take(points: Tube3Params, index) -> Tube3Params:
    return jax.tree.map(lambda a: a[index], points)


def _time_per_start(fn, args, n: int, repeat: int = 3) -> float:
    """Best wall time of the jitted fn(*args), in microseconds per start (n starts per call)."""
    fn = jax.jit(fn)
    jax.block_until_ready(fn(*args))
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t0)
    return best / n * 1e6


def _breakdown(model: mpoint.MPoint, n: int) -> tuple[dict, dict]:
    """us per start of the pieces of one damped Newton iteration (`roots.newton_step`), and us per root
    of the stability part of `analyze`, each vmapped over n inputs."""
    d = model.dof
    p = Tube3Params()
    x = jnp.asarray(np.random.default_rng(2).uniform(-1.0, 1.0, (n, d)))
    fn = lambda z: mpoint.steady_residual(model, z, p)  # noqa: E731
    jac = jax.vmap(jax.jacfwd(fn))(x)
    factors = 0.5 ** jnp.arange(9.0)
    newton = {
        "residual": _time_per_start(jax.vmap(fn), (x,), n),
        "jacobian (coloured, 3 JVPs)": _time_per_start(
            jax.vmap(lambda z: mpoint.steady_jacobian(model, z, p)), (x,), n
        ),
        "solve": _time_per_start(jax.vmap(jnp.linalg.solve), (jac, x), n),
        "line search (9 residuals)": _time_per_start(
            jax.vmap(lambda z: jax.vmap(fn)(z[None] * factors[:, None])), (x,), n
        ),
    }
    reference = {"jacobian (jacfwd, 15 JVPs)": _time_per_start(jax.vmap(jax.jacfwd(fn)), (x,), n)}
    linearization = jax.vmap(lambda z: mpoint.linearization(model, z, p))  # what analyze uses
    stability = {
        "linearization": _time_per_start(linearization, (x,), n, repeat=2),
        f"eigvals {2 * d}x{2 * d}": _time_per_start(
            jax.vmap(jnp.linalg.eigvals), (linearization(x),), n, repeat=2
        ),
    }
    return newton, reference, stability


def _kernel(model, starts, search):
    return jax.jit(lambda q: mpoint.analyze_batch(model, q, jnp.asarray(starts), search))


def _run_chunks(compiled, points, index, chunk) -> list[dict]:
    return [
        jax.tree.map(np.asarray, compiled(_take(points, index[a : a + chunk])))
        for a in range(0, len(index), chunk)
    ]


def _worker(conn, u0, xi, chunk, n_starts):
    """One of the processes of the 2-process row: compile, say so, wait for go, run its points."""
    model = mpoint.MPoint(N_SEGMENTS, "uniform")
    search = Search(starts=n_starts, max_roots=n_starts + 1)
    points = dataclasses.replace(Tube3Params(), u0=u0, xi=xi).broadcast()
    compiled = _kernel(model, search.start_points(model.dof), search)
    index = np.arange(len(u0))
    jax.block_until_ready(compiled(_take(points, index[:chunk])))  # compile + warm-up
    conn.send("ready")
    conn.recv()
    outs = _run_chunks(compiled, points, index, chunk)
    conn.send({k: np.concatenate([o[k] for o in outs]) for k in outs[0]})
    conn.close()


def _two_processes(points, n, chunk, n_starts) -> tuple[dict, float]:
    """The points split in two halves, one per process (spawned, one CPU device each): (out, wall s)."""
    ctx = multiprocessing.get_context("spawn")
    halves = np.array_split(np.arange(n), 2)
    saved = os.environ.get("HOSEJAX_CPU_DEVICES")
    os.environ["HOSEJAX_CPU_DEVICES"] = "1"
    try:
        procs, pipes = [], []
        for half in halves:
            mine, theirs = ctx.Pipe()
            u0, xi = np.asarray(points.u0)[half], np.asarray(points.xi)[half]
            proc = ctx.Process(target=_worker, args=(theirs, u0, xi, chunk, n_starts))
            proc.start()
            procs.append(proc)
            pipes.append(mine)
    finally:
        if saved is None:
            os.environ.pop("HOSEJAX_CPU_DEVICES", None)
        else:
            os.environ["HOSEJAX_CPU_DEVICES"] = saved
    for pipe in pipes:
        assert pipe.recv() == "ready"
    t0 = time.perf_counter()
    for pipe in pipes:
        pipe.send("go")
    outs = [pipe.recv() for pipe in pipes]
    dt = time.perf_counter() - t0
    for proc in procs:
        proc.join()
    return {k: np.concatenate([o[k] for o in outs]) for k in outs[0]}, dt


def _iterations(model, points, starts, search) -> float:
    """Mean Newton steps per start in `analyze_batch`'s queue on the given points."""
    d = model.dof
    x0 = np.concatenate([np.zeros((1, d)), starts])
    P, S = len(points.u0), len(x0)

    def steps(q):
        return newton_queue(
            lambda x, p: mpoint.steady_residual(model, x, p),
            q,
            jnp.asarray(np.tile(x0, (P, 1))),
            jnp.repeat(jnp.arange(P), S),
            search.max_iterations,
            search.ftol,
            jacobian=lambda x, p: mpoint.steady_jacobian(model, x, p),
        )[2]

    return float(np.mean(jax.jit(steps)(points)))


def _compare(old: dict, new: dict) -> dict:
    """vmap(analyze) against analyze_batch, point by point: equilibrium counts and matched roots."""
    more = int(np.sum(new["count"] > old["count"]))
    fewer = int(np.sum(new["count"] < old["count"]))
    matched = n_old = stable_same = 0
    max_dx = max_eig = 0.0
    for i in range(len(old["count"])):
        have_o = np.isfinite(old["x"][i][:, 0])
        have_n = np.isfinite(new["x"][i][:, 0])
        xn = new["x"][i][have_n]
        evn = (new["eig_re"][i] + 1j * new["eig_im"][i])[have_n]
        for j in np.nonzero(have_o)[0]:
            n_old += 1
            if not len(xn):
                continue
            dist = np.max(np.abs(xn - old["x"][i][j]), axis=1)
            k = int(np.argmin(dist))
            if dist[k] > MATCH_TOL:
                continue
            matched += 1
            max_dx = max(max_dx, float(dist[k]))
            evo = old["eig_re"][i][j] + 1j * old["eig_im"][i][j]
            gap = np.max(np.min(np.abs(evo[:, None] - evn[k][None, :]), axis=1))
            max_eig = max(max_eig, float(gap / max(1.0, np.max(np.abs(evo)))))
            stable_same += int(old["stable"][i][j] == new["stable"][i][have_n][k])
    return {
        "points": len(old["count"]),
        "same_count": int(np.sum(new["count"] == old["count"])),
        "more": more,
        "fewer": fewer,
        "mean_old": float(np.mean(old["count"])),
        "mean_new": float(np.mean(new["count"])),
        "old_roots": n_old,
        "matched": matched,
        "max_dx": max_dx,
        "max_eig": max_eig,
        "stable_same": stable_same,
    }


def _baseline_point(p, starts, search, fun, jac, field_jac, d):
    """scipy hybr from every start, find_roots' filters and de-duplication, eigvals at each root."""
    ok, roots, eigs = [], [], []
    nfev = njev = 0
    for x0 in starts:
        sol = root(fun, x0, jac=jac, method="hybr", args=(p,), options={"xtol": XTOL_HYBR})
        nfev += sol.nfev
        njev += getattr(sol, "njev", 0)
        x = sol.x
        if not (
            np.all(np.isfinite(x))
            and np.max(np.abs(x)) <= search.box * (1 + 1e-9)
            and np.max(np.abs(sol.fun)) <= search.ftol
        ):
            continue
        scale = max(1.0, float(np.max(np.abs(x))))
        duplicate = any(np.max(np.abs(x - y)) / scale <= search.xtol for y in ok)
        ok.append(x)
        if duplicate:
            continue
        roots.append(x)
        y0 = np.concatenate([x, np.zeros(d)])
        eigs.append(np.linalg.eigvals(np.asarray(field_jac(y0, p))))
    return roots, eigs, nfev, njev


def run(quick: bool = False) -> dict:
    n_u, n_xi, chunk, n_sub = (20, 10, 100, 5) if quick else (100, 100, 500, 20)
    model = mpoint.MPoint(N_SEGMENTS, "uniform")
    d = model.dof
    n_starts = 16
    search = Search(starts=n_starts, max_roots=n_starts + 1)  # + x = 0: nothing is ever truncated
    starts = search.start_points(d)
    points = _points(n_u, n_xi)
    n = n_u * n_xi

    # ---- hosejax: analyze_batch under one jit, in chunks, on one device ---------------------------
    kernel = _kernel(model, starts, search)
    index = np.arange(n)
    first = _take(points, index[:chunk])
    t0 = time.perf_counter()
    compiled = kernel.lower(first).compile()
    compile_s = time.perf_counter() - t0
    jax.block_until_ready(compiled(first))  # warm-up

    t0 = time.perf_counter()
    outs = _run_chunks(compiled, points, index, chunk)
    dt = time.perf_counter() - t0
    out = {k: np.concatenate([o[k] for o in outs]) for k in outs[0]}
    hosejax_rate = n / dt
    rows = [
        {
            "method": "hosejax mpoint.analyze_batch, 1 process",
            "rate": hosejax_rate,
            "seconds": dt,
            "compile_s": compile_s,
            "note": f"{n:,} points in chunks of {chunk}",
        }
    ]
    out2, dt2 = _two_processes(points, n, chunk, n_starts)
    rows.append(
        {
            "method": "hosejax mpoint.analyze_batch, 2 processes",
            "rate": n / dt2,
            "seconds": dt2,
            "note": "one CPU device each, half of the points each (compile not timed)",
        }
    )
    same2 = all(np.array_equal(out[k], out2[k], equal_nan=True) for k in out)

    # ---- before the queue: vmap(analyze) (all max_iterations for every start), on the first chunks --
    n_old = min(n, 2 * chunk)
    old_kernel = jax.jit(
        jax.vmap(lambda q: mpoint.analyze(model, q, jnp.asarray(starts), search), in_axes=(0,))
    )
    old_compiled = old_kernel.lower(first).compile()
    jax.block_until_ready(old_compiled(first))
    t0 = time.perf_counter()
    old_outs = _run_chunks(old_compiled, points, index[:n_old], chunk)
    dt_old = time.perf_counter() - t0
    old = {k: np.concatenate([o[k] for o in old_outs]) for k in old_outs[0]}
    rows.append(
        {
            "method": "hosejax vmap(mpoint.analyze), 1 process",
            "rate": n_old / dt_old,
            "seconds": dt_old,
            "note": f"the first {n_old:,} points (every start runs all max_iterations)",
        }
    )
    vs_old = _compare(old, {k: v[:n_old] for k, v in out.items()})

    # ---- baseline: per point, per start scipy hybr on jitted single-point functions -------------
    residual = jax.jit(lambda x, p: mpoint.steady_residual(model, x, p))
    residual_jac = jax.jit(jax.jacfwd(lambda x, p: mpoint.steady_residual(model, x, p)))
    field_jac = jax.jit(jax.jacfwd(lambda y, p: mpoint.vector_field(model, 0.0, y, p)))

    def fun(x, p):
        return np.asarray(residual(x, p))

    def jac(x, p):
        return np.asarray(residual_jac(x, p))

    all_starts = np.concatenate([np.zeros((1, d)), starts])  # analyze puts x = 0 first, too
    rng = np.random.default_rng(0)
    subset = rng.choice(n, size=n_sub, replace=False)
    values = [(float(points.u0[i]), float(points.xi[i])) for i in subset]
    warm = Tube3Params(u0=values[0][0], xi=values[0][1])  # compile the three functions once
    fun(all_starts[0], warm), jac(all_starts[0], warm), field_jac(np.zeros(2 * d), warm)

    t0 = time.perf_counter()
    base = []
    for u0, xi in values:
        p = Tube3Params(u0=u0, xi=xi)
        base.append(_baseline_point(p, all_starts, search, fun, jac, field_jac, d))
    dt_base = time.perf_counter() - t0
    base_rate = n_sub / dt_base
    nfev = sum(b[2] for b in base)
    njev = sum(b[3] for b in base)
    rows.append(
        {
            "method": "scipy root(hybr) per point x start, jitted f + jac",
            "rate": base_rate,
            "seconds": dt_base,
            "note": f"timed on {n_sub} of the same points",
        }
    )
    for row in rows:
        row["ratio"] = row["rate"] / base_rate

    # ---- agreement on the subset -----------------------------------------------------------------
    n_base = n_matched = n_hj = n_hj_found = 0
    stable_agree = 0
    eig_diff = 0.0
    for i, (roots, eigs, _, _) in zip(subset, base, strict=True):
        hx = out["x"][i]
        have = np.isfinite(hx[:, 0])
        hx = hx[have]
        hev = (out["eig_re"][i] + 1j * out["eig_im"][i])[have]
        n_hj += len(hx)
        if roots:
            n_hj_found += int(
                sum(np.min(np.max(np.abs(np.asarray(roots) - x), axis=1)) <= MATCH_TOL for x in hx)
            )
        for x, ev in zip(roots, eigs, strict=True):
            n_base += 1
            if not len(hx):
                continue
            dist = np.max(np.abs(hx - x), axis=1)
            j = int(np.argmin(dist))
            if dist[j] > MATCH_TOL:
                continue
            n_matched += 1
            # every baseline eigenvalue against its nearest hosejax one (robust to ordering ties)
            gap = np.max(np.min(np.abs(ev[:, None] - hev[j][None, :]), axis=1))
            eig_diff = max(eig_diff, float(gap / max(1.0, np.max(np.abs(ev)))))
            stable_agree += int(bool(np.all(ev.real < 0)) == bool(out["stable"][i][j] == 1))
    match_frac = n_matched / max(n_base, 1)
    # hosejax's eigenvalues at every hosejax root of the subset vs numpy.linalg.eigvals of the jitted
    # Jacobian there (the same roots, so this compares the stability part on all of them)
    eig_all = 0.0
    for i in subset:
        have = np.isfinite(out["x"][i][:, 0])
        hev = (out["eig_re"][i] + 1j * out["eig_im"][i])[have]
        p = Tube3Params(u0=float(points.u0[i]), xi=float(points.xi[i]))
        for x, h in zip(out["x"][i][have], hev, strict=True):
            ev = np.linalg.eigvals(np.asarray(field_jac(np.concatenate([x, np.zeros(d)]), p)))
            gap = np.max(np.min(np.abs(ev[:, None] - h[None, :]), axis=1))
            eig_all = max(eig_all, float(gap / max(1.0, np.max(np.abs(ev)))))
    reverse_frac = n_hj_found / max(n_hj, 1)

    # ---- where the hosejax time goes --------------------------------------------------------------
    n_runs = n * (n_starts + 1)
    iterations = _iterations(model, first, starts, search)  # mean steps per start in the queue
    per_iter = dt / (n_runs * iterations) * 1e6
    pieces, reference, stab = _breakdown(model, min(chunk, 100) * (n_starts + 1))
    breakdown = ", ".join(f"{k} {v:.2f}" for k, v in {**pieces, **reference}.items())
    newton_ms = sum(pieces.values()) * n_runs / n * iterations / 1e3  # per point
    stab_ms = sum(stab.values()) * search.max_roots / 1e3  # analyze does every max_roots slot
    base_calls = (nfev + njev) / (n_sub * len(all_starts))
    best = max((r for r in rows if "hosejax" in r["method"]), key=lambda r: r["rate"])
    ratio = best["rate"] / base_rate
    verdict = (
        f"meets the issue's goal of x50: x{ratio:,.1f}"
        if ratio >= 50
        else f"BELOW the issue's goal of x50: x{ratio:,.1f}"
    )
    summary = [
        f"{n:,} points, {n_starts} Halton starts + x = 0 each (S = {n_starts}, max_roots = "
        f"{search.max_roots}, max_iterations = {search.max_iterations}, box = {search.box}); "
        f"hosejax ({best['method']}) vs the scipy loop: {verdict}",
        f"hosejax: compile {compile_s:.1f} s (one chunk of {chunk}, not in the rate), run {dt:.1f} s; "
        f"mean {out['count'].mean():.1f} distinct equilibria and {out['converged'].mean():.1f} "
        f"converged starts of {n_starts + 1} per point; 2 processes give the same arrays: {same2}",
        f"analyze_batch vs vmap(analyze) (every start all {search.max_iterations} iterations) on the "
        f"first {n_old:,} points: x{rows[0]['rate'] / rows[2]['rate']:.2f} the rate (1 process each); "
        f"{vs_old['same_count']:,} points with the same number of equilibria, {vs_old['more']} with "
        f"more, {vs_old['fewer']} with fewer (mean {vs_old['mean_old']:.3f} -> {vs_old['mean_new']:.3f}); "
        f"{vs_old['matched']}/{vs_old['old_roots']} of the roots found again within {MATCH_TOL:g} "
        f"(max difference {vs_old['max_dx']:.1e}, eigenvalues {vs_old['max_eig']:.1e} relative, "
        f"stability the same on {vs_old['stable_same']}/{vs_old['matched']}); the rest: starts that "
        "never converge, whose paths depend on rounding (so do the old path's: chunk sizes move them)",
        f"agreement on the {n_sub} subset points: {n_matched}/{n_base} = {match_frac:.1%} of the "
        f"scipy roots found by hosejax (within {MATCH_TOL:g}), {n_hj_found}/{n_hj} = "
        f"{reverse_frac:.1%} of the hosejax roots found by scipy; on the matches max eigenvalue "
        f"difference {eig_diff:.1e} (relative to max(1, |lambda|)), stability agrees on "
        f"{stable_agree}/{n_matched}",
        f"roots per subset point: scipy {n_base / n_sub:.1f}, hosejax {n_hj / n_sub:.1f} distinct "
        "(every one passes |R| <= ftol; the 15-dof tube has very many equilibria and hybr and damped "
        "Newton fall into different basins from the same start, hence the low overlap); numpy "
        f"eigvals at all {n_hj} hosejax roots vs hosejax's: max difference {eig_all:.1e} (relative)",
        f"hosejax cost: a start takes {iterations:.1f} Newton iterations on average in the queue (of "
        f"at most {search.max_iterations}); the whole 1-process run is {per_iter:.2f} us per start per "
        f"iteration, stability included; pieces of one iteration measured alone, us per start: "
        f"{breakdown}",
        f"stability, us per root: {', '.join(f'{k} {v:.1f}' for k, v in stab.items())}; per point "
        f"(pieces measured alone): Newton ~{newton_ms:.1f} ms, stability of the {search.max_roots} "
        f"root slots ~{stab_ms:.1f} ms (alone it would cap hosejax at ~{1e3 / stab_ms:,.0f} points/s "
        f"= x{1e3 / stab_ms / base_rate:,.0f} the scipy loop), measured total {dt / n * 1e3:.1f} ms; "
        "the 15 x 15 shortcut (eigenvalues +-sqrt(eig(A)) of [[0, I], [A, B]]) needs B = -M^-1 C = 0, "
        "which holds only without flow (u0 = 0, tests/test_mpoint.py): not on this grid",
        f"scipy loop: {base_calls:.0f} jitted calls (f + jac) per start, ~{dt_base / max(nfev + njev, 1) * 1e6:.0f} "
        "us each incl. Python, dispatch and numpy conversion (the compiled work per call is ~0.2-4 us)",
    ]
    return {
        "description": f"equilibria + stability of the {N_SEGMENTS}-point tube ({d} dofs) on {n:,} "
        "(u0, xi) points",
        "unit": "points/s",
        "points": n,
        "rows": rows,
        "summary": summary,
        "agreement": {
            "scipy_roots_matched": match_frac,
            "hosejax_roots_matched": reverse_frac,
            "max_eig_diff": eig_diff,
            "max_eig_diff_all_hosejax_roots": eig_all,
            "roots_per_point": {"scipy": n_base / n_sub, "hosejax": n_hj / n_sub},
            "stability_agree": stable_agree / max(n_matched, 1),
        },
        "newton_breakdown_us": {"per_iteration": per_iter, **pieces, **reference},
        "iterations_per_start": iterations,
        "vs_vmap_analyze": vs_old,
        "stability_breakdown_us_per_root": stab,
    }
