"""Sweep kernels of the articulated pipe (`model: articulated`): per grid point, the eigenvalues of the
straight state (`stability`) and every stability crossing along the flow velocity u (`critical_flow`).

Per point the matrices M, C(u), K(u) are assembled once: C and K are polynomials of degree 1 and 2 in u
(Coriolis and centrifugal terms of U = u/β^½), so three autodiff linearizations (u = 0, ±1) give them
exactly at every u. The growth rate g(u) = max Re λ is sampled on `samples` values of (0, u_max] and
every sign change (up to `max_crossings`) is refined to a bracket of 4 ulp by the Illinois method on the
values of g (`hosejax.numerics.crossings.illinois`: about 10 eigenvalue problems per crossing where
bisection takes 60), and the tests compare it with `hosejax.models.pipes.flutter`, which bisects. Groups run on one device (LAPACK
eigenvalues inside loops: see the m-point kernels).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from hosejax.model import Variable
from hosejax.models.pipes import articulated as ar
from hosejax.numerics import crossings, linear

DIM_DOCS = {
    "lc_time": "sample of the nonlinear run (times in the variable lc_t)",
    "mode": "eigenvalue of the straight state, by descending real part",
    "crossing": "stability crossing along u, in increasing u",
}
_TOL = 1e-9
_STEPS = 120  # at most; about 10 at a simple crossing (numerics.crossings.illinois)


def model(cfg) -> ar.Articulated:
    return ar.Articulated(cfg.n_joints, cfg.e)


def dims(cfg) -> dict[str, int]:
    out = {}
    if "limit_cycle" in cfg.compute:
        out["lc_time"] = cfg.cycle.samples
    if "stability" in cfg.compute:
        out["mode"] = 2 * _dof(cfg)
    if "critical_flow" in cfg.compute:
        out["crossing"] = cfg.flow.max_crossings
    return out


def variables(cfg) -> tuple[Variable, ...]:
    f8, i1 = np.dtype("f8"), np.dtype("i1")
    out = []
    if "stability" in cfg.compute:
        out += [
            Variable(
                "eig_re",
                ("mode",),
                f8,
                "eigenvalue, real part",
                comment="Re of the eigenvalues lambda (q ~ exp(lambda tau))",
            ),
            Variable(
                "eig_im",
                ("mode",),
                f8,
                "eigenvalue, imaginary part",
                comment="Im of the eigenvalues (the frequency omega)",
            ),
            Variable(
                "stable",
                (),
                i1,
                "stability",
                flags=((0, "unstable"), (1, "stable")),
                comment="1 if every Re lambda < 0 at the point's u, else 0",
            ),
        ]
    if "critical_flow" in cfg.compute:
        out += [
            Variable(
                "u_cf",
                (),
                f8,
                "critical flow velocity",
                comment="first loss of stability (NaN: none)",
            ),
            Variable(
                "u_cf_type",
                (),
                i1,
                "type of instability at u_cf",
                flags=((0, "none_in_range"), (1, "flutter"), (2, "divergence")),
                comment="0 none in range, 1 flutter, 2 divergence",
            ),
            Variable(
                "u_cf_omega",
                (),
                f8,
                "frequency at u_cf",
                comment="frequency |Im lambda| at u_cf (0 for divergence)",
            ),
            Variable(
                "crossing_u",
                ("crossing",),
                f8,
                "flow velocity of the crossing",
                comment="every stability crossing along u (NaN-padded)",
            ),
            Variable(
                "crossing_type",
                ("crossing",),
                i1,
                "type of crossing",
                flags=((0, "padding"), (1, "flutter"), (2, "divergence")),
                comment="1 flutter, 2 divergence, 0 padding",
            ),
            Variable(
                "crossing_omega",
                ("crossing",),
                f8,
                "frequency of the crossing",
                comment="frequency of the crossing eigenvalue",
            ),
            Variable(
                "crossing_destabilizing",
                ("crossing",),
                i1,
                "direction of crossing",
                flags=((-1, "padding"), (0, "restabilizing"), (1, "destabilizing")),
                comment="1 loses, 0 regains stability, -1 pad",
            ),
            Variable(
                "crossing_count",
                (),
                np.dtype("i4"),
                "number of crossings",
                comment="crossings found (more than kept: truncated)",
            ),
        ]
    if "limit_cycle" in cfg.compute:
        out += [
            Variable(
                "lc_amplitude",
                (),
                f8,
                "limit-cycle amplitude",
                comment="max |Y_L| (free end, units of L) over the second half",
            ),
            Variable(
                "lc_omega",
                (),
                f8,
                "limit-cycle frequency",
                comment="frequency of Y_L from its zero crossings (NaN: < 3)",
            ),
            Variable(
                "lc_settled",
                (),
                i1,
                "limit cycle settled",
                flags=((0, "unsteady"), (1, "limit_cycle")),
                comment="1 if the amplitude is steady (a limit cycle), else 0",
            ),
            Variable(
                "lc_status",
                (),
                i1,
                "limit-cycle solve status",
                flags=((0, "ok"), (1, "failed")),
                comment="0 the nonlinear solve reached t1, 1 it failed",
            ),
            Variable(
                "lc_tip",
                ("lc_time",),
                f8,
                "free-end position",
                comment="lateral position Y_L(tau) of the free end",
            ),
        ]
    return tuple(out)


def _dof(cfg) -> int:
    """Degrees of freedom: the joints of the articulated pipe, the beam modes of the continuum."""
    return cfg.settings["n_joints"] if "n_joints" in cfg.settings else cfg.settings["n_modes"]


def matrices(m: ar.Articulated, par: ar.PipeParams):
    """M and the coefficients of C(u) = C0 + u C1, K(u) = K0 + u K1 + u² K2."""
    mats = [ar.linear_matrices(m, dataclasses.replace(par, u=v)) for v in (0.0, 1.0, -1.0)]
    (M, C0, K0), (_, Cp, Kp), (_, Cm, Km) = mats
    return M, C0, 0.5 * (Cp - Cm), K0, 0.5 * (Kp - Km), 0.5 * (Kp + Km) - K0


def _eigs(mats, u):
    M, C0, C1, K0, K1, K2 = mats
    return jnp.linalg.eigvals(linear.first_order(M, C0 + u * C1, K0 + u * K1 + u**2 * K2))


def _growth(mats, u):
    ev = _eigs(mats, u)
    k = jnp.argmax(jnp.real(ev))
    return jnp.real(ev)[k] - _TOL * (1.0 + jnp.max(jnp.abs(ev))), ev[k]


def make_grid_kernel(cfg, matrices_of):
    names = cfg.axis_names
    m = model(cfg) if "limit_cycle" in cfg.compute else None
    flow = cfg.flow
    kmax = flow.max_crossings if flow else 1
    us = jnp.linspace(1e-9, flow.u_max, flow.samples) if flow else None

    def one(row, fixed):
        par = dataclasses.replace(fixed, **{n: row[i] for i, n in enumerate(names)})
        mats = matrices_of(par)
        out = {}
        if "stability" in cfg.compute:
            ev = _eigs(mats, par.u)
            order = jnp.lexsort((-jnp.imag(ev), -jnp.real(ev)))
            re, im = jnp.real(ev)[order], jnp.imag(ev)[order]
            out.update(
                eig_re=re,
                eig_im=im,
                stable=(re[0] < _TOL * (1 + jnp.max(jnp.abs(ev)))).astype(jnp.int8),
            )
        if "critical_flow" in cfg.compute:
            g = jax.vmap(lambda u: _growth(mats, u)[0])(us)
            unstable = g > 0
            found = crossings.sign_changes(unstable, max_crossings=kmax)
            count, idx, valid = found.count, found.index, found.valid

            def refine(i, ok):
                below = unstable[i]
                # an unused slot gets an empty bracket: it costs no steps of the batch's loop
                lo, hi, _ = crossings.illinois(
                    lambda mid: _growth(mats, mid)[0],
                    us[i],
                    jnp.where(ok, us[i + 1], us[i]),
                    g[i],
                    g[i + 1],
                    _STEPS,
                )
                lam = _growth(mats, jnp.where(below, lo, hi))[1]
                omega = jnp.abs(jnp.imag(lam))
                flutter = omega > 1e-6 * (1.0 + jnp.abs(lam))
                return (
                    crossings.midpoint(lo, hi),
                    jnp.where(flutter, 1, 2).astype(jnp.int8),
                    jnp.where(flutter, omega, 0.0),
                    (~below).astype(jnp.int8),
                )

            cu, ctype, comega, cdest = jax.vmap(refine)(idx, valid)
            cu = jnp.where(valid, cu, jnp.nan)
            ctype = jnp.where(valid, ctype, jnp.int8(0))
            comega = jnp.where(valid, comega, jnp.nan)
            cdest = jnp.where(valid, cdest, jnp.int8(-1))
            first = jnp.argmax(cdest == 1)
            has = jnp.any(cdest == 1)
            out.update(
                u_cf=jnp.where(has, cu[first], jnp.nan),
                u_cf_type=jnp.where(has, ctype[first], jnp.int8(0)),
                u_cf_omega=jnp.where(has, comega[first], jnp.nan),
                crossing_u=cu,
                crossing_type=ctype,
                crossing_omega=comega,
                crossing_destabilizing=cdest,
                crossing_count=count,
            )
        if "limit_cycle" in cfg.compute:
            from hosejax.models.pipes import limit_cycle as lc

            c = cfg.cycle
            ts, tip, ok = lc.solve_tip(m, par, c.t1, c.samples, c.amplitude0, c.rtol)
            amp, omega, settled = lc.measure(ts, tip, c.settle_tol)
            out.update(
                lc_amplitude=amp,
                lc_omega=omega,
                lc_settled=settled.astype(jnp.int8),
                lc_status=jnp.where(ok, 0, 1).astype(jnp.int8),
                lc_tip=tip,
            )
        return out

    return jax.vmap(one, in_axes=(0, None))
