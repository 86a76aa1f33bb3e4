"""`model: duffing`: the forced Duffing oscillator, through the same interface and file layout as the
3-point tube (`x_eq`, `x_eq_imag`, `eig_re`, `eig_im`, `stable`, `fold_<axis>`, trajectories)."""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from hosejax.integrate.trajectories import System
from hosejax.model import Event, GroupKernel, Model, ModelLayout, Residual, Variable
from hosejax.models import shared
from hosejax.models.duffing import equations as eq
from hosejax.numerics import crossings

__all__ = ["Duffing"]

F8, I1, I4 = np.dtype("f8"), np.dtype("i1"), np.dtype("i4")
BISECTIONS = 60


@jax.jit
def _equilibria(p):
    return jnp.stack(eq.analyze(p)["x"])


def _stack_branches(p):
    a = eq.analyze(p)
    return jnp.stack(a["x"]), jnp.stack([jnp.stack(e) for e in a["eig_re"]]), jnp.stack(a["stable"])


def _fold_on_line(p, axis, samples, max_folds):
    """Sign changes of the discriminant along `axis`, refined by bisection: (values, double roots,
    count)."""

    def positive(v):
        return eq.discriminant(dataclasses.replace(p, **{axis: v})) > 0

    found = crossings.sign_changes(jax.vmap(positive)(samples), max_crossings=max_folds)

    def refine(lo, hi):
        v = crossings.midpoint(*crossings.bisect(positive, lo, hi, BISECTIONS))
        q = dataclasses.replace(p, **{axis: v})
        return v, 3.0 * q.F / (2.0 * q.a)  # the double root of b x^3 + a x - F

    v, x = jax.vmap(refine)(*crossings.brackets(samples, found))
    return jnp.where(found.valid, v, jnp.nan), jnp.where(found.valid, x, jnp.nan), found.count


