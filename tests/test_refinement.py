"""The refinement study's thresholds (`study: refinement` of the m-point tube) against an independent
computation: the sympy derivation of (4.9) (tests/reference.py), scipy's root finder for the
equilibrium, finite-difference eigenvalues of the first-order field and scipy's brentq for the
parameter where the leading real part crosses zero."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
import reference
from scipy.optimize import brentq, root

from hosejax.sweep.config import parse_config
from hosejax.sweep.runner import run_sweep

CONFIG = """\
name: refine_small
model: mpoint
study: refinement
n_segments: [2, 3]
scalings: [fixed_h]
mu_closure: uniform
grid:
  u0: {start: 0.10, stop: 0.21, num: 12}
search: {starts: 128, max_roots: 64}
"""


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    cfg = parse_config(CONFIG + f"output: {tmp_path_factory.mktemp('refine') / 'r.h5'}\n")
    run_sweep(cfg)
    with h5py.File(cfg.output) as f:
        out = {k: f[k][()] for k in ("n_segments", "x0_threshold", "hopf_first", "n_stable")}
    return cfg, out


def _reference_field(n: int, params: dict):
    """The first-order field of the n-point tube from the sympy residual (4.9): x'' from R linear in
    x'' (its columns by unit x''), as a function of (x, x', u0)."""
    fn = reference.mpoint_derivation(n, "uniform")[0]
    d = n - 1

    def residual(x, xp, xpp, u0):
        values = [params[k] if k != "u0" else u0 for k in reference.PARAMS]
        return np.array(fn(list(x), list(xp), list(xpp), *values), dtype=float)

    def xpp_of(x, xp, u0):
        r0 = residual(x, xp, np.zeros(d), u0)
        m = np.stack([residual(x, xp, e, u0) - r0 for e in np.eye(d)], axis=1)
        return np.linalg.solve(m, -r0)

    def leading(x, u0, eps=1e-6):
        """The eigenvalue with the largest real part of the finite-difference Jacobian at (x, 0)."""
        y0 = np.concatenate([x, np.zeros(d)])

        def field(y):
            return np.concatenate([y[d:], xpp_of(y[:d], y[d:], u0)])

        cols = [(field(y0 + eps * e) - field(y0 - eps * e)) / (2 * eps) for e in np.eye(2 * d)]
        ev = np.linalg.eigvals(np.stack(cols, axis=1))
        return ev[np.argmax(ev.real)]

    def equilibrium(guess, u0):
        def static(x):
            return residual(x, np.zeros(d), np.zeros(d), u0)

        x = root(static, guess, tol=1e-12).x
        assert np.max(np.abs(static(x))) < 1e-11
        return x

    return leading, equilibrium


def test_x0_threshold_is_where_the_leading_real_part_at_rest_crosses_zero(study):
    cfg, out = study
    leading, _ = _reference_field(3, cfg.params)
    zero = np.zeros(2)
    ref = brentq(lambda u: leading(zero, u).real, 0.11, 0.13, xtol=1e-12)
    (i,) = np.flatnonzero(out["n_segments"] == 3)
    assert abs(out["x0_threshold"][i, 0] - ref) < 1e-9


def test_first_hopf_point_is_where_the_stable_equilibrium_gains_an_unstable_complex_pair(study):
    cfg, out = study
    leading, equilibrium = _reference_field(3, cfg.params)
    (i,) = np.flatnonzero(out["n_segments"] == 3)
    hopf = out["hopf_first"][i, 0]
    # the stable equilibrium before it: the uniform stretch, found by scipy from x = (1, 1)
    x_before = equilibrium(np.ones(2), 0.17)
    assert leading(x_before, 0.17).real < 0

    def lead_re(u):
        return leading(equilibrium(x_before, u), u).real

    ref = brentq(lead_re, 0.17, 0.20, xtol=1e-12)
    assert abs(hopf - ref) < 1e-9
    # a complex pair crosses (a Hopf point, not a real eigenvalue)
    assert abs(leading(equilibrium(x_before, ref + 1e-4), ref + 1e-4).imag) > 1e-3
    # the samples around it: a stable equilibrium before, one fewer after
    u = cfg.axes[0].values
    k = np.searchsorted(u, hopf)
    assert out["n_stable"][i, 0, k - 1] > out["n_stable"][i, 0, k]
