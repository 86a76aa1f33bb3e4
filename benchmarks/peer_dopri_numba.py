r"""The peer of the trajectory benchmark: a compiled per-trajectory Dormand–Prince 5(4) in numba.

What a user who needs many solves of (3.38) and no JAX would write: one scalar solve per trajectory,
compiled with numba, `numba.prange` over the trajectories (as many threads as asked, 2 here). It does
the same arithmetic as hosejax's trajectory solve with `solver: Dopri5` (diffrax's `Dopri5` with its
default `PIDController`, which `hosejax.integrate.batched_rk` reproduces), so the two agree to rounding
step for step:

* the right-hand side of (3.38) in first-order form, $x'' = -F(x, x', 0)/(A + 1 + \beta Z x)$ with
  $V_1$ from (3.39) and $F_0/F_1$ from (3.14) (the same expressions as `tube3.equations.residual`);
* Dormand–Prince 5(4), FSAL, stages $k_i = \Delta t\,f(\cdot)$; error estimate
  $e = \sum_i (b_i - \hat b_i) k_i$ (NaN entries set to $\infty$);
* error norm: the RMS over the two components of $e/(\mathrm{atol} + \mathrm{rtol}\max(|y|, |y_1|))$
  ($y_1$ replaced by $y$ if it has a NaN), kept if $< 1$; next step
  $\Delta t\cdot\mathrm{clip}(0.9\,\varepsilon^{-1/5}, 1, 10)$ after a kept step,
  $\Delta t\cdot\mathrm{clip}(0.9\,\varepsilon^{-1/5}, 0.2, 0.9)$ after a rejected one; a step end
  within 100 ulp of $t_1$ goes to $t_1$ (half way after a rejection);
* the first step 0.01 (what `diffrax.diffeqsolve` takes with `dt0=None`: it wraps the term before
  its Hairer-rule step selection, which then falls back to 0.01);
* saved times by Dopri5's dense output (the 4th-order polynomial through both ends, the midpoint
  $y + \sum_i c^{mid}_i k_i$ and the end slopes) on the kept step that contains them;
* after every attempted step the stop rules of `hosejax.integrate.trajectories` on the current state,
  singular first: $(A + 1 + \beta Z x)/(A + 1) <$ `singular_tol` is SINGULAR; $|x| >$ `diverge` or
  $|x'| >$ `diverge_xdot` (or NaN) is DIVERGED, or SINGULAR if $x$ is finite within `diverge` and
  moving towards the singular point ($\beta Z x' < 0$); `max_steps` attempted steps is STEP_LIMIT.

Saved samples after a stop are NaN. (The settled branch of hosejax's output is not computed here.)
Call `compile_peer()` once (numba compiles on the first call and keeps the machine code in its on-disk
cache, `cache=True`), then `solve(...)`. As a command, the whole job a user would run:

    python benchmarks/peer_dopri_numba.py CONFIG.yaml --out RESULT.h5 [--threads 2]

reads a tube3 trajectories config (grid axes and x0/xdot0 as start/stop/num, the thesis parameters
(3.49) for the rest), solves every (grid point, initial condition) pair in hosejax's order (grid axes
outer, x0, then xdot0 inner) and writes x, xdot, status and t_end with h5py.
"""

from __future__ import annotations

import numba
import numpy as np

OK, DIVERGED, SINGULAR, STEP_LIMIT = 0, 1, 2, 3  # as hosejax.integrate.trajectories

# Dormand & Prince (1980), as in diffrax's Dopri5
A21 = 1 / 5
A31, A32 = 3 / 40, 9 / 40
A41, A42, A43 = 44 / 45, -56 / 15, 32 / 9
A51, A52, A53, A54 = 19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729
A61, A62, A63, A64, A65 = 9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656
B1, B3, B4, B5, B6 = 35 / 384, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84
E1 = 35 / 384 - 1951 / 21600
E3 = 500 / 1113 - 22642 / 50085
E4 = 125 / 192 - 451 / 720
E5 = -2187 / 6784 - -12231 / 42400
E6 = 11 / 84 - 649 / 6300
E7 = -1.0 / 60.0
CM1 = 6025192743 / 30085553152 / 2
CM3 = 51252292925 / 65400821598 / 2
CM4 = -2691868925 / 45128329728 / 2
CM5 = 187940372067 / 1594534317056 / 2
CM6 = -1776094331 / 19743644256 / 2
CM7 = 11237099 / 235043384 / 2


