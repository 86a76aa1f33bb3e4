"""`hosejax fit`: parameters that put a fold or a stability threshold where it is wanted, or that explain
measured equilibria, by gradients through the solvers (`hosejax.inverse.solve`) and optax.

The fit works on unconstrained variables u, one per free parameter φ: φ = lo + (hi − lo)·sigmoid(u)
with both bounds, lo + softplus(u) or hi − softplus(−u) with one, φ = u with none; so every iterate is
inside the bounds. The residual vector r(u) is

- targets: r_k = a_k(φ) − value_k, a_k the fold or threshold location along its axis;
- data:    r_i = (x*(φ; p_i) − x_i)/σ_i for every measured row i (σ_i = 1 without a `sigma` column),
  x*(φ; p_i) the model equilibrium assigned to row i;

and the loss is ½‖r‖². An optax optimizer (`adam`, ..., or `lbfgs`) minimizes it for `steps` steps; then
(`polish`, default on) Levenberg–Marquardt steps on r finish to machine precision.

Continuation: each event and each assigned equilibrium is followed from one iterate to the next by
Newton from its previous position, so a fit stays on the branch it started on. **Branch assignment**
(data fits): at the initial parameters every equilibrium of each row is computed (the closed-form roots
of (3.45) for the 3-point tube, the multi-start search for the m-point tube) and the row is assigned to
the one nearest to its measurement; the output lists the assignment and says whether, at the fitted
parameters, the followed equilibrium is still the nearest one.

Uncertainty (data fits): the Gauss–Newton covariance s²(JᵀJ)⁻¹ with J = ∂r/∂φ at the optimum, and
s² = ‖r‖²/(m − n) without a `sigma` column (else 1, the residuals being in units of σ); reported are
the standard errors (1σ) and the correlation matrix.
"""

from __future__ import annotations

import dataclasses
import logging
import time

import jax
import jax.numpy as jnp
import numpy as np
import optax

from hosejax.errors import UserError
from hosejax.inverse import solve as S
from hosejax.inverse.config import FitConfig
from hosejax.models import MODELS
from hosejax.progress import Progress

__all__ = ["FitError", "FitResult", "run_fit"]

LOGGER = logging.getLogger(__name__)

STATUSES = ("converged", "infeasible", "not_converged", "failed")


class FitError(UserError, ValueError):
    """The fit cannot start: no event where the config says, or an output that exists."""


@dataclasses.dataclass
class FitResult:
    status: str
    message: str
    fitted: dict[str, float]
    loss_history: list[float]
    steps: int
    targets: list[dict]
    data: dict | None
    uncertainty: dict | None
    correlation: list | None
    elapsed_s: float
    #: entries of `loss_history` from the optimizer; the Levenberg-Marquardt polish's follow
    optimizer_entries: int | None = None


# ---- bounds ---------------------------------------------------------------------------------------


def _to_physical(u, free):
    out = []
    for i, f in enumerate(free):
        ui = u[i]
        if f.lo is not None and f.hi is not None:
            out.append(f.lo + (f.hi - f.lo) * jax.nn.sigmoid(ui))
        elif f.lo is not None:
            out.append(f.lo + jax.nn.softplus(ui))
        elif f.hi is not None:
            out.append(f.hi - jax.nn.softplus(-ui))
        else:
            out.append(ui)
    return jnp.stack(out)


def _to_unconstrained(phi, free):
    out = []
    for v, f in zip(phi, free, strict=True):
        if f.lo is not None and f.hi is not None:
            t = (v - f.lo) / (f.hi - f.lo)
            out.append(np.log(t) - np.log1p(-t))
        elif f.lo is not None:
            out.append(np.log(np.expm1(v - f.lo)))
        elif f.hi is not None:
            out.append(-np.log(np.expm1(f.hi - v)))
        else:
            out.append(v)
    return np.asarray(out, np.float64)


