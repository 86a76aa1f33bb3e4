"""Critical flow velocities of a pipe conveying fluid: where, along the flow velocity u, an eigenvalue
of the linearization about the straight state crosses into Re λ > 0.

The growth rate g(u) = max Re λ(u) is sampled on [u_min, u_max]; every change of sign of g between two
samples is refined by bisection to float64 precision. At each crossing the crossing eigenvalue gives the
type: **flutter** (a complex pair, frequency ω = |Im λ| > 0) or **divergence** (a real root, ω = 0);
and its direction: *destabilizing* (stable below, unstable above) or *restabilizing*. The critical flow
velocity u_cf is the first destabilizing crossing; later crossings are the restabilization windows
(u_cf(β) jumps where they appear, e.g. near β ≈ 0.30, 0.69, 0.92 for γ = 0).

A sample counts as stable when g ≤ `tol`·(1 + |λ|max) (at u = 0 an undamped pipe has g = 0 exactly).

The search runs in JAX (`hosejax.numerics.crossings`, as the sweep kernel `hosejax.models.pipes.kernels`
does it): one jitted function samples g, locates every sign change and bisects each `_BISECTIONS` times,
which reaches one ulp from any sample spacing (further steps then change nothing, so the bracket is the
same as bisecting until the midpoint rounds to an end). `eig` is the caller's function of a float
returning the eigenvalues as an array (numpy's LAPACK, or a jitted JAX function): it is called from the
compiled search through `jax.pure_callback`, so the eigenvalues are exactly those of `eig`, and the search
compiles once per sample count and eigenvalue count, not once per call.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from hosejax.numerics import crossings as _crossings

__all__ = ["Crossing", "crossings", "critical_flow"]


@dataclasses.dataclass(frozen=True)
class Crossing:
    u: float
    type: str  # "flutter" or "divergence"
    omega: float  # |Im λ| of the crossing eigenvalue (0 for divergence)
    destabilizing: bool

    def to_json(self) -> dict:
        return dataclasses.asdict(self)


_BISECTIONS = 100
_EIGS: dict[int, Callable] = {}  # the `eig` of each running search, by token (see `_search`)
_TOKENS = itertools.count()


def _growth(eig: Callable, u: float, tol: float):
    """g(u) = max Re λ − tol·(1 + max |λ|) and the leading λ; `eig` is a JAX function of u here."""
    lam = eig(u)
    k = jnp.argmax(jnp.real(lam))
    scale = 1.0 + jnp.max(jnp.abs(lam))
    return jnp.real(lam)[k] - tol * scale, lam[k]


def _host_eig(token, u):
    return np.asarray(_EIGS[int(token)](np.float64(u)), dtype=np.complex128)


@partial(jax.jit, static_argnames="shape")
def _search(us, tol, token, shape):
    """Every crossing on the samples `us` (slots of one per bracket; u NaN where none): (u, λ, unstable
    below) per slot and the count. `eig` is `_EIGS[token]`, returning `shape` eigenvalues."""
    spec = jax.ShapeDtypeStruct(shape, jnp.complex128)

    def lam_of(u):
        return jax.pure_callback(_host_eig, spec, token, u, vmap_method="sequential")

    def unstable_at(u):
        return _growth(lam_of, u, tol)[0] > 0

    unstable = jax.vmap(unstable_at)(us)
    found = _crossings.sign_changes(unstable, max_crossings=max(us.shape[0] - 1, 1))

    def refine(i):
        below = unstable[i]  # unstable below the crossing
        lo, hi = _crossings.bisect(unstable_at, us[i], us[i + 1], _BISECTIONS, below)
        # the eigenvalue that crosses: the leading one just on the unstable side
        lam = _growth(lam_of, jnp.where(below, lo, hi), tol)[1]
        return _crossings.midpoint(lo, hi), lam, below

    def slot(i, valid):  # only the slots that hold a crossing are refined
        empty = (jnp.float64(jnp.nan), jnp.complex128(jnp.nan), jnp.bool_(False))
        return jax.lax.cond(valid, refine, lambda _: empty, i)

    return jax.lax.map(lambda a: slot(*a), (found.index, found.valid)), found.count


def crossings(
    eig: Callable[[float], np.ndarray],
    u_max: float,
    u_min: float = 0.0,
    num: int = 400,
    tol: float = 1e-9,
) -> list[Crossing]:
    """Every stability crossing of `eig(u)` (the eigenvalues at flow velocity u) in [u_min, u_max]."""
    us = np.linspace(u_min, u_max, int(num))
    shape = np.shape(eig(np.float64(us[0])))
    token = next(_TOKENS)
    _EIGS[token] = eig
    try:
        found = _search(jnp.asarray(us), jnp.float64(tol), jnp.int32(token), shape)
        (u, lam, below), count = jax.device_get(found)
    finally:
        del _EIGS[token]
    out = []
    for n in range(int(count)):
        omega = abs(float(lam[n].imag))
        kind = "flutter" if omega > 1e-6 * (1.0 + abs(lam[n])) else "divergence"
        out.append(Crossing(float(u[n]), kind, omega, not bool(below[n])))
    return out


def critical_flow(eig, u_max: float, **kw) -> Crossing | None:
    """The first destabilizing crossing in [u_min, u_max], or None if the pipe stays stable there."""
    return next((c for c in crossings(eig, u_max, **kw) if c.destabilizing), None)
