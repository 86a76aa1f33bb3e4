r"""Bifurcation events of the 3-point tube along one parameter axis, refined to ~1e-10 or better.

Two kinds of event are found on a sampled axis and then refined by bisection (inside one jitted,
vmapped kernel per kind, so the cost is one compile per scan, not per event):

* **fold** (saddle-node, §3.3.1): the discriminant of the cubic (3.45) changes sign, so two real roots
  merge and leave as a complex pair (or the reverse). This is the condition (3.47)-(3.48) of the thesis
  (an extremum of p(x) on the axis) written without the square roots. A fold is reported once, with the
  double root `x` and the pair of branches that merge; it is not also reported as stability changes of the
  two branches it creates or destroys.
* **stability_change**: along a real branch, followed continuously, one coefficient $c_j$ of the
  characteristic equation $c_2 r^2 + c_1 r + c_0 = 0$ (3.50) changes sign while the other two share a
  sign, so the Routh-Hurwitz condition (all three of one sign) flips. The `kind` says which:
  `real` ($c_0 = 0$: a real root crosses zero, e.g. the transcritical crossing at $x = 0$, where each of
  the two branches that exchange stability is one event), `hopf` ($c_1 = 0$ with $c_0 c_2 > 0$: a
  complex pair crosses the imaginary axis) or `singular` ($c_2 = A + 1 + \beta Z x_0 = 0$: a root passes
  through infinity).

Resolution: events are bracketed between samples, so two events of one branch closer than one sample
spacing can cancel and be missed (raise `num`). Folds are always found when the discriminant changes sign
between samples.
"""

from __future__ import annotations

import dataclasses
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from hosejax.models.tube3 import equations as tube3
from hosejax.models.tube3.params import PARAMETER_NAMES, ParameterError, Tube3Params
from hosejax.numerics import crossings, polynomial
from hosejax.numerics.stability import characteristic_coefficients

__all__ = ["Event", "scan", "COEFF_KINDS", "refine_fold", "fold_sign_change", "cubic_is_regular"]

#: which characteristic coefficient's zero gives which kind of stability change
COEFF_KINDS = ("singular", "hopf", "real")  # c2, c1, c0

_BISECTION_STEPS = 80


from hosejax.model import Event  # noqa: E402  (re-exported: the events of every model)


def _at(p: Tube3Params, axis: str, value) -> Tube3Params:
    # inside jit the value is a tracer, so this does not validate (validation is done by `scan`)
    return dataclasses.replace(p, **{axis: value})


@partial(jax.jit, static_argnames="axis")
def _sample(p, axis, values):
    def one(v):
        q = _at(p, axis, v)
        coeffs = tube3.cubic_coefficients(q)
        return tube3.analyze(q), coeffs, polynomial.cubic_discriminant(coeffs)

    return jax.vmap(one)(values)


def _bisect(g, lo, hi, state_lo, state_hi, track):
    """Bisection for a sign change of g(v, state) on [lo, hi]; `track` updates the followed state."""

    def step(mid, s_lo, s_hi):  # the state at mid is followed from the mean of the ends' states
        s_mid = track(mid, 0.5 * (s_lo + s_hi))
        return g(mid, s_mid) > 0, s_mid

    r = crossings.bisect_tracking(
        step, lo, hi, state_lo, state_hi, _BISECTION_STEPS, side_lo=g(lo, state_lo) > 0
    )
    return crossings.midpoint(r.lo, r.hi)


def fold_sign_change(disc_a, disc_b, ok_a, ok_b):
    """Whether a fold lies between two samples: the discriminant's sign differs (zero counts as
    negative) and the cubic is non-degenerate (a3 != 0, finite discriminant) at both. Works on numpy
    and JAX arrays alike."""
    return crossings.changed(disc_a > 0, disc_b > 0, ok_a & ok_b)


def cubic_is_regular(coeffs, disc):
    """Samples where the fold test applies: a3 != 0 and a finite discriminant."""
    return (coeffs[..., 0] != 0) & (abs(disc) < float("inf"))