def _at_bound(phi, f) -> float | None:
    for bound in (f.lo, f.hi):
        if bound is not None and abs(phi - bound) <= 1e-6 * max(1.0, abs(bound)):
            return bound
    return None


# ---- starting points --------------------------------------------------------------------------------


def _base_params(cfg: FitConfig):
    return MODELS[cfg.model].Params(**cfg.params)


def _with_free(p, cfg: FitConfig, phi):
    return S.at(p, **{f.name: phi[i] for i, f in enumerate(cfg.free)})


def _null_vector(phys, x, p):
    # jitted: eager jacfwd runs op by op (2-3 s for the m-point tube; measured)
    J = np.asarray(jax.jit(jax.jacfwd(lambda y, q: phys.steady(y, q)))(jnp.asarray(x), p))
    _, _, vt = np.linalg.svd(J)
    v = vt[-1]
    return v / v[np.argmax(np.abs(v))]


def _scan_events(cfg: FitConfig, p, target):
    lo, hi = target.search
    return MODELS[cfg.model].event_scan(p, target.axis, lo, hi, cfg)


def _start_target(cfg, phys, p, target):
    """The event nearest to the target at the initial parameters: the continuation's start."""
    events = [e for e in _scan_events(cfg, p, target) if e.bracket is None]
    if target.kind == "fold":
        events = [e for e in events if e.type == "fold"]
    else:
        zero = target.equilibrium == "zero"
        events = [e for e in events if e.type == "stability_change" and ((e.branch == 0) == zero)]
    if not events:
        lo, hi = target.search
        at = ", ".join(f"{f.name}={f.init:g}" for f in cfg.free)
        what = (
            "fold"
            if target.kind == "fold"
            else "stability change"
            + (" of x = 0" if target.equilibrium == "zero" else " of a nonzero equilibrium")
        )
        raise FitError(
            f"no {what} along {target.axis} in [{lo:g}, {hi:g}] at the initial parameters ({at}); "
            "widen the target's range or start from other init values"
        )
    e = min(events, key=lambda e: abs(e.value - target.value))
    x = np.atleast_1d(np.asarray(e.x, np.float64))
    if target.kind == "fold":
        q = S.at(p, **{target.axis: jnp.float64(e.value)})
        return {"x": x, "v": _null_vector(phys, x, q), "a": np.float64(e.value)}
    return {"x": x, "a": np.float64(e.value)}


def _all_equilibria(cfg: FitConfig, p) -> np.ndarray:
    """Every real equilibrium at p: (k, dof), NaN rows where a branch does not exist."""
    return MODELS[cfg.model].equilibria(p, cfg)


def _row_params(p, cfg: FitConfig, row):
    return S.at(p, **{c: row[j] for j, c in enumerate(cfg.data.columns)})


def _assign(cfg: FitConfig, p):
    """Each measured row's nearest model equilibrium at p: (positions (rows, d), branch index (rows,))."""
    data = cfg.data
    xs, branches = [], []
    with Progress(len(data.params), "rows", desc="fit: equilibria of the data rows") as bar:
        for row, meas in zip(data.params, data.positions, strict=True):
            q = MODELS[cfg.model].Params(
                **{**p.to_dict(), **dict(zip(data.columns, row, strict=True))}
            )
            eq = _all_equilibria(cfg, q)
            dist = np.where(np.isfinite(eq[:, 0]), np.linalg.norm(eq - meas, axis=1), np.inf)
            if not np.isfinite(dist).any():
                raise FitError(f"no equilibrium at the initial parameters for the data row {row}")
            k = int(np.argmin(dist))
            xs.append(eq[k])
            branches.append(k)
            bar.update(1)
    return np.asarray(xs), np.asarray(branches)


# ---- the residual vector ------------------------------------------------------------------------------


