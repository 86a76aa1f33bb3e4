"""Per-point and per-line kernels of a sweep, written for one point and batched with `vmap`.

The parameters that vary are traced arguments (the axis values of the batch, and the fixed parameters
as a `Tube3Params` pytree), so one compiled kernel serves every chunk of a run: the kernel is compiled
once per run and batch shape, never per chunk or per point.

Grid kernel: per grid point, the equilibria (x_eq, x_eq_imag) and, if asked, their stability (eig_re,
eig_im, stable). Fold kernel: per line along the fold axis (one point of the other axes), the sign
changes of the discriminant of (3.45) on `fold_samples` values, each refined by bisection.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from hosejax.models.tube3 import events
from hosejax.numerics.polynomial import cubic_discriminant
from hosejax.numerics.columns import stack_columns
from hosejax.models.tube3 import equations as tube3
from hosejax.models.tube3.params import PARAMETER_INFO, Tube3Params
from hosejax.sweep.config import SweepConfig

__all__ = [
    "Variable",
    "ModelSpec",
    "MODEL_SPECS",
    "grid_variables",
    "fold_variables",
    "make_grid_kernel",
    "make_fold_kernel",
    "fixed_params",
    "fold_samples",
    "assemble",
]


@dataclasses.dataclass(frozen=True)
class Variable:
    """One output variable: its name, the model dimensions it adds after the axes, and its dtype."""

    name: str
    dims: tuple[str, ...]
    dtype: np.dtype
    long_name: str
    units: str = ""


@dataclasses.dataclass(frozen=True)
class ModelSpec:
    name: str
    params_class: type
    dims: dict[str, int]  # model dimensions, e.g. {"branch": 4, "mode": 2}
    variables: dict[str, tuple[Variable, ...]]  # by compute kind
    dim_docs: dict[str, str]


TUBE3 = ModelSpec(
    name="tube3",
    params_class=Tube3Params,
    dims={"branch": tube3.N_BRANCHES, "mode": tube3.N_MODES},
    variables={
        "equilibria": (
            Variable(
                "x_eq",
                ("branch",),
                np.dtype("f8"),
                "equilibrium displacement x0 of (3.38) (real root; NaN where complex or absent)",
            ),
            Variable(
                "x_eq_imag",
                ("branch",),
                np.dtype("f8"),
                "imaginary part of the root of (3.45) (0 for real equilibria; NaN where absent)",
            ),
        ),
        "stability": (
            Variable(
                "eig_re",
                ("branch", "mode"),
                np.dtype("f8"),
                "real part of the characteristic roots r of (3.50), by descending real part",
            ),
            Variable(
                "eig_im",
                ("branch", "mode"),
                np.dtype("f8"),
                "imaginary part of the characteristic roots r of (3.50)",
            ),
            Variable(
                "stable",
                ("branch",),
                np.dtype("i1"),
                "1 stable (both Re r < 0), 0 unstable, -1 not a real equilibrium",
            ),
        ),
    },
    dim_docs={
        "branch": "0: x = 0; 1-3: roots of the cubic (3.45) by descending real part",
        "mode": "the two characteristic roots of (3.50), by descending real part",
        "fold": "saddle-node values along the fold axis, ascending, NaN-padded",
    },
)

MODEL_SPECS: dict[str, ModelSpec] = {"tube3": TUBE3}
FOLD_DOC = TUBE3.dim_docs["fold"]


def grid_variables(cfg: SweepConfig) -> tuple[Variable, ...]:
    if cfg.model == "articulated":
        from hosejax.models.pipes import kernels as articulated_kernels

        return articulated_kernels.variables(cfg)
    if cfg.model == "mpoint":
        from hosejax.models.mpoint import kernels as mpoint_kernels

        if "equilibria" not in cfg.compute:
            return ()
        return mpoint_kernels.variables(cfg)
    if cfg.model not in MODEL_SPECS:
        return ()
    spec = MODEL_SPECS[cfg.model]
    out: list[Variable] = []
    for kind in ("equilibria", "stability"):
        if kind in cfg.compute:
            out.extend(spec.variables[kind])
    return tuple(out)


def fold_variables(cfg: SweepConfig) -> tuple[Variable, ...]:
    if "folds" not in cfg.compute:
        return ()
    a = cfg.fold_axis
    unit = PARAMETER_INFO[a][1]
    return (
        Variable(
            f"fold_{a}",
            ("fold",),
            np.dtype("f8"),
            f"saddle-node values of {a} (discriminant of (3.45) = 0)",
            unit,
        ),
        Variable(
            f"fold_{a}_x",
            ("fold",),
            np.dtype("f8"),
            f"double root x0 at each saddle-node along {a}",
        ),
        Variable(
            f"fold_{a}_count",
            (),
            np.dtype("i4"),
            f"number of saddle-nodes found along {a} (more than the fold dimension holds if larger)",
        ),
    )


def fixed_params(cfg: SweepConfig):
    """The fixed parameters as a pytree; swept ones hold their first value (replaced per point)."""
    from hosejax.models.registry import MODELS

    info = MODELS[cfg.model]
    values = dict(cfg.params)
    for axis in cfg.axes:
        values[axis.name] = float(axis.values[0])
    return info.params_class(**{k: values[k] for k in info.names})


def _with_values(p, names, values):
    return dataclasses.replace(p, **{n: values[i] for i, n in enumerate(names)})


def make_grid_kernel(cfg: SweepConfig) -> Callable:
    """`kernel(points (B, n_axes), fixed) -> {name: nested tuples of (B,) arrays}`, batched with vmap.

    Outputs stay unstacked (one (B,) array per branch and mode): stacking small per-point vectors costs
    more than the arithmetic under vmap on the CPU. `stack_columns` assembles them on the host.
    """
    names = cfg.axis_names
    with_stability = "stability" in cfg.compute

    def one(values, fixed):
        p = _with_values(fixed, names, values)
        if with_stability:
            # the fence (a runtime-true, unbatched predicate) stops XLA from recomputing the roots
            # in every consumer; see tube3.analyze_unstacked
            cols = tube3.analyze_unstacked(p, fence=fixed.h > 0)
        else:
            x, x_imag, kind = tube3.equilibria_unstacked(p)
            cols = {"x": x, "x_imag": x_imag, "kind": kind}
        out = {
            "x_eq": tuple(
                jnp.where(k == 0, x, jnp.nan) for x, k in zip(cols["x"], cols["kind"], strict=True)
            ),
            "x_eq_imag": cols["x_imag"],
        }
        if with_stability:
            out.update(eig_re=cols["eig_re"], eig_im=cols["eig_im"], stable=cols["stable"])
        return out

    return jax.vmap(one, in_axes=(0, None))


def assemble(results: dict) -> dict:
    """The kernel's unstacked outputs as stacked arrays (use in a separate `jit`)."""
    return {name: stack_columns(v) for name, v in results.items()}


