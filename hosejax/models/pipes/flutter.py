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
does it): one jitted function samples g and locates every sign change, another bisects each until the
midpoint rounds to an end of the bracket (one ulp), at most `_BISECTIONS` times. `eig` is the caller's
function of a float returning the eigenvalues as an array (numpy's LAPACK, or a jitted JAX function): it
is called from the compiled search through `jax.pure_callback`, so the eigenvalues are exactly those of
`eig`, and the search compiles once per sample count and number of eigenvalues, not once per call.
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
from hosejax.progress import Progress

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
    """`eig` of the search `token` at every u (any shape: a batch of samples, or one value)."""
    eig, u = _EIGS[int(np.ravel(token)[0])], np.asarray(u)
    # JAX sets a default device inside callbacks: a jitted `eig` would compile again for that context
    with jax.default_device(None):
        out = [np.asarray(eig(np.float64(v)), dtype=np.complex128) for v in u.ravel()]
    return np.stack(out).reshape(u.shape + out[0].shape)


def _eig(token, shape):
    """`_EIGS[token]` as a JAX function of u (through `jax.pure_callback`)."""
    spec = jax.ShapeDtypeStruct(shape, jnp.complex128)
    # batched (the samples): one call that loops over the batch on the host
    return lambda u: jax.pure_callback(_host_eig, spec, token, u, vmap_method="expand_dims")


@partial(jax.jit, static_argnames="shape")
def _locate(us, tol, token, shape):
    """Whether each sample is unstable, and every bracket [us[i], us[i + 1]] where that changes."""
    unstable = jax.vmap(lambda u: _growth(_eig(token, shape), u, tol)[0] > 0)(us)
    return unstable, _crossings.sign_changes(unstable, max_crossings=max(us.shape[0] - 1, 1))


@partial(jax.jit, static_argnames="shape")
def _refine(lo, hi, below, tol, token, shape):
    """The crossing in [lo, hi] (`below`: unstable at lo) and the leading λ just on its unstable side
    (the eigenvalue that crosses)."""
    eig = _eig(token, shape)
    lo, hi = _crossings.bisect(
        lambda u: _growth(eig, u, tol)[0] > 0, lo, hi, _BISECTIONS, below, stop_at_ulp=True
    )
    return _crossings.midpoint(lo, hi), _growth(eig, jnp.where(below, lo, hi), tol)[1]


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
        args = (jnp.float64(tol), jnp.int32(token), shape)
        unstable, found = jax.device_get(_locate(jnp.asarray(us), *args))
        out = []
        brackets = found.index[: found.count]
        with Progress(len(brackets), "crossings", desc="flutter: refining crossings") as bar:
            for i in brackets:
                u, lam = jax.device_get(_refine(us[i], us[i + 1], unstable[i], *args))
                omega = abs(float(lam.imag))
                kind = "flutter" if omega > 1e-6 * (1.0 + abs(lam)) else "divergence"
                out.append(Crossing(float(u), kind, omega, not bool(unstable[i])))
                bar.update(1)
    finally:
        del _EIGS[token]
    return out


def critical_flow(eig, u_max: float, **kw) -> Crossing | None:
    """The first destabilizing crossing in [u_min, u_max], or None if the pipe stays stable there."""
    return next((c for c in crossings(eig, u_max, **kw) if c.destabilizing), None)
