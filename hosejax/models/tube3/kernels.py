"""Sweep kernels of the 3-point tube, written for one point and batched with `vmap`.

The parameters that vary are traced arguments (the axis values of the batch, and the fixed parameters
as a `Tube3Params` pytree), so one compiled kernel serves every chunk of a run.

Grid kernel: per grid point, the equilibria (x_eq, x_eq_imag) and, if asked, their stability (eig_re,
eig_im, stable). Fold kernel: per line along the fold axis (one point of the other axes), the sign
changes of the discriminant of (3.45) on `fold_samples` values, each refined by bisection.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import jax
import jax.numpy as jnp

from hosejax.models.shared import with_values
from hosejax.models.tube3 import equations as tube3
from hosejax.models.tube3 import events
from hosejax.numerics import crossings
from hosejax.numerics.polynomial import cubic_discriminant

__all__ = ["make_grid_kernel", "make_fold_kernel", "in_blocks", "BLOCK"]


def make_grid_kernel(cfg) -> Callable:
    """`kernel(points (B, n_axes), fixed) -> {name: nested tuples of (B,) arrays}`, batched with vmap.

    Outputs stay unstacked (one (B,) array per branch and mode): stacking small per-point vectors costs
    more than the arithmetic under vmap on the CPU. `stack_columns` assembles them on the host.
    """
    names = cfg.axis_names
    with_stability = "stability" in cfg.compute

    def one(values, fixed):
        p = with_values(fixed, names, values)
        fence = fixed.h > 0
        if with_stability:
            # the fence (a runtime-true, unbatched predicate) stops XLA from recomputing the roots
            # in every consumer; see tube3.analyze_unstacked
            cols = tube3.analyze_unstacked(p, fence=fence)
        else:
            x, x_imag, kind = tube3._fence(tube3.equilibria_unstacked(p, fence), fence)
            cols = {"x": x, "x_imag": x_imag, "kind": kind}
        out = {
            "x_eq": tuple(
                jnp.where(k == 0, x, jnp.nan) for x, k in zip(cols["x"], cols["kind"], strict=True)
            ),
            "x_eq_imag": cols["x_imag"],
        }
        if with_stability:
            out.update(eig_re=cols["eig_re"], eig_im=cols["eig_im"], stable=cols["stable"])
        return out

    return in_blocks(jax.vmap(one, in_axes=(0, None)))


#: points per block of the grid kernel: the fenced intermediate columns of a block stay in the
#: CPU's cache (measured on 2 cores: ~1.4x faster than whole 131,072-point shards; same values)
BLOCK = 2048


def in_blocks(kernel: Callable, block: int = BLOCK) -> Callable:
    """`kernel(points (B, n), *rest)` run on blocks of `block` rows in turn (`lax.map`), the last one
    padded by repeating its last row; the same values as one call on all rows."""

    def run(points, *rest):
        n = points.shape[0]
        if n <= block:
            return kernel(points, *rest)
        count = -(-n // block)
        pad = count * block - n
        if pad:
            points = jnp.concatenate(
                [points, jnp.broadcast_to(points[-1:], (pad, *points.shape[1:]))]
            )
        out = jax.lax.map(
            lambda rows: kernel(rows, *rest), points.reshape(count, block, *points.shape[1:])
        )
        return jax.tree.map(lambda a: a.reshape(count * block, *a.shape[2:])[:n], out)

    return run


def make_fold_kernel(cfg) -> Callable:
    """`kernel(others (B, n_other), samples (S,), fixed) -> {fold, fold_x, count}` per line."""
    axis = cfg.fold_axis
    others = tuple(n for n in cfg.axis_names if n != axis)
    max_folds = cfg.max_folds

    def one(values, samples, fixed):
        p = with_values(fixed, others, values)

        def at(v):
            coeffs = tube3.cubic_coefficients(dataclasses.replace(p, **{axis: v}))
            return coeffs, cubic_discriminant(coeffs)

        coeffs, disc = jax.vmap(at)(samples)
        ok = events.cubic_is_regular(coeffs, disc)
        change = events.fold_sign_change(disc[:-1], disc[1:], ok[:-1], ok[1:])
        found = crossings.locate(change, max_folds)
        v, x = jax.vmap(lambda lo, hi: events.refine_fold(p, axis, lo, hi))(
            *crossings.brackets(samples, found)
        )
        return {
            f"fold_{axis}": jnp.where(found.valid, v, jnp.nan),
            f"fold_{axis}_x": jnp.where(found.valid, x, jnp.nan),
            f"fold_{axis}_count": found.count,
        }

    return jax.vmap(one, in_axes=(0, None, None))
