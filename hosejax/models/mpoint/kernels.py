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
            "(a Hopf point), bisected between the samples on that equilibrium (followed by Newton); "
            "NaN if the first stable equilibrium the samples lose is not lost that way (the search "
            "stops finding it while it is still stable, or it meets a fold)",
        ),
    )


#: bisection steps of the refinement study's x = 0 threshold and first Hopf point (a sample spacing
#: of 1 halved 60 times is below an ulp of the values)
BISECTION_STEPS = 60


def make_refinement_kernel(cfg: SweepConfig, n_segments: int):
    """Kernel for one segment count: inputs (B, 1) = the scaling index (0 fixed h, 1 fixed length).

    The samples of every row go through one `mpoint.analyze_batch` (one Newton queue for all of them).
    The two thresholds are refined between the samples that bracket them, each on one equilibrium
    followed by Newton, not by repeating the whole search: x = 0 by the sign of its leading real
    part; the first Hopf point on the stable equilibrium that has the unstable complex pair after it."""
    from hosejax.numerics.roots import Search, newton

    model = mpoint.MPoint(n_segments, cfg.mu_closure)
    (axis,) = cfg.axis_names
    values = jnp.asarray(cfg.axes[0].values)
    n_values = values.shape[0]
    search: Search = cfg.search
    starts = jnp.asarray(search.start_points(model.dof))
    h0, n0 = cfg.params["h"], cfg.n_segments_list[0]
    length = n0 * h0
    scalings = [cfg.scalings[i] for i in range(len(cfg.scalings))]
    d = model.dof

    def followed(x_start, p):
        """The equilibrium Newton reaches from `x_start` at p, its leading eigenvalue (Re, Im), and
        whether it converged (the search's own tolerance)."""
        x, res = newton(
            lambda z: mpoint.steady_residual(model, z, p),
            x_start,
            search.max_iterations,
            jacobian=lambda z: mpoint.steady_jacobian(model, z, p),
        )
        ok = (res <= search.ftol) & jnp.all(jnp.isfinite(x))
        return x, *mpoint.leading_eigenvalue(model, x, p), ok

    def base_of(row, fixed):
        which = row[0].astype(jnp.int32)
        fixed_length = jnp.asarray([s == "fixed_length" for s in scalings])[which]
        h = jnp.where(fixed_length, length / n_segments, h0)
        return h, dataclasses.replace(fixed, h=h)

    def refine(h, base, a):
        """The thresholds of one row from its samples' analysis `a` (leading axis: the samples)."""
        stable = a["stable"] == 1
        mean_x = jnp.where(stable, jnp.mean(a["x"], axis=-1), -jnp.inf)
        best = jnp.max(mean_x, axis=1)
        lead = a["eig_re"][:, 0, 0]
        # x = 0 threshold: the first sign change of its leading real part (the first change of
        # `lead < 0` from true to false), refined below by bisection
        first = crossings.sign_changes(lead < 0, direction=-1, max_crossings=1)
        k = first.index[0]
        # the first loss of stability of a stable equilibrium to a complex pair (a Hopf point): a
        # sample with stable equilibria followed by one with fewer, where the leading eigenvalue of
        # some equilibrium is a complex pair with positive real part
        lead_all = jnp.where(jnp.isfinite(a["eig_re"][:, :, 0]), a["eig_re"][:, :, 0], -jnp.inf)
        complex_up = (lead_all > 0) & (jnp.abs(jnp.nan_to_num(a["eig_im"][:, :, 0])) > 1e-9)
        n_stable = jnp.sum(stable, axis=1)
        fewer = crossings.locate(
            (n_stable[1:] < n_stable[:-1]) & jnp.any(complex_up, axis=1)[1:], 1
        )
        kh = fewer.index[0]
        # the stable equilibrium at the earlier sample nearest to one with the unstable complex pair at
        # the later sample, followed by Newton: a Hopf point only if it is that equilibrium, found
        # again at the later sample with the pair (not one the search stopped finding, or a fold)
        x_lo, x_hi = a["x"][kh], a["x"][kh + 1]
        gap = jnp.max(jnp.abs(x_hi[:, None, :] - x_lo[None, :, :]), axis=-1)
        gap = jnp.where(complex_up[kh + 1][:, None] & stable[kh][None, :], gap, jnp.inf)
        j_lo = jnp.argmin(jnp.min(gap, axis=0))

        # both refinements as two lanes of one loop through one (vmapped) `followed`, for a smaller
        # program: lane 0 the x = 0 threshold (x = 0 is always an equilibrium: Newton stays there),
        # lane 1 the Hopf point on x_lo[j_lo]. Step 0 follows each lane's equilibrium to the later
        # sample, where it must be found on the unstable side (the Hopf lane: with a complex pair);
        # then bisection on the side `Re < 0`, each Newton from the last stable end.
        hopf_lane = jnp.asarray([False, True])

        def step(i, lanes):
            lo, hi, x_stable, confirmed = lanes
            first_step = i == 0
            mid = jnp.where(first_step, hi, crossings.midpoint(lo, hi))
            x, re, im, ok = jax.vmap(
                lambda x0, v: followed(x0, dataclasses.replace(base, **{axis: v}))
            )(x_stable, mid)
            stable_side = re < 0
            unstable_there = ok & ~stable_side & (~hopf_lane | (jnp.abs(im) > 1e-9))
            confirmed = jnp.where(first_step, confirmed & unstable_there, confirmed)
            move = ~first_step & confirmed & ok
            to_lo = move & stable_side
            return (
                jnp.where(to_lo, mid, lo),
                jnp.where(move & ~stable_side, mid, hi),
                jnp.where(to_lo[:, None], x, x_stable),
                confirmed,
            )

        found = jnp.stack([first.valid[0], fewer.valid[0] & jnp.isfinite(jnp.min(gap))])
        lo, hi, _, confirmed = jax.lax.fori_loop(
            0,
            BISECTION_STEPS + 1,
            step,
            (
                jnp.stack([values[k], values[kh]]),
                jnp.stack([values[k + 1], values[kh + 1]]),
                jnp.stack([jnp.zeros(d), x_lo[j_lo]]),
                found,
            ),
        )
        threshold, hopf = jnp.where(confirmed, crossings.midpoint(lo, hi), jnp.nan)
        return {
            "h_used": h,
            "n_equilibria": a["count"],
            "n_stable": n_stable.astype(jnp.int32),
            "lead_re_x0": lead,
            "stable_mean_x": jnp.where(jnp.isfinite(best), best, jnp.nan),
            "x0_threshold": threshold,
            "hopf_first": hopf,
        }

    def batch(rows, fixed):
        h, base = jax.vmap(base_of, in_axes=(0, None))(rows, fixed)
        # every sample of every row in one Newton queue
        points = jax.vmap(
            lambda b: jax.vmap(lambda v: dataclasses.replace(b, **{axis: v}))(values)
        )(base)
        flat = jax.tree.map(lambda leaf: leaf.reshape(-1), points)
        a = mpoint.analyze_batch(model, flat, starts, search)
        a = jax.tree.map(lambda leaf: leaf.reshape(rows.shape[0], n_values, *leaf.shape[1:]), a)
        return jax.vmap(refine)(h, base, a)

    return batch