class Duffing(Model):
    """x'' + δx' + ax + bx³ = F: up to three equilibria, saddle-node folds, damped oscillations."""

    name = "duffing"
    description = "the forced Duffing oscillator x'' + delta x' + a x + b x^3 = F"
    Params = eq.DuffingParams
    parameters = eq.PARAMETERS
    compute = ("equilibria", "stability", "folds", "trajectories")
    default_compute = ("equilibria", "stability")
    dims = {
        "branch": "the real roots of b x^3 + a x - F by descending real part (NaN: complex)",
        "mode": "the two roots r of r^2 + delta r + a + 3 b x^2, by descending real part",
        "fold": "saddle-node values along the fold axis, ascending, NaN-padded",
    }
    variables = {
        "equilibria": (
            Variable(
                "x_eq",
                ("branch",),
                F8,
                "equilibrium displacement",
                comment="equilibrium x0 (NaN where the root is complex)",
            ),
            Variable(
                "x_eq_imag",
                ("branch",),
                F8,
                "imaginary part of the root",
                comment="imaginary part of the root (0 when real)",
            ),
        ),
        "stability": (
            Variable(
                "eig_re",
                ("branch", "mode"),
                F8,
                "characteristic root, real part",
                comment="real part of the characteristic roots r",
            ),
            Variable(
                "eig_im",
                ("branch", "mode"),
                F8,
                "characteristic root, imaginary part",
                comment="imaginary part of the characteristic roots",
            ),
            Variable(
                "stable",
                ("branch",),
                I1,
                "stability",
                flags=((1, "stable"), (0, "unstable"), (-1, "not_a_real_equilibrium")),
                comment="1 stable, 0 unstable, -1 not a real equilibrium",
            ),
        ),
        "folds": (
            Variable(
                "fold_{axis}",
                ("fold",),
                F8,
                "saddle-node values of {axis}",
                "{unit}",
                comment="saddle-node values of {axis} (discriminant 0)",
            ),
            Variable(
                "fold_{axis}_x",
                ("fold",),
                F8,
                "double root at the saddle-nodes",
                comment="double root x0 at each saddle-node",
            ),
            Variable(
                "fold_{axis}_count",
                (),
                I4,
                "number of saddle-nodes",
                comment="number of saddle-nodes found along {axis}",
            ),
        ),
        "trajectories": shared.trajectory_variables(
            "x(t) of the Duffing equation; NaN after the solve stopped", singular="never"
        ),
    }
    example = """\
model: duffing
grid:
  a: {start: -2.0, stop: 1.0, num: 7}
  F: {values: [0.1, 0.3]}
compute: [equilibria, stability, folds, trajectories]
fold_axis: a
fold_samples: 64
trajectories: {t1: 1.0, saveat: {num: 5}, x0: {values: [0.5]}, xdot0: {values: [0.0]}}
"""

    def needs_grid(self, compute):
        return "trajectories" not in compute

    # -- sweeps ------------------------------------------------------------------------------------

    def layout(self, cfg) -> ModelLayout:
        return shared.equilibrium_layout(self, cfg, eq.N_BRANCHES, eq.N_MODES, "time t")

    def memory_terms(self, cfg, group, sizes):
        return shared.equilibrium_memory(self, cfg, group, sizes)

    def kernel(self, cfg, group, task=0):
        fixed = self.fixed_params(cfg)
        names = cfg.axis_names
        if group.name == "grid":
            stability = "stability" in cfg.compute

            def one(values, fixed):
                a = eq.analyze(shared.with_values(fixed, names, values))
                out = {"x_eq": a["x"], "x_eq_imag": a["x_imag"]}
                if stability:
                    out.update(eig_re=a["eig_re"], eig_im=a["eig_im"], stable=a["stable"])
                return out

            return shared.grid_kernel(cfg, jax.vmap(one, in_axes=(0, None)), fixed)
        if group.name == "folds":
            axis, others = cfg.fold_axis, tuple(n for n in names if n != cfg.fold_axis)

            def line(values, samples, fixed):
                v, x, n = _fold_on_line(
                    shared.with_values(fixed, others, values), axis, samples, cfg.max_folds
                )
                return {f"fold_{axis}": v, f"fold_{axis}_x": x, f"fold_{axis}_count": n}

            samples = jnp.asarray(shared.fold_samples(cfg))
            return GroupKernel(
                jax.vmap(line, in_axes=(0, None, None)), (samples, fixed), shared.fold_inputs(cfg)
            )
        if group.name == "traj":
            return shared.trajectory_kernel(cfg, self.system(), fixed, squeeze=True)
        raise ValueError(f"unknown group {group.name!r}")

    # -- physics -----------------------------------------------------------------------------------

    def system(self) -> System:
        def equilibria(p):
            return jnp.stack(eq.analyze(p)["x"])[:, None]

        return System(
            dof=1, field=eq.vector_field, singular=lambda x, p: jnp.ones(()), equilibria=equilibria
        )

    def residual(self, options=None) -> Residual:
        return Residual(
            self.name,
            1,
            lambda x, xp, xpp, p: jnp.atleast_1d(eq.residual(x[0], xp[0], xpp[0], p)),
            lambda x, p: jnp.atleast_1d(eq.residual(x[0], 0.0, 0.0, p)),
        )

    def equilibria(self, p, options=None):
        return np.asarray(_equilibria(p)).reshape(-1, 1)

    # -- reports -----------------------------------------------------------------------------------

    def point(self, p, options):
        a = jax.tree.map(np.asarray, jax.jit(eq.analyze)(p))
        rows = []
        for k in range(eq.N_BRANCHES):
            if a["stable"][k] < 0:
                continue
            roots = [[_num(a["eig_re"][k][m]), _num(a["eig_im"][k][m])] for m in range(2)]
            rows.append(
                {
                    "x": float(a["x"][k]),
                    "branch": k,
                    "stable": bool(a["stable"][k] == 1),
                    "eigenvalues": roots,
                }
            )
        rows.sort(key=lambda r: (r["x"], r["branch"]))
        return {"model": self.name, "params": p.to_dict(), "equilibria": rows}

    def format_point(self, report):
        params = " ".join(f"{k}={v:g}" for k, v in report["params"].items())
        lines = [
            f"{self.description}: equilibria and linear stability",
            f"parameters: {params}",
            f"{'x_eq':>14}  {'branch':>6}  {'stable':>6}  {'r1':>28}  {'r2':>28}",
        ]
        for row in report["equilibria"]:
            roots = [
                f"{re:.8g} {'+' if im >= 0 else '-'} {abs(im):.8g}i".rjust(28)
                for re, im in (
                    (v if v is not None else math.nan for v in e) for e in row["eigenvalues"]
                )
            ]
            lines.append(
                f"{row['x']:>14.10g}  {row['branch']:>6}  "
                f"{'yes' if row['stable'] else 'no':>6}  {roots[0]}  {roots[1]}"
            )
        return "\n".join(lines)

    def scan(self, p, axis, start, stop, num, options):
        """Folds (discriminant sign changes) and stability changes of each real branch along `axis`,
        refined by bisection."""
        self.check(axis, np.array([start, stop]))
        samples = jnp.linspace(start, stop, num)
        v, x, count = jax.jit(lambda q: _fold_on_line(q, axis, samples, 8))(p)
        events = [
            Event(float(a), "fold", float(b), (1, 2) if b < 0 else (0, 1), "saddle_node")
            for a, b in zip(np.asarray(v)[: int(count)], np.asarray(x)[: int(count)], strict=True)
        ]
        at = jax.jit(jax.vmap(lambda s: _stack_branches(dataclasses.replace(p, **{axis: s}))))
        xs, _, st = (np.asarray(a) for a in at(samples))

        @jax.jit
        def refine(lo, hi, k):  # one compile per scan, for every branch and bracket
            def stable(v):
                return _stack_branches(dataclasses.replace(p, **{axis: v}))[2][k] == 1

            return crossings.bisect(stable, lo, hi, BISECTIONS)

        for k in range(eq.N_BRANCHES):
            real = (st[:-1, k] >= 0) & (st[1:, k] >= 0)
            for i in np.flatnonzero(real & (st[:-1, k] != st[1:, k])):
                lo, hi = refine(samples[i], samples[i + 1], k)
                mid = float(crossings.midpoint(lo, hi))
                xk = float(_stack_branches(dataclasses.replace(p, **{axis: mid}))[0][k])
                events.append(
                    Event(mid, "stability_change", xk, k, "real", bool(st[i + 1, k] == 1))
                )
        return sorted(events, key=lambda e: e.value)


def _num(v):
    v = float(v)
    return v if math.isfinite(v) else None
