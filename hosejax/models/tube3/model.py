"""`model: tube3`: the 3-point stretching tube (3.38), thesis §3."""

from __future__ import annotations

import numpy as np

from hosejax.model import Model, ModelLayout, Residual, Variable
from hosejax.models import shared
from hosejax.models.tube3 import equations as tube3
from hosejax.models.tube3.params import PARAMETERS, Tube3Params

__all__ = ["Tube3"]

F8, I1, I4 = np.dtype("f8"), np.dtype("i1"), np.dtype("i4")
STABLE_FLAGS = ((1, "stable"), (0, "unstable"), (-1, "not_a_real_equilibrium"))


def fold_variables(axis: str, unit: str, what: str = "discriminant of (3.45) = 0"):
    """The fold variables along `axis` (saddle-node values, the double root, the count)."""
    return (
        Variable(
            f"fold_{axis}",
            ("fold",),
            F8,
            f"saddle-node values of {axis}",
            unit,
            comment=f"saddle-node values of {axis} ({what})",
        ),
        Variable(
            f"fold_{axis}_x",
            ("fold",),
            F8,
            "double root at the saddle-nodes",
            comment=f"double root x0 at each saddle-node along {axis}",
        ),
        Variable(
            f"fold_{axis}_count",
            (),
            I4,
            "number of saddle-nodes",
            comment=f"number of saddle-nodes found along {axis} (more than the fold dimension holds if larger)",
        ),
    )


class Tube3(Model):
    """The 3-point stretching tube: one dof x (the stretch of the middle point), eq. (3.38)."""

    name = "tube3"
    description = "the 3-point stretching tube (3.38)"
    Params = Tube3Params
    parameters = PARAMETERS
    compute = ("equilibria", "stability", "folds", "trajectories")
    default_compute = ("equilibria", "stability")
    variables = {
        "equilibria": (
            Variable(
                "x_eq",
                ("branch",),
                F8,
                "equilibrium displacement",
                comment="equilibrium displacement x0 of (3.38) (real root; NaN where complex or absent)",
            ),
            Variable(
                "x_eq_imag",
                ("branch",),
                F8,
                "imaginary part of the root",
                comment="imaginary part of the root of (3.45) (0 for real equilibria; NaN where absent)",
            ),
        ),
        "stability": (
            Variable(
                "eig_re",
                ("branch", "mode"),
                F8,
                "characteristic root, real part",
                comment="real part of the characteristic roots r of (3.50), by descending real part",
            ),
            Variable(
                "eig_im",
                ("branch", "mode"),
                F8,
                "characteristic root, imaginary part",
                comment="imaginary part of the characteristic roots r of (3.50)",
            ),
            Variable(
                "stable",
                ("branch",),
                I1,
                "stability",
                flags=STABLE_FLAGS,
                comment="1 stable (both Re r < 0), 0 unstable, -1 not a real equilibrium",
            ),
        ),
        "folds": fold_variables("{axis}", "{unit}"),
        "trajectories": shared.trajectory_variables(
            "x(tau) of (3.38); NaN after the solve stopped", singular="A + 1 + beta Z x reached 0"
        ),
    }
    dims = {
        "branch": "0: x = 0; 1-3: roots of the cubic (3.45) by descending real part",
        "mode": "the two characteristic roots of (3.50), by descending real part",
        "fold": "saddle-node values along the fold axis, ascending, NaN-padded",
    }
    example = """\
model: tube3
grid:
  u0: {start: 0.05, stop: 1.0, num: 8}
  xi: {start: 0.5, stop: 5.0, num: 3}
compute: [equilibria, stability, folds, trajectories]
fold_axis: u0
fold_samples: 64
trajectories: {t1: 1.0, saveat: {num: 5}, x0: {values: [0.0]}, xdot0: {values: [1.0, -1.0]}}
"""
    scan_samples = 2001

    def needs_grid(self, compute):
        return "trajectories" not in compute

    # -- sweeps ------------------------------------------------------------------------------------

    def layout(self, cfg) -> ModelLayout:
        return shared.equilibrium_layout(
            self, cfg, tube3.N_BRANCHES, tube3.N_MODES, "time tau = t/T of (3.38)"
        )

    def memory_terms(self, cfg, group, sizes):
        return shared.equilibrium_memory(self, cfg, group, sizes)

    def kernel(self, cfg, group, task=0):
        import jax.numpy as jnp

        from hosejax.models.tube3 import kernels
        from hosejax.models.tube3.trajectories import TUBE3

        fixed = self.fixed_params(cfg)
        if group.name == "grid":
            return shared.grid_kernel(cfg, kernels.make_grid_kernel(cfg), fixed)
        if group.name == "folds":
            from hosejax.model import GroupKernel

            samples = jnp.asarray(shared.fold_samples(cfg))
            return GroupKernel(
                kernels.make_fold_kernel(cfg), (samples, fixed), shared.fold_inputs(cfg)
            )
        if group.name == "traj":
            return shared.trajectory_kernel(cfg, TUBE3, fixed, squeeze=True)
        raise ValueError(f"unknown group {group.name!r}")

    # -- physics -----------------------------------------------------------------------------------

    def residual(self, cfg=None) -> Residual:
        import jax.numpy as jnp

        return Residual(
            self.name,
            1,
            lambda x, xp, xpp, p: jnp.atleast_1d(tube3.residual(x[0], xp[0], xpp[0], p)),
            lambda x, p: jnp.atleast_1d(tube3.steady_state_residual(x[0], p)),
        )

    def equilibria(self, p, cfg=None):
        """Every real equilibrium at `p` as rows (branches, dof) with NaN rows for none (host)."""
        from hosejax.models.tube3 import report

        return report.equilibria(p)

    # -- reports -----------------------------------------------------------------------------------

    def title(self, options: dict) -> str:
        return "3-point stretching tube, eq. (3.38)"

    def point(self, p, options: dict) -> dict:
        from hosejax.models.tube3 import report

        return report.point(p)

    def format_point(self, result: dict) -> str:
        from hosejax.models.tube3 import report

        return report.format_point(result)

    def scan(self, p, axis, start, stop, num, options):
        from hosejax.models.tube3.events import scan

        return scan(p, axis, start, stop, num)

    def event_scan(self, p, axis, start, stop, cfg=None):
        """The events along `axis` for the fits' continuation (the same as `scan`)."""
        return self.scan(p, axis, start, stop, self.scan_samples, {})