def _residual_fn(cfg: FitConfig, phys, base):
    """r(φ, warm) -> (r, new warm, every solve converged); φ physical."""
    targets = cfg.targets
    data = cfg.data

    def residual(phi, warm):
        p = _with_free(base, cfg, phi)
        rs, new, oks = [], [], []
        for t, w in zip(targets, warm["targets"], strict=True):
            if t.kind == "fold":
                a, x, v, ok = S.fold(phys, p, t.axis, w["x"], w["v"], w["a"])
                new.append({"x": x, "v": v / v[jnp.argmax(jnp.abs(v))], "a": a})
            else:
                a, x, _, ok = S.threshold(
                    phys, p, t.axis, w["x"], w["a"], trivial=t.equilibrium == "zero"
                )
                new.append({"x": x, "a": a})
            rs.append(jnp.atleast_1d(a - t.value))
            oks.append(ok)
        out_warm = {"targets": new}
        if data is not None:
            rows = jnp.asarray(data.params)
            meas = jnp.asarray(data.positions)
            sigma = jnp.ones(len(rows)) if data.sigma is None else jnp.asarray(data.sigma)

            def one(row, x0):
                return S.equilibrium(phys, _row_params(p, cfg, row), x0)

            xs, ok = jax.vmap(one)(rows, warm["data"])
            rs.append(((xs - meas) / sigma[:, None]).ravel())
            oks.append(jnp.all(ok))
            out_warm["data"] = xs
        return jnp.concatenate(rs), out_warm, jnp.all(jnp.stack(oks))

    return residual


def _optimizer(spec):
    lr = spec.learning_rate
    if spec.name == "lbfgs":
        return optax.lbfgs(learning_rate=None if lr == 1.0 else lr)
    return {
        "adam": optax.adam,
        "adamw": optax.adamw,
        "sgd": optax.sgd,
        "rmsprop": optax.rmsprop,
        "adabelief": optax.adabelief,
    }[spec.name](lr)


def _step_line(step, total, loss, phi, names) -> str:
    values = ", ".join(f"{n}={v:.8g}" for n, v in zip(names, np.asarray(phi), strict=True))
    return f"fit: step {step:,}/{total:,}, loss {loss:.3e}, {values}"


