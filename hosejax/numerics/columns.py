"""Nested tuples of per-point columns <-> stacked arrays.

Batched kernels return their per-branch and per-mode results as nested tuples of (B,) arrays
("columns"): on the CPU, stacking small per-point vectors inside a vmapped kernel makes XLA recompute
the kernel once per stacked element. `stack_columns` stacks them afterwards, in a separate jitted
computation.
"""

from __future__ import annotations

import jax.numpy as jnp


def stack_columns(columns):
    """Nested tuples of (B,) arrays -> one array (B, *dims), the outer tuple level first."""
    if isinstance(columns, tuple | list):
        return jnp.stack([stack_columns(c) for c in columns], axis=1)
    return columns
