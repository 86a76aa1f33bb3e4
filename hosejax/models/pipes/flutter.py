"""Critical flow velocities of a pipe conveying fluid: where, along the flow velocity u, an eigenvalue
of the linearization about the straight state crosses into Re λ > 0.

The growth rate g(u) = max Re λ(u) is sampled on [u_min, u_max]; every change of sign of g between two
samples is refined by bisection to float64 precision. At each crossing the crossing eigenvalue gives the
type: **flutter** (a complex pair, frequency ω = |Im λ| > 0) or **divergence** (a real root, ω = 0);
and its direction: *destabilizing* (stable below, unstable above) or *restabilizing*. The critical flow
velocity u_cf is the first destabilizing crossing; later crossings are the restabilization windows
(u_cf(β) jumps where they appear, e.g. near β ≈ 0.30, 0.69, 0.92 for γ = 0).

A sample counts as stable when g ≤ `tol`·(1 + |λ|max) (at u = 0 an undamped pipe has g = 0 exactly).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

__all__ = ["Crossing", "crossings", "critical_flow"]


@dataclasses.dataclass(frozen=True)
class Crossing:
    u: float
    type: str  # "flutter" or "divergence"
    omega: float  # |Im λ| of the crossing eigenvalue (0 for divergence)
    destabilizing: bool

    def to_json(self) -> dict:
        return dataclasses.asdict(self)


def _growth(eig: Callable, u: float, tol: float):
    lam = np.asarray(eig(u))
    k = int(np.argmax(lam.real))
    scale = 1.0 + float(np.max(np.abs(lam)))
    return float(lam.real[k]) - tol * scale, lam[k]


def crossings(
    eig: Callable[[float], np.ndarray],
    u_max: float,
    u_min: float = 0.0,
    num: int = 400,
    tol: float = 1e-9,
) -> list[Crossing]:
    """Every stability crossing of `eig(u)` (the eigenvalues at flow velocity u) in [u_min, u_max]."""
    us = np.linspace(u_min, u_max, int(num))
    g = np.array([_growth(eig, u, tol)[0] for u in us])
    out = []
    for i in range(len(us) - 1):
        if (g[i] > 0) == (g[i + 1] > 0):
            continue
        lo, hi = us[i], us[i + 1]
        below_unstable = g[i] > 0
        for _ in range(100):
            mid = 0.5 * (lo + hi)
            if mid in (lo, hi):
                break
            if (_growth(eig, mid, tol)[0] > 0) == below_unstable:
                lo = mid
            else:
                hi = mid
        # the eigenvalue that crosses: the leading one just on the unstable side
        side = lo if below_unstable else hi
        lam = _growth(eig, side, tol)[1]
        omega = abs(float(lam.imag))
        kind = "flutter" if omega > 1e-6 * (1.0 + abs(lam)) else "divergence"
        out.append(Crossing(0.5 * (lo + hi), kind, omega, not below_unstable))
    return out


def critical_flow(eig, u_max: float, **kw) -> Crossing | None:
    """The first destabilizing crossing in [u_min, u_max], or None if the pipe stays stable there."""
    return next((c for c in crossings(eig, u_max, **kw) if c.destabilizing), None)
