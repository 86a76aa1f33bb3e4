"""Sweep kernels for `model: mpoint`: equilibria by batched multi-start Newton (all the starts of a batch
of grid points through one queue, `mpoint.analyze_batch`), their stability from the autodiff Jacobian,
and trajectories.

Variables (branch: 0 is x = 0, then the other equilibria found by descending mean of x, NaN-padded and
shrunk at the end to the largest number found anywhere on the grid; dof: x_1..x_{n-1}; mode: the
2(n-1) eigenvalues by descending real part):
x_eq (*axes, branch, dof), eq_residual (*axes, branch), eig_re, eig_im (*axes, branch, mode),
stable (*axes, branch) int8, n_equilibria and n_converged (*axes) int32.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from hosejax.models.mpoint import equations as mpoint
from hosejax.numerics import crossings
from hosejax.spec import SweepConfig


def model_of(cfg: SweepConfig) -> mpoint.MPoint:
    return mpoint.MPoint(cfg.n_segments, cfg.mu_closure)


def dims(cfg: SweepConfig) -> dict[str, int]:
    d = cfg.n_segments - 1
    return {"branch": cfg.search.max_roots, "dof": d, "mode": 2 * d}


DIM_DOCS = {
    "branch": "0: x = 0; then the other equilibria found, by descending mean of x",
    "dof": "the dofs x_1 .. x_{n-1} of (4.1)",
    "mode": "the 2(n-1) eigenvalues of the linearization, by descending real part",
}


def make_grid_kernel(cfg: SweepConfig):
    from hosejax.models.shared import with_values as _with_values

    model = model_of(cfg)
    names = cfg.axis_names
    search = cfg.search
    starts = jnp.asarray(search.start_points(model.dof))
    with_stability = "stability" in cfg.compute

    def batch(values, fixed):
        # every grid point of the batch through one Newton queue (a converged start stops)
        points = jax.vmap(lambda v: _with_values(fixed, names, v))(values)
        if with_stability:
            a = mpoint.analyze_batch(model, points, starts, search)
        else:
            from hosejax.numerics.roots import find_roots_batch

            r = find_roots_batch(
                lambda x, p: mpoint.steady_residual(model, x, p),
                points,
                starts,
                search,
                first=jnp.zeros(model.dof),
                jacobian=lambda x, p: mpoint.steady_jacobian(model, x, p),
            )
            a = {"x": r.x, "residual": r.residual, "count": r.count, "converged": r.converged}
        out = {
            "x_eq": a["x"],
            "eq_residual": a["residual"],
            "n_equilibria": a["count"],
            "n_converged": a["converged"],
        }
        if with_stability:
            out.update(eig_re=a["eig_re"], eig_im=a["eig_im"], stable=a["stable"])
        return out

    return batch


# ---- the refinement study ---------------------------------------------------------------------------


def refinement_variables(cfg: SweepConfig):
    from hosejax.model import Variable

    (axis,) = cfg.axis_names
    f8, i4 = np.dtype("f8"), np.dtype("i4")
    return (
        Variable(
            "h_used",
            (),
            f8,
            "segment length",
            "m",
            comment="segment length h of this (scaling, n): h, or L/n with L = n_0 h",
        ),
        Variable(
            "n_equilibria",
            (axis,),
            i4,
            "number of equilibria",
            comment="distinct equilibria found in the search box",
        ),
        Variable(
            "n_stable",
            (axis,),
            i4,
            "number of stable equilibria",
            comment="stable equilibria among them",
        ),
        Variable(
            "lead_re_x0",
            (axis,),
            f8,
            "leading real part at x = 0",
            comment="largest real part of the eigenvalues at x = 0",
        ),
        Variable(
            "stable_mean_x",
            (axis,),
            f8,
            "mean stretch of the stable equilibrium",
            comment="mean stretch of the stable equilibrium with the largest mean x",
        ),
        Variable(
            "x0_threshold",
            (),
            f8,
            "stability threshold of x = 0",
            comment=f"{axis} where x = 0 loses stability (NaN if it does not)",
        ),
        Variable(
            "hopf_first",
            (),
            f8,
            "first Hopf point",
            comment=f"first {axis} where a stable equilibrium loses stability to a complex pair "
            "(a Hopf point), bisected between the samples",
        ),
    )


def make_refinement_kernel(cfg: SweepConfig, n_segments: int):
    """Kernel for one segment count: inputs (B, 1) = the scaling index (0 fixed h, 1 fixed length)."""
    from hosejax.numerics.roots import Search

    model = mpoint.MPoint(n_segments, cfg.mu_closure)
    (axis,) = cfg.axis_names
    values = jnp.asarray(cfg.axes[0].values)
    search: Search = cfg.search
    starts = jnp.asarray(search.start_points(model.dof))
    h0, n0 = cfg.params["h"], cfg.n_segments_list[0]
    length = n0 * h0
    scalings = [cfg.scalings[i] for i in range(len(cfg.scalings))]
    d = model.dof

    def lead0(p):  # x = 0 is always an equilibrium
        return mpoint.leading_eigenvalue(model, jnp.zeros(d), p)

    def one(row, fixed):
        which = row[0].astype(jnp.int32)
        fixed_length = jnp.asarray([s == "fixed_length" for s in scalings])[which]
        h = jnp.where(fixed_length, length / n_segments, h0)
        base = dataclasses.replace(fixed, h=h)
        at = jax.vmap(lambda v: dataclasses.replace(base, **{axis: v}))
        points = at(values)
        a = jax.vmap(lambda q: mpoint.analyze(model, q, starts, search))(points)
        stable = a["stable"] == 1
        mean_x = jnp.where(stable, jnp.mean(a["x"], axis=-1), -jnp.inf)
        best = jnp.max(mean_x, axis=1)
        lead = a["eig_re"][:, 0, 0]
        # x = 0 threshold: the first sign change of its leading real part, refined by bisection
        # (the first change of `lead < 0` from true to false; the side at lo is "stable")
        first = crossings.sign_changes(lead < 0, direction=-1, max_crossings=1)
        k = first.index[0]
        lo, hi = crossings.bisect(
            lambda mid: lead0(dataclasses.replace(base, **{axis: mid}))[0] < 0,
            values[k],
            values[k + 1],
            60,
            side_lo=True,
        )
        threshold = jnp.where(first.valid[0], crossings.midpoint(lo, hi), jnp.nan)
        # the first loss of stability of a stable equilibrium to a complex pair (a Hopf point), at the
        # resolution of the axis: a sample with stable equilibria followed by one with fewer, where the
        # leading eigenvalue of some equilibrium is a complex pair with positive real part
        lead_all = jnp.where(jnp.isfinite(a["eig_re"][:, :, 0]), a["eig_re"][:, :, 0], -jnp.inf)
        complex_up = jnp.any(
            (lead_all > 0) & (jnp.abs(jnp.nan_to_num(a["eig_im"][:, :, 0])) > 1e-9), axis=1
        )
        n_stable = jnp.sum(stable, axis=1)
        fewer = crossings.locate((n_stable[1:] < n_stable[:-1]) & complex_up[1:], 1)
        kh = fewer.index[0]

        def still_stable(
            mid,
        ):  # refine between the two samples: is the stable count still that at lo?
            am = mpoint.analyze(model, dataclasses.replace(base, **{axis: mid}), starts, search)
            return jnp.sum(am["stable"] == 1) >= n_stable[kh]

        hlo, hhi = crossings.bisect(still_stable, values[kh], values[kh + 1], 40, side_lo=True)
        hopf = jnp.where(fewer.valid[0], crossings.midpoint(hlo, hhi), jnp.nan)
        return {
            "h_used": h,
            "n_equilibria": a["count"],
            "n_stable": jnp.sum(stable, axis=1).astype(jnp.int32),
            "lead_re_x0": lead,
            "stable_mean_x": jnp.where(jnp.isfinite(best), best, jnp.nan),
            "x0_threshold": threshold,
            "hopf_first": hopf,
        }

    return jax.vmap(one, in_axes=(0, None))