def refine_fold(p: Tube3Params, axis: str, lo, hi):
    """The fold between `lo` and `hi` on `axis` (a sign change of the discriminant of (3.45)), refined
    by bisection to float64 precision; returns (value, double root). Pure: jit and vmap it."""

    def discriminant(v, _):
        return polynomial.cubic_discriminant(tube3.cubic_coefficients(_at(p, axis, v)))

    def no_tracking(v, state):
        return state

    v = _bisect(discriminant, lo, hi, 0.0, 0.0, no_tracking)
    return v, polynomial.cubic_double_root(tube3.cubic_coefficients(_at(p, axis, v)))


@partial(jax.jit, static_argnames="axis")
def _refine_folds(p, axis, lo, hi):
    return jax.vmap(lambda a, b: refine_fold(p, axis, a, b))(lo, hi)


def _nearest_real_root(p, axis, v, guess, is_zero_branch):
    """The equilibrium followed from `guess`: x = 0 for branch 0, else the nearest real cubic root."""
    re, _, kind = polynomial.cubic_roots(tube3.cubic_coefficients(_at(p, axis, v)))
    dist = jnp.where(kind == polynomial.REAL, jnp.abs(re - guess), jnp.inf)
    return jnp.where(is_zero_branch, 0.0, re[jnp.argmin(dist)])


@partial(jax.jit, static_argnames="axis")
def _refine_stability(p, axis, lo, hi, x_lo, x_hi, coeff_index, is_zero_branch):
    def one(lo, hi, x_lo, x_hi, j, zero_branch):
        def track(v, guess):
            return _nearest_real_root(p, axis, v, guess, zero_branch)

        def g(v, x):
            c = characteristic_coefficients(tube3.residual, x, _at(p, axis, v))
            return c[j]

        v = _bisect(g, lo, hi, x_lo, x_hi, track)
        x = track(v, x_lo + (x_hi - x_lo) * (v - lo) / (hi - lo))
        c = characteristic_coefficients(tube3.residual, x, _at(p, axis, v))
        c_hi = characteristic_coefficients(tube3.residual, x_hi, _at(p, axis, hi))
        re, _, kind = polynomial.cubic_roots(tube3.cubic_coefficients(_at(p, axis, v)))
        dist = jnp.where(kind == polynomial.REAL, jnp.abs(re - x), jnp.inf)
        branch = jnp.where(zero_branch, 0, 1 + jnp.argmin(dist))
        return v, x, c, c_hi[j], branch

    return jax.vmap(one)(lo, hi, x_lo, x_hi, coeff_index, is_zero_branch)


def _validate_axis(p: Tube3Params, axis: str, start: float, stop: float, num: int) -> None:
    if axis not in PARAMETER_NAMES:
        raise ParameterError(
            f"cannot scan {axis!r}: it is not a parameter; choose one of {', '.join(PARAMETER_NAMES)}"
        )
    if not (np.isfinite(start) and np.isfinite(stop)):
        raise ParameterError(f"the scan range must be finite numbers (got {start} to {stop})")
    if not start < stop:
        raise ParameterError(f"the scan range needs from < to (got from {start} to {stop})")
    if int(num) != num or num < 2:
        raise ParameterError(f"the number of samples must be an integer >= 2 (got {num})")
    # the valid ranges are intervals, so checking both ends validates the whole axis
    for end in (start, stop):
        try:
            p.replace(**{axis: end})
        except ParameterError as err:
            raise ParameterError(
                f"the scan range [{start:g}, {stop:g}] leaves the valid range of {axis}: {err}"
            ) from None


