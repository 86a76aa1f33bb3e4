"""Koopman analysis of snapshot sequences (thesis §5.5): batched, vmappable DMD kernels in JAX.

`dmd` (one trial) and `dmd_batch` / `dmd_sharded` (many trials of one shape) implement the thesis's
companion-matrix (Arnoldi) method (5.13)-(5.22), projected (SVD) DMD and exact DMD; `frequencies`
turns eigenvalues into rad/s (5.26), Hz and growth rates; `warnings_for` says when a result is not to
be trusted and what to do. The rank rules (numerical rank, energy, Gavish-Donoho) are in
`hosejax.koopman.rank`.
"""

from hosejax.koopman.dmd import METHODS, DMDSettings, dmd, dmd_batch, dmd_sharded
from hosejax.koopman.results import (
    COMPANION_COND_LIMIT,
    KEPT_SPREAD_LIMIT,
    frequencies,
    mean_mode,
    reconstruct,
    warnings_for,
)

__all__ = [
    "COMPANION_COND_LIMIT",
    "KEPT_SPREAD_LIMIT",
    "METHODS",
    "DMDSettings",
    "dmd",
    "dmd_batch",
    "dmd_sharded",
    "frequencies",
    "mean_mode",
    "reconstruct",
    "warnings_for",
]
