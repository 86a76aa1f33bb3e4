r"""Truncation rank of a snapshot matrix from its singular values (pure, jittable, vmappable).

All functions take the singular values $s_1 \ge s_2 \ge \dots \ge s_k$ ($k = \min(n, m')$) of an
$n \times m'$ matrix $X$ and return a traced int32 rank, so that a batch of trials with different ranks
runs under one `vmap` (the DMD kernels then mask the directions beyond the rank).

- numerical rank: the number of $s_i > s_1 \max(n, m')\,\varepsilon$ (`numpy.linalg.matrix_rank`'s
  default tolerance): directions below it are rounding noise and are never used;
- energy: the smallest $r$ with $\sum_{i \le r} s_i^2 \ge e \sum_i s_i^2$, $0 < e \le 1$ (PyDMD's
  `svd_rank=e` for $0 < e < 1$);
- optimal hard threshold (Gavish & Donoho 2014, unknown noise level): keep the $s_i > \tau$ with
  $\tau = \omega(\beta)\,\mathrm{median}(s)$, $\beta = \min(n, m')/\max(n, m')$ and the approximation
  $\omega(\beta) \approx 0.56\beta^3 - 0.95\beta^2 + 1.82\beta + 1.43$ (their eq. (5)); at least 1
  (PyDMD's `svd_rank=0`).
"""

from __future__ import annotations

import jax.numpy as jnp

__all__ = ["numerical_rank", "energy_rank", "gavish_donoho_omega", "optimal_hard_threshold_rank"]


def numerical_rank(s, shape):
    r"""The number of singular values above $s_1 \max(n, m')\,\varepsilon$ (0 for a zero matrix)."""
    eps = jnp.finfo(jnp.float64).eps
    tol = s[0] * max(shape) * eps
    return jnp.sum(s > tol).astype(jnp.int32)


def energy_rank(s, energy: float):
    r"""The smallest $r \ge 1$ whose $s_1..s_r$ hold the fraction `energy` of $\sum s_i^2$."""
    e2 = s**2
    cumulative = jnp.cumsum(e2) / jnp.sum(e2)
    # searchsorted(cumulative, energy) + 1, clipped: cumulative[-1] may round to just below 1
    r = jnp.sum(cumulative < energy) + 1
    return jnp.clip(r, 1, s.shape[0]).astype(jnp.int32)


def gavish_donoho_omega(beta):
    r"""$\omega(\beta) \approx 0.56\beta^3 - 0.95\beta^2 + 1.82\beta + 1.43$ (Gavish & Donoho 2014)."""
    return 0.56 * beta**3 - 0.95 * beta**2 + 1.82 * beta + 1.43


def optimal_hard_threshold_rank(s, shape):
    r"""Rank of the optimal hard threshold $\tau = \omega(\beta)\,\mathrm{median}(s)$, at least 1.

    `s` must hold all $\min(n, m')$ singular values of the $n \times m'$ matrix (the median is over
    all of them); `shape` is $(n, m')$.
    """
    n, m = shape
    beta = min(n, m) / max(n, m)
    tau = gavish_donoho_omega(beta) * jnp.median(s)
    return jnp.maximum(jnp.sum(s > tau), 1).astype(jnp.int32)