def fold_samples(cfg: SweepConfig) -> np.ndarray:
    """The values of the fold axis on which saddle-nodes are bracketed (then refined)."""
    axis = next(a for a in cfg.axes if a.name == cfg.fold_axis)
    lo, hi = float(axis.values[0]), float(axis.values[-1])
    if axis.spacing == "log":
        s = np.geomspace(lo, hi, cfg.fold_samples)
    else:
        s = np.linspace(lo, hi, cfg.fold_samples)
    s[0], s[-1] = lo, hi
    return s


def make_fold_kernel(cfg: SweepConfig) -> Callable:
    """`kernel(others (B, n_other), samples (S,), fixed) -> {fold, fold_x, count}` per line."""
    axis = cfg.fold_axis
    others = tuple(n for n in cfg.axis_names if n != axis)
    max_folds = cfg.max_folds

    def one(values, samples, fixed):
        p = _with_values(fixed, others, values)

        def at(v):
            coeffs = tube3.cubic_coefficients(dataclasses.replace(p, **{axis: v}))
            return coeffs, cubic_discriminant(coeffs)

        coeffs, disc = jax.vmap(at)(samples)
        ok = events.cubic_is_regular(coeffs, disc)
        change = events.fold_sign_change(disc[:-1], disc[1:], ok[:-1], ok[1:])
        count = jnp.sum(change).astype(jnp.int32)
        (idx,) = jnp.nonzero(change, size=max_folds, fill_value=0)
        valid = jnp.arange(max_folds) < count
        v, x = jax.vmap(lambda lo, hi: events.refine_fold(p, axis, lo, hi))(
            samples[idx], samples[idx + 1]
        )
        return {
            f"fold_{axis}": jnp.where(valid, v, jnp.nan),
            f"fold_{axis}_x": jnp.where(valid, x, jnp.nan),
            f"fold_{axis}_count": count,
        }

    return jax.vmap(one, in_axes=(0, None, None))