def run_fit(cfg: FitConfig, progress: bool = False, log=None) -> FitResult:
    """Run the fit the config describes (module docstring) and return what happened.

    Progress (optimizer steps, rate, ETA; each step's loss and values at DEBUG) goes to the
    ``hosejax`` logger (`hosejax.progress`). `progress` is kept for compatibility and no longer
    needed; `log` (a callable taking a message) receives the warnings instead of the logger."""
    log = log or LOGGER.warning
    t0 = time.perf_counter()
    phys = S.Physics.of(MODELS[cfg.model].residual(cfg))
    base = _base_params(cfg)
    free = cfg.free
    names = [f.name for f in free]
    phi0 = np.array([f.init for f in free])
    p0 = _with_free(base, cfg, jnp.asarray(phi0))
    p0 = MODELS[cfg.model].Params(**{k: float(v) for k, v in p0.to_dict().items()})
    warm = {"targets": [_start_target(cfg, phys, p0, t) for t in cfg.targets]}
    branches = None
    if cfg.data is not None:
        warm["data"], branches = _assign(cfg, p0)
    warm = jax.tree.map(jnp.asarray, warm)

    residual_phys = _residual_fn(cfg, phys, base)

    def residual_u(u, warm):
        return residual_phys(_to_physical(u, free), warm)

    def loss(u, warm):
        r, new, ok = residual_u(u, warm)
        return 0.5 * jnp.sum(r**2), (new, ok)

    value_and_grad = jax.jit(jax.value_and_grad(loss, has_aux=True))
    # jitted, so that L-BFGS's line search traces the loss once, not at every call in it
    loss_value = jax.jit(lambda u, warm: loss(u, warm)[0])
    opt = _optimizer(cfg.optimizer)

    @jax.jit
    def update(u, state, warm, value, grad):
        if cfg.optimizer.name == "lbfgs":
            updates, state = opt.update(
                grad, state, u, value=value, grad=grad, value_fn=lambda v: loss_value(v, warm)
            )
        else:
            updates, state = opt.update(grad, state, u)
        return optax.apply_updates(u, updates), state

    u = jnp.asarray(_to_unconstrained(phi0, free))
    state = opt.init(u)
    history: list[float] = []
    failed_at = None
    steps = cfg.optimizer.steps
    LOGGER.debug("fit: %s, at most %d steps, of %s", cfg.optimizer.name, steps, ", ".join(names))
    with Progress(steps, "steps", desc="fit") as bar:
        for step in range(steps + 1):
            (value, (new_warm, ok)), grad = value_and_grad(u, warm)
            if not bool(ok) or not np.isfinite(float(value)):
                failed_at = np.asarray(_to_physical(u, free))
                break
            history.append(float(value))
            best_u, warm = u, new_warm
            if LOGGER.isEnabledFor(logging.DEBUG):
                LOGGER.debug(_step_line(step, steps, float(value), _to_physical(u, free), names))
            if float(value) <= cfg.optimizer.tol or step == steps:
                break
            u, state = update(u, state, warm, value, grad)
            bar.update(1)
    u = best_u if history else u
    if not history:
        raise FitError("the model's solves failed at the initial parameters; start elsewhere")
    if failed_at is not None and not cfg.polish:
        log(
            "the optimizer stepped to "
            + ", ".join(f"{n}={v:.6g}" for n, v in zip(names, failed_at, strict=True))
            + " where an event or an equilibrium could not be followed; kept the last good point"
        )

    optimizer_entries = len(history)
    # Levenberg-Marquardt polish on r(u), accepting only steps that lower the loss
    if cfg.polish:
        LOGGER.debug("fit: polishing by Levenberg-Marquardt steps")
        u, warm, polished = _polish(residual_u, u, warm)
        history.extend(polished)
    r, warm, ok = jax.jit(residual_u)(u, warm)
    phi = np.asarray(_to_physical(u, free))
    fitted = {n: float(v) for n, v in zip(names, phi, strict=True)}
    r = np.asarray(r)

    targets_out, data_out, unc, corr = [], None, None, None
    for t, w in zip(cfg.targets, warm["targets"], strict=True):
        achieved = float(w["a"])
        targets_out.append(
            {
                "kind": t.kind,
                "axis": t.axis,
                "value": t.value,
                "achieved": achieved,
                "error": achieved - t.value,
                "x": [float(v) for v in np.asarray(w["x"])],
            }
        )
    if cfg.data is not None:
        xs = np.asarray(warm["data"])
        nearest_now = _assign(cfg, MODELS[cfg.model].Params(**{**base.to_dict(), **fitted}))[0]
        still = np.all(np.isclose(nearest_now, xs, rtol=1e-8, atol=1e-10), axis=1)
        m, n = r.size, len(free)
        J = np.asarray(
            jax.jit(jax.jacfwd(lambda ph, w: residual_phys(ph, w)[0]))(jnp.asarray(phi), warm)
        )
        s2 = float(r @ r) / max(m - n, 1) if cfg.data.sigma is None else 1.0
        try:
            cov = s2 * np.linalg.inv(J.T @ J)
            std = np.sqrt(np.diag(cov))
            unc = {nm: float(v) for nm, v in zip(names, std, strict=True)}
            corr = (cov / np.outer(std, std)).tolist()
        except np.linalg.LinAlgError:
            unc = {nm: float("inf") for nm in names}
        data_out = {
            "file": str(cfg.data.path),
            "rows": int(len(xs)),
            "columns": list(cfg.data.columns),
            "rms_residual": float(np.sqrt(np.mean(r**2))),
            "sigma": cfg.data.sigma is not None,  # residuals in units of the measurement error
            "branch": [int(b) for b in branches],
            "still_nearest": bool(still.all()),
            "fitted_positions": xs.tolist(),
        }

    status, message = _verdict(cfg, fitted, targets_out, data_out, bool(ok), history)
    return FitResult(
        status, message, fitted, history, len(history), targets_out, data_out, unc, corr,
        time.perf_counter() - t0, optimizer_entries,
    )  # fmt: skip