def groups(h, T, mu0, rho, F1, alpha, beta, xi, u0):
    """The dimensionless groups of (3.38): A, βZ, V0, P, M0 (`tube3.params`), as arrays."""
    A = alpha / (rho * F1)
    Z = h * h / F1
    V0 = u0 * T / h
    P = xi * T * T / (rho * h * h * F1)
    M0 = mu0 * beta * T * T / (rho * F1)
    return np.stack(np.broadcast_arrays(A, beta * Z, V0, P, M0), axis=-1).astype(np.float64)


@numba.njit(inline="always", cache=True)
def _xpp(x, v, A, bZ, V0, P, M0):
    ratio = 1.0 - 0.5 * bZ * x * x  # F0/F1 (3.14)
    v1 = V0 * ratio + bZ * x * v  # (3.39)
    rest = (
        (bZ + 0.5 * A + 0.5) * v * v
        - bZ * V0 * x * v
        + 2.0 * v1 * v
        + 1.5 * v1 * v1
        - 1.5 * V0 * V0 * ratio * (1.0 + x) ** 2
        + 1.5 * P * x * x
        + P * x
        + 0.5 * V0 * V0 * bZ * x * (1.0 + x) ** 3
        - M0 * x
    )
    return -rest / (A + 1.0 + bZ * x)  # (3.38) solved for x''


@numba.njit(inline="always", cache=True)
def _rms2(a, b):
    return np.sqrt(0.5 * (a * a + b * b))