# ---- trajectories --------------------------------------------------------------------------------


def trajectory_variables(cfg: SweepConfig) -> tuple[Variable, ...]:
    if cfg.trajectories is None:
        return ()
    if cfg.model == "mpoint":
        from hosejax.models.mpoint import kernels as mpoint_kernels

        return mpoint_kernels.trajectory_variables(cfg)
    return base_trajectory_variables()


def base_trajectory_variables() -> tuple[Variable, ...]:
    """The trajectory variables of a one-dof model (tube3); mpoint adds a dof dimension."""
    return (
        Variable(
            "traj_x", ("time",), np.dtype("f8"), "x(tau) of (3.38); NaN after the solve stopped"
        ),
        Variable("traj_xdot", ("time",), np.dtype("f8"), "dx/dtau; NaN after the solve stopped"),
        Variable(
            "traj_status",
            (),
            np.dtype("i1"),
            "0 ok, 1 diverged (|x| > bound), 2 singular (A + 1 + beta Z x reached 0), 3 step limit, 4 failed",
        ),
        Variable(
            "traj_settled_branch",
            (),
            np.dtype("i1"),
            "branch of the equilibrium the trajectory settled on by t1, -1 if none",
        ),
        Variable(
            "traj_t_end", (), np.dtype("f8"), "time at which the solve stopped (t1 if it did not)"
        ),
    )


def make_trajectory_kernel(cfg: SweepConfig) -> Callable:
    """`kernel(inputs (B, n_axes + 2), fixed)` with inputs = (*axis values, x0, xdot0) per trajectory."""
    from hosejax.integrate import trajectories

    if cfg.model == "mpoint":
        from hosejax.models.mpoint import kernels as mpoint_kernels

        return mpoint_kernels.make_trajectory_kernel(cfg)
    names = cfg.axis_names
    settings = trajectories.Settings.from_spec(cfg.trajectories)
    n = len(names)

    def one(row, fixed):
        p = _with_values(fixed, names, row[:n])
        out = trajectories.solve(row[n], row[n + 1], p, settings)
        return {f"traj_{k}": v for k, v in out.items()}

    return jax.vmap(one, in_axes=(0, None))