def _polish(residual_u, u, warm, iterations: int = 60):
    step_fn = jax.jit(residual_u)
    jac_fn = jax.jit(jax.jacfwd(lambda u, w: residual_u(u, w)[0]))
    r, warm, ok = step_fn(u, warm)
    cost = float(jnp.sum(r**2))
    lam = 1e-6
    history = []
    for _ in range(iterations):
        J = np.asarray(jac_fn(u, warm))
        rn = np.asarray(r)
        A = J.T @ J
        g = J.T @ rn
        if cost == 0.0 or np.max(np.abs(g)) <= 1e-300:
            break
        improved = False
        for _ in range(12):
            try:
                delta = -np.linalg.solve(A + lam * np.diag(np.diag(A) + 1e-300), g)
            except np.linalg.LinAlgError:
                lam *= 10
                continue
            u_try = u + delta
            r_try, warm_try, ok_try = step_fn(u_try, warm)
            c_try = float(jnp.sum(r_try**2))
            if bool(ok_try) and np.isfinite(c_try) and c_try < cost:
                small = np.max(np.abs(delta)) <= 1e-14 * (1 + float(jnp.max(jnp.abs(u))))
                u, r, warm, cost = u_try, r_try, warm_try, c_try
                lam = max(lam / 10, 1e-12)
                improved = True
                history.append(0.5 * cost)
                if small:
                    return u, warm, history
                break
            lam *= 10
        if not improved:
            break
    return u, warm, history


def _verdict(cfg, fitted, targets_out, data_out, ok, history):
    at_bounds = {f.name: b for f in cfg.free if (b := _at_bound(fitted[f.name], f)) is not None}
    values = ", ".join(f"{k}={v:.10g}" for k, v in fitted.items())
    if not ok:
        return "failed", f"a solve did not converge at the final parameters ({values})"
    if cfg.targets:
        missed = [
            t
            for t, spec in zip(targets_out, cfg.targets, strict=True)
            if abs(t["error"]) > spec.tol
        ]
        if not missed:
            worst = max(abs(t["error"]) for t in targets_out)
            return "converged", f"every target reached (largest error {worst:.1e}) at {values}"
        closest = "; ".join(
            f"{t['kind']} at {t['axis']} = {t['achieved']:.10g} instead of {t['value']:g}"
            for t in missed
        )
        if at_bounds:
            b = ", ".join(f"{k} at its bound {v:g}" for k, v in at_bounds.items())
            free = ", ".join(
                f"{f.name} in [{f.lo if f.lo is not None else '-inf'}, {f.hi if f.hi is not None else 'inf'}]"
                for f in cfg.free
            )
            return (
                "infeasible",
                f"no {free} reaches the target: the closest is a {closest}, with {b}; widen the "
                "bounds or free another parameter",
            )
        return (
            "not_converged",
            f"the target was not reached: a {closest} at {values} (a local minimum of the loss, or "
            "too few steps); try other init values, more steps, or lbfgs",
        )
    # data fit
    if len(history) >= 2 and not np.isfinite(history[-1]):
        return "failed", "the loss is not finite"
    note = (
        ""
        if data_out["still_nearest"]
        else (
            "; note: at the fitted parameters some rows are nearer another equilibrium than the one "
            "they were assigned (see data.branch)"
        )
    )
    at = f" ({', '.join(at_bounds)} at a bound)" if at_bounds else ""
    return "converged", f"fitted {values}{at}; rms residual {data_out['rms_residual']:.3e}{note}"