@numba.njit(cache=True)
def _solve_one(
    x0,
    v0,
    g,
    ts,
    t0,
    t1,
    t1_floor,
    rtol,
    atol,
    max_steps,
    diverge,
    diverge_xdot,
    singular_tol,
    out_x,
    out_v,
):
    A, bZ, V0, P, M0 = g[0], g[1], g[2], g[3], g[4]
    S = ts.shape[0]
    x, v = x0, v0
    fx, fv = v, _xpp(x, v, A, bZ, V0, P, M0)
    tprev = t0
    tnext = min(t0 + 0.01, t1)  # diffrax's first step (see the module docstring)
    k = 0
    status = -1
    steps = 0
    while tprev < t1:
        if steps >= max_steps:
            status = STEP_LIMIT
            break
        dt = tnext - tprev
        k1x, k1v = dt * fx, dt * fv
        yx, yv = x + A21 * k1x, v + A21 * k1v
        k2x, k2v = dt * yv, dt * _xpp(yx, yv, A, bZ, V0, P, M0)
        yx, yv = x + A31 * k1x + A32 * k2x, v + A31 * k1v + A32 * k2v
        k3x, k3v = dt * yv, dt * _xpp(yx, yv, A, bZ, V0, P, M0)
        yx = x + A41 * k1x + A42 * k2x + A43 * k3x
        yv = v + A41 * k1v + A42 * k2v + A43 * k3v
        k4x, k4v = dt * yv, dt * _xpp(yx, yv, A, bZ, V0, P, M0)
        yx = x + A51 * k1x + A52 * k2x + A53 * k3x + A54 * k4x
        yv = v + A51 * k1v + A52 * k2v + A53 * k3v + A54 * k4v
        k5x, k5v = dt * yv, dt * _xpp(yx, yv, A, bZ, V0, P, M0)
        yx = x + A61 * k1x + A62 * k2x + A63 * k3x + A64 * k4x + A65 * k5x
        yv = v + A61 * k1v + A62 * k2v + A63 * k3v + A64 * k4v + A65 * k5v
        k6x, k6v = dt * yv, dt * _xpp(yx, yv, A, bZ, V0, P, M0)
        x1 = x + B1 * k1x + B3 * k3x + B4 * k4x + B5 * k5x + B6 * k6x
        v1 = v + B1 * k1v + B3 * k3v + B4 * k4v + B5 * k5v + B6 * k6v
        f1x, f1v = v1, _xpp(x1, v1, A, bZ, V0, P, M0)
        k7x, k7v = dt * f1x, dt * f1v
        ex = E1 * k1x + E3 * k3x + E4 * k4x + E5 * k5x + E6 * k6x + E7 * k7x
        ev = E1 * k1v + E3 * k3v + E4 * k4v + E5 * k5v + E6 * k6v + E7 * k7v
        if np.isnan(ex):
            ex = np.inf
        if np.isnan(ev):
            ev = np.inf
        cx, cv = x1, v1
        if np.isnan(x1) or np.isnan(v1):
            cx, cv = x, v
        err = _rms2(
            ex / (atol + max(abs(x), abs(cx)) * rtol), ev / (atol + max(abs(v), abs(cv)) * rtol)
        )
        keep = err < 1.0
        inv = 1.0 / err
        factor = 0.9 * inv ** (1.0 / 5.0)
        lo, hi = (1.0, 10.0) if keep else (0.2, 0.9)
        if not np.isnan(factor):
            factor = min(max(factor, lo), hi)
        if keep:
            # saved times in the kept step, by the dense output over [tprev, tnext]
            width = tnext - tprev
            while k < S and ts[k] <= tnext:
                th = 0.0 if width == 0 else (ts[k] - tprev) / width
                mx = x + CM1 * k1x + CM3 * k3x + CM4 * k4x + CM5 * k5x + CM6 * k6x + CM7 * k7x
                mv = v + CM1 * k1v + CM3 * k3v + CM4 * k4v + CM5 * k5v + CM6 * k6v + CM7 * k7v
                ax = 2 * (k7x - k1x) - 8 * (x1 + x) + 16 * mx
                bx = 5 * k1x - 3 * k7x + 18 * x + 14 * x1 - 32 * mx
                cxx = k7x - 4 * k1x - 11 * x - 5 * x1 + 16 * mx
                av = 2 * (k7v - k1v) - 8 * (v1 + v) + 16 * mv
                bv = 5 * k1v - 3 * k7v + 18 * v + 14 * v1 - 32 * mv
                cvv = k7v - 4 * k1v - 11 * v - 5 * v1 + 16 * mv
                out_x[k] = (((ax * th + bx) * th + cxx) * th + k1x) * th + x
                out_v[k] = (((av * th + bv) * th + cvv) * th + k1v) * th + v
                k += 1
            next0 = tnext
            x, v, fx, fv = x1, v1, f1x, f1v
        else:
            next0 = tprev
        next1 = next0 + dt * factor
        tprev = min(next0, t1)
        if next1 > t1_floor:
            tnext = t1 if keep else tprev + 0.5 * (t1 - tprev)
        else:
            tnext = next1
        steps += 1
        # stop rules on the current state, singular first
        if (A + 1.0 + bZ * x) / (A + 1.0) < singular_tol:
            status = SINGULAR
            break
        if not (abs(x) <= diverge and abs(v) <= diverge_xdot):
            into = abs(x) <= diverge and bZ * v / (A + 1.0) < 0
            status = SINGULAR if into else DIVERGED
            break
    if status == -1:
        status = OK
    return status, tprev, steps


@numba.njit(parallel=True, cache=True)
def _solve_all(
    x0,
    v0,
    g,
    ts,
    t0,
    t1,
    t1_floor,
    rtol,
    atol,
    max_steps,
    diverge,
    diverge_xdot,
    singular_tol,
    out_x,
    out_v,
    status,
    t_end,
    steps,
):
    for i in numba.prange(x0.shape[0]):
        s, te, n = _solve_one(
            x0[i],
            v0[i],
            g[i],
            ts,
            t0,
            t1,
            t1_floor,
            rtol,
            atol,
            max_steps,
            diverge,
            diverge_xdot,
            singular_tol,
            out_x[i],
            out_v[i],
        )
        status[i] = s
        t_end[i] = te
        steps[i] = n


def _ulp_floor(t1: float, n: int = 100) -> float:
    t = np.float64(t1)
    for _ in range(n):
        t = np.nextafter(t, -np.inf)
    return float(t)