def scan(p: Tube3Params, axis: str, start: float, stop: float, num: int = 2001) -> list[Event]:
    """All bifurcation events of (3.38) along `axis` in [start, stop], the other parameters from `p`.

    Samples `num` equally spaced values, brackets the events between samples and refines each by
    bisection to the precision of float64 (see the module docstring for what is found and its
    resolution). Returns the events sorted by value.

    Raises `ParameterError` for an unknown axis, an empty or non-finite range, `num` < 2, or a range that
    leaves the parameter's valid domain.
    """
    _validate_axis(p, axis, start, stop, num)
    values = np.linspace(start, stop, int(num))
    an, coeffs, disc = jax.tree.map(np.asarray, _sample(p, axis, jnp.asarray(values)))
    events: list[Event] = []

    # ---- folds: sign changes of the discriminant between non-degenerate samples -----------------
    nondeg = cubic_is_regular(coeffs, disc)
    pos = disc > 0
    found = crossings.locate(
        jnp.asarray(fold_sign_change(disc[:-1], disc[1:], nondeg[:-1], nondeg[1:])), len(values) - 1
    )
    fold_k = np.asarray(found.index)[: int(found.count)]
    fold_at = set(fold_k.tolist())
    if fold_k.size:
        v_f, x_d = map(
            np.asarray,
            _refine_folds(p, axis, jnp.asarray(values[fold_k]), jnp.asarray(values[fold_k + 1])),
        )
        for k, v, xd in zip(fold_k, v_f, x_d, strict=True):
            side = k if pos[k] else k + 1  # the sample where all three roots are real
            xs = an.x[side, 1:]
            i = int(np.argsort(np.abs(xs - xd))[:2].min()) + 1
            events.append(Event(float(v), "fold", float(xd), (i, i + 1), "saddle_node"))

    # ---- stability changes along branches followed between samples ------------------------------
    cand = []  # (k, x_lo, x_hi, coeff_index, is_zero_branch)
    real = an.kind == polynomial.REAL
    for k in range(len(values) - 1):
        pairs = [(0, 0)]  # branch 0 (x = 0) is always an equilibrium
        if nondeg[k] and nondeg[k + 1]:
            a_idx = [b for b in (1, 2, 3) if real[k, b]]
            b_idx = [b for b in (1, 2, 3) if real[k + 1, b]]
            if k not in fold_at and len(a_idx) == len(b_idx):
                # real roots of the cubic cannot cross without a fold: match them in sorted order
                a_sorted = sorted(a_idx, key=lambda b: an.x[k, b])
                b_sorted = sorted(b_idx, key=lambda b: an.x[k + 1, b])
                pairs += list(zip(a_sorted, b_sorted, strict=True))
            elif k in fold_at and min(len(a_idx), len(b_idx)) == 1:
                # across a fold only the root that does not take part in it is followed
                one, many, k_one, k_many = (
                    (a_idx, b_idx, k, k + 1) if len(a_idx) == 1 else (b_idx, a_idx, k + 1, k)
                )
                x_one = an.x[k_one, one[0]]
                other = min(many, key=lambda b: abs(an.x[k_many, b] - x_one))
                pairs.append((one[0], other) if k_one == k else (other, one[0]))
        for ba, bb in pairs:
            ca, cb = an.coeffs[k, ba], an.coeffs[k + 1, bb]
            for j in range(3):
                if crossings.changed(ca[j] > 0, cb[j] > 0):
                    cand.append((k, an.x[k, ba], an.x[k + 1, bb], j, ba == 0))

    if cand:
        k, x_lo, x_hi, j, zb = (np.asarray(c) for c in zip(*cand, strict=True))
        v, x, c, cj_hi, branch = map(
            np.asarray,
            _refine_stability(
                p,
                axis,
                jnp.asarray(values[k]),
                jnp.asarray(values[k + 1]),
                jnp.asarray(x_lo, jnp.float64),
                jnp.asarray(x_hi, jnp.float64),
                jnp.asarray(j),
                jnp.asarray(zb),
            ),
        )
        for n in range(len(cand)):
            others = [c[n, i] for i in range(3) if i != j[n]]
            if (others[0] > 0) != (others[1] > 0) or others[0] == 0 or others[1] == 0:
                continue  # the other two coefficients differ in sign: unstable on both sides
            stable_after = (cj_hi[n] > 0) == (others[0] > 0)
            events.append(
                Event(
                    float(v[n]),
                    "stability_change",
                    float(x[n]),
                    int(branch[n]),
                    COEFF_KINDS[int(j[n])],
                    bool(stable_after),
                )
            )
    events.sort(key=lambda e: (e.value, e.type, str(e.branch)))
    return events