# ---- task groups ---------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Group:
    """A family of tasks: chunks of a flattened index space `base_dims`, one kernel for all of them.

    - `grid`: the grid points (equilibria, stability);
    - `folds`: the lines along the fold axis (the points of the other axes);
    - `traj`: (grid point, initial condition) pairs.
    """

    name: str
    base_dims: tuple[str, ...]
    base_shape: tuple[int, ...]
    variables: tuple[Variable, ...]
    per_task: int
    unit: str
    varying: bool = (
        False  # a different kernel per task (the refinement study: one per segment count)
    )
    single_device: bool = False  # run on one device only

    @property
    def size(self) -> int:
        return int(np.prod(self.base_shape, dtype=np.int64))

    @property
    def n_tasks(self) -> int:
        return max(1, -(-self.size // self.per_task))

    def task_range(self, k: int) -> tuple[int, int]:
        return k * self.per_task, min(self.size, (k + 1) * self.per_task)


def groups(cfg: SweepConfig) -> list[Group]:
    """The task groups of a sweep, in the order they run."""
    if cfg.study == "refinement":
        from hosejax.models.mpoint import kernels as mpoint_kernels

        shape = (
            len(cfg.n_segments_list),
            len(cfg.scalings),
        )  # a task = one segment count, all scalings
        return [
            Group(
                "refine",
                ("n_segments", "scaling"),
                shape,
                mpoint_kernels.refinement_variables(cfg),
                len(cfg.scalings),
                "(n, scaling) cases",
                varying=True,
                single_device=True,
            )
        ]
    out = []
    # The m-point kernels (Newton and LAPACK eigensolves inside loops) deadlock XLA:CPU when sharded
    # over several host devices, so they run on one device.
    mpoint = cfg.model in ("mpoint", "articulated")  # (the articulated pipe's eigenvalues, too)
    grid_vars = grid_variables(cfg)
    if grid_vars:
        out.append(
            Group(
                "grid",
                cfg.axis_names,
                cfg.shape,
                grid_vars,
                min(cfg.chunk, cfg.size),
                "points",
                single_device=mpoint,
            )
        )
    if "folds" in cfg.compute:
        others = tuple(a for a in cfg.axes if a.name != cfg.fold_axis)
        lines = int(np.prod([a.num for a in others], dtype=np.int64))
        per = max(1, min(lines, cfg.chunk // cfg.fold_samples))
        out.append(
            Group(
                "folds",
                tuple(a.name for a in others),
                tuple(a.num for a in others),
                fold_variables(cfg),
                per,
                f"lines along {cfg.fold_axis}",
            )
        )
    if cfg.integrate is not None:
        from hosejax.models.vi import kernels as vi_kernels

        out.append(
            Group(
                "vi",
                cfg.axis_names,
                cfg.shape,
                vi_kernels.variables(cfg),
                vi_kernels.per_task(cfg),
                "parameter points",
            )
        )
    if cfg.trajectories is not None:
        shape = (*cfg.shape, cfg.trajectories.n_ic)
        total = int(np.prod(shape, dtype=np.int64))
        out.append(
            Group(
                "traj",
                (*cfg.axis_names, "ic"),
                shape,
                trajectory_variables(cfg),
                min(cfg.trajectories.chunk, total),
                "trajectories",
                single_device=mpoint,
            )
        )
    return out


@dataclasses.dataclass(frozen=True)
class GroupKernel:
    """How to run a group: `fn(inputs, *statics)` batched over the rows of `inputs(start, stop)`."""

    fn: Callable
    statics: tuple
    inputs: Callable[[int, int], np.ndarray]


def group_kernel(cfg: SweepConfig, group: Group, task: int = 0) -> GroupKernel:
    from hosejax.sweep.grid import points, points_at

    fixed = fixed_params(cfg)
    if group.name == "refine":
        from hosejax.models.mpoint import kernels as mpoint_kernels

        # task k covers all scalings of segment count n_segments_list[k]: rows are scaling indices
        n = cfg.n_segments_list[task]

        def inputs(a, b):
            return (np.arange(a, b) % len(cfg.scalings)).astype(np.float64)[:, None]

        return GroupKernel(mpoint_kernels.make_refinement_kernel(cfg, n), (fixed,), inputs)
    axes_values = [a.values for a in cfg.axes]
    if group.name == "grid":
        if cfg.model == "mpoint":
            from hosejax.models.mpoint import kernels as mpoint_kernels

            fn = mpoint_kernels.make_grid_kernel(cfg)
        elif cfg.model == "articulated":
            from hosejax.models.pipes import kernels as articulated_kernels

            fn = articulated_kernels.make_grid_kernel(cfg)
        else:
            fn = make_grid_kernel(cfg)
        return GroupKernel(fn, (fixed,), lambda a, b: points(axes_values, a, b))
    if group.name == "folds":
        others = [a.values for a in cfg.axes if a.name != cfg.fold_axis]
        samples = jnp.asarray(fold_samples(cfg))
        return GroupKernel(
            make_fold_kernel(cfg), (samples, fixed), lambda a, b: points(others, a, b)
        )
    if group.name == "vi":
        from hosejax.models.vi import kernels as vi_kernels

        return GroupKernel(
            vi_kernels.make_kernel(cfg), (fixed,), lambda a, b: points(axes_values, a, b)
        )
    if group.name == "traj":
        x0, v0 = cfg.trajectories.initial_conditions()

        def inputs(a, b):
            idx = np.arange(a, b)
            point, ic = np.divmod(idx, len(x0))
            grid = points_at(axes_values, point)
            return np.concatenate([grid, x0[ic, None], v0[ic, None]], axis=1)

        return GroupKernel(make_trajectory_kernel(cfg), (fixed,), inputs)
    raise ValueError(f"unknown group {group.name!r}")