def solve(
    x0,
    v0,
    g,
    ts,
    *,
    t0=0.0,
    t1=5.0,
    rtol=1e-6,
    atol=1e-6,
    max_steps=16384,
    diverge=1e3,
    diverge_xdot=1e4,
    singular_tol=1e-3,
    threads=2,
) -> dict:
    """Solve every trajectory i from (x0[i], v0[i]) with groups g[i] (`groups`) and save at `ts`.

    Returns x, xdot (N, len(ts)) (NaN after a stop), status (int8), t_end and steps (attempted)."""
    n, s = len(x0), len(ts)
    out_x = np.full((n, s), np.nan)
    out_v = np.full((n, s), np.nan)
    status = np.zeros(n, np.int8)
    t_end = np.zeros(n)
    steps = np.zeros(n, np.int64)
    numba.set_num_threads(threads)
    _solve_all(
        np.ascontiguousarray(x0, np.float64),
        np.ascontiguousarray(v0, np.float64),
        np.ascontiguousarray(g, np.float64),
        np.ascontiguousarray(ts, np.float64),
        float(t0),
        float(t1),
        _ulp_floor(t1),
        float(rtol),
        float(atol),
        int(max_steps),
        float(diverge),
        float(diverge_xdot),
        float(singular_tol),
        out_x,
        out_v,
        status,
        t_end,
        steps,
    )
    return {"x": out_x, "xdot": out_v, "status": status, "t_end": t_end, "steps": steps}


def compile_peer(threads: int = 2) -> None:
    """Compile the solver (numba compiles on the first call with these argument types)."""
    g = groups(0.1, 1.0, 1.0, 11.0, 2.0, 1.0, 3.0, 1.0, 0.5)[None]
    solve(np.zeros(1), np.ones(1), g, np.linspace(0.0, 1.0, 3), t1=1.0, threads=threads)


def _axis(spec) -> np.ndarray:
    if "values" in spec:
        return np.asarray(spec["values"], np.float64)
    return np.linspace(spec["start"], spec["stop"], int(spec["num"]))


def ensemble(config: dict):
    """(x0, xdot0, groups, ts, settings) of every trajectory of a tube3 trajectories config."""
    params = {
        "h": 0.1,
        "T": 1.0,
        "mu0": 1.0,
        "rho": 11.0,
        "F1": 2.0,
        "alpha": 1.0,
        "beta": 3.0,
        "xi": 1.0,
        "u0": 0.5,
    }  # the thesis's (3.49), u0 = 0.5 (3.40)
    params.update(config.get("params", {}))
    names = list(config["grid"])
    axes = [_axis(config["grid"][k]) for k in names]
    tr = config["trajectories"]
    x0s, v0s = _axis(tr["x0"]), _axis(tr["xdot0"])
    mesh = np.meshgrid(*axes, x0s, v0s, indexing="ij")
    cols = {k: m.ravel() for k, m in zip(names, mesh, strict=False)}
    x0, v0 = mesh[-2].ravel(), mesh[-1].ravel()
    full = {k: cols.get(k, np.full(x0.shape, float(v))) for k, v in params.items()}
    g = groups(*(full[k] for k in ("h", "T", "mu0", "rho", "F1", "alpha", "beta", "xi", "u0")))
    t0, t1 = float(tr.get("t0", 0.0)), float(tr["t1"])
    ts = np.linspace(t0, t1, int(tr.get("saveat", {}).get("num", 201)))
    settings = {
        "t0": t0,
        "t1": t1,
        "rtol": float(tr.get("rtol", 1e-8)),
        "atol": float(tr.get("atol", 1e-8)),
        "max_steps": int(tr.get("max_steps", 16384)),
        "diverge": float(tr.get("diverge", 1e3)),
        "diverge_xdot": float(tr.get("diverge_xdot", 1e4)),
        "singular_tol": float(tr.get("singular_tol", 1e-3)),
    }
    return x0, v0, g, ts, settings


def main(argv=None) -> int:
    import argparse
    import time

    import h5py
    import yaml

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config")
    parser.add_argument("--out", required=True)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args(argv)
    with open(args.config) as fh:
        config = yaml.safe_load(fh)
    x0, v0, g, ts, settings = ensemble(config)
    t = time.perf_counter()
    out = solve(x0, v0, g, ts, threads=args.threads, **settings)
    solve_s = time.perf_counter() - t
    with h5py.File(args.out, "w") as f:
        f["time"] = ts
        for k in ("x", "xdot", "status", "t_end"):
            f[k] = out[k]
        f.attrs["solve_s"] = solve_s
    print(f"{len(x0):,} trajectories in {solve_s:.2f} s ({len(x0) / solve_s:,.0f} solves/s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
