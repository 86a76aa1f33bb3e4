"""Building blocks that several models' sweeps share: the grid, fold-line and trajectory task groups,
their inputs, and the trajectory kernel of a model with a first-order field. Model-free: every function
takes what it needs from the model that calls it."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import jax
import numpy as np

from hosejax.grid import points, points_at
from hosejax.integrate import trajectories
from hosejax.model import Coordinate, Group, GroupKernel, ModelLayout, Variable

__all__ = [
    "with_values",
    "grid_group",
    "grid_kernel",
    "fold_group",
    "fold_samples",
    "fold_inputs",
    "fold_coordinate",
    "trajectory_group",
    "trajectory_variables",
    "trajectory_layout",
    "trajectory_kernel",
    "fold_variables",
    "equilibrium_layout",
    "fold_memory",
    "trajectory_memory",
    "equilibrium_memory",
    "FOLD_SAMPLE_BYTES",
]

F8, I1, I4 = np.dtype("f8"), np.dtype("i1"), np.dtype("i4")


def with_values(p, names, values):
    """`p` with the fields `names` replaced by `values[i]` (traced inside kernels: no validation)."""
    return dataclasses.replace(p, **{n: values[i] for i, n in enumerate(names)})


# ---- grid points -----------------------------------------------------------------------------------


def grid_group(cfg, variables, single_device: bool = False) -> Group:
    """One task per `cfg.chunk` grid points."""
    return Group(
        "grid",
        cfg.axis_names,
        cfg.shape,
        tuple(variables),
        min(cfg.chunk, cfg.size),
        "points",
        single_device=single_device,
        chunk_key="chunk",
    )


def grid_kernel(cfg, fn: Callable, fixed) -> GroupKernel:
    """A grid group's kernel: `fn(points (B, n_axes), fixed)`, rows from the grid in C order."""
    values = [a.values for a in cfg.axes]
    return GroupKernel(fn, (fixed,), lambda a, b: points(values, a, b))


# ---- lines along the fold axis ---------------------------------------------------------------------


def fold_group(cfg, variables) -> Group:
    """One task per line along the fold axis (a point of the other axes), `chunk / fold_samples` lines
    per call."""
    others = tuple(a for a in cfg.axes if a.name != cfg.fold_axis)
    lines = int(np.prod([a.num for a in others], dtype=np.int64))
    per = max(1, min(lines, cfg.chunk // cfg.fold_samples))
    return Group(
        "folds",
        tuple(a.name for a in others),
        tuple(a.num for a in others),
        tuple(variables),
        per,
        f"lines along {cfg.fold_axis}",
        chunk_key="chunk",
    )


def fold_samples(cfg) -> np.ndarray:
    """The values of the fold axis on which folds are bracketed (then refined)."""
    axis = next(a for a in cfg.axes if a.name == cfg.fold_axis)
    lo, hi = float(axis.values[0]), float(axis.values[-1])
    if axis.spacing == "log":
        s = np.geomspace(lo, hi, cfg.fold_samples)
    else:
        s = np.linspace(lo, hi, cfg.fold_samples)
    s[0], s[-1] = lo, hi
    return s


def fold_inputs(cfg) -> Callable[[int, int], np.ndarray]:
    others = [a.values for a in cfg.axes if a.name != cfg.fold_axis]
    return lambda a, b: points(others, a, b)


def fold_coordinate(cfg, doc: str) -> Coordinate:
    return Coordinate("fold", np.arange(cfg.max_folds, dtype=np.int32), {"long_name": doc})


# ---- trajectories ----------------------------------------------------------------------------------


#: what `traj_status` holds (`hosejax.integrate.trajectories`)
TRAJECTORY_FLAGS = ((0, "ok"), (1, "diverged"), (2, "singular"), (3, "step_limit"), (4, "failed"))


def trajectory_variables(
    x_long_name: str, state_dims: tuple[str, ...] = (), singular: str = "the equation is singular"
) -> tuple[Variable, ...]:
    """The variables of a trajectory ensemble (`state_dims`: the dof dimension of a many-dof model;
    `singular`: what status 2 means for the model)."""
    return (
        Variable("traj_x", ("time", *state_dims), F8, "displacement", comment=x_long_name),
        Variable(
            "traj_xdot",
            ("time", *state_dims),
            F8,
            "velocity dx/dtau",
            comment="NaN after the solve stopped",
        ),
        Variable(
            "traj_status",
            (),
            I1,
            "trajectory status",
            flags=TRAJECTORY_FLAGS,
            comment=f"0 ok, 1 diverged (|x| > bound), 2 singular ({singular}), 3 step limit, "
            "4 failed",
        ),
        Variable(
            "traj_settled_branch",
            (),
            I1,
            "settled branch",
            comment="branch of the equilibrium the trajectory settled on by t1, -1 if none",
        ),
        Variable(
            "traj_t_end",
            (),
            F8,
            "end time",
            comment="time at which the solve stopped (t1 if it did not)",
        ),
    )


def trajectory_group(cfg, variables, single_device: bool = False) -> Group:
    """One task per `trajectories.chunk` (grid point, initial condition) pairs."""
    shape = (*cfg.shape, cfg.trajectories.n_ic)
    total = int(np.prod(shape, dtype=np.int64))
    return Group(
        "traj",
        (*cfg.axis_names, "ic"),
        shape,
        tuple(variables),
        min(cfg.trajectories.chunk, total),
        "trajectories",
        single_device=single_device,
        chunk_key="trajectories.chunk",
    )


def trajectory_layout(cfg, time_long_name: str = "time tau = t/T of (3.38)"):
    """The coordinates (time, ic) and fixed variables (x0, xdot0) of a trajectory ensemble."""
    tr = cfg.trajectories
    coords = (
        Coordinate(
            "time", np.asarray(tr.saveat, np.float64), {"long_name": time_long_name, "units": "1"}
        ),
        Coordinate(
            "ic",
            np.arange(tr.n_ic, dtype=np.int32),
            {"long_name": "initial condition (x0 outer, xdot0 inner)"},
        ),
    )
    x0, v0 = tr.initial_conditions()
    statics = (
        ("x0", ("ic",), x0, {"long_name": "initial displacement x(t0)"}),
        ("xdot0", ("ic",), v0, {"long_name": "initial velocity dx/dtau(t0)"}),
    )
    return coords, statics


def trajectory_kernel(cfg, system: trajectories.System, fixed, squeeze: bool) -> GroupKernel:
    """The kernel of a trajectory group: inputs = (*axis values, x0, xdot0) per trajectory; every dof
    starts at x0 with velocity xdot0. `squeeze` drops the dof axis of a one-dof model."""
    names = cfg.axis_names
    settings = trajectories.Settings.from_spec(cfg.trajectories)
    n, d = len(names), system.dof
    import jax.numpy as jnp

    def batch(rows, fixed):
        p = jax.vmap(lambda row: with_values(fixed, names, row[:n]))(rows)
        start = jnp.broadcast_to(rows[:, n, None], (len(rows), d))
        speed = jnp.broadcast_to(rows[:, n + 1, None], (len(rows), d))
        out = trajectories.solve_systems(system, start, speed, p, settings)
        if squeeze:
            out = {**out, "x": out["x"][..., 0], "xdot": out["xdot"][..., 0]}
        return {f"traj_{k}": v for k, v in out.items()}

    axes_values = [a.values for a in cfg.axes]
    x0, v0 = cfg.trajectories.initial_conditions()

    def inputs(a, b):
        idx = np.arange(a, b)
        point, ic = np.divmod(idx, len(x0))
        grid = points_at(axes_values, point)
        return np.concatenate([grid, x0[ic, None], v0[ic, None]], axis=1)

    return GroupKernel(batch, (fixed,), inputs)


# ---- the layout of a model with equilibria on branches (the 3-point tube, the Duffing oscillator) ----


def fold_variables(model, cfg) -> tuple[Variable, ...]:
    """The model's declared `folds` variables for the config's fold axis: `{axis}` in names and long
    names becomes the axis, `{unit}` in units the axis parameter's unit."""
    axis, unit = cfg.fold_axis, model.parameters[cfg.fold_axis].unit
    return tuple(
        dataclasses.replace(
            v,
            name=v.name.format(axis=axis),
            long_name=v.long_name.format(axis=axis),
            comment=v.comment.format(axis=axis),
            units=v.units.format(unit=unit),
        )
        for v in model.variables["folds"]
    )


def equilibrium_layout(
    model, cfg, n_branches: int, n_modes: int, time_long_name: str
) -> ModelLayout:
    """Grid points (`equilibria`, `stability` on `branch` x `mode`), lines along the fold axis
    (`folds`) and trajectories, with the variables the model declares for each kind."""
    coords, groups, statics = [], [], []
    grid_vars = tuple(
        v for k in ("equilibria", "stability") if k in cfg.compute for v in model.variables[k]
    )
    if grid_vars:
        for dim, n in (("branch", n_branches), ("mode", n_modes)):
            coords.append(
                Coordinate(dim, np.arange(n, dtype=np.int32), {"long_name": model.dims[dim]})
            )
        groups.append(grid_group(cfg, grid_vars))
    if "folds" in cfg.compute:
        coords.append(fold_coordinate(cfg, model.dims["fold"]))
        groups.append(fold_group(cfg, fold_variables(model, cfg)))
    if cfg.trajectories is not None:
        tc, ts = trajectory_layout(cfg, time_long_name)
        coords += tc
        statics += ts
        groups.append(trajectory_group(cfg, model.variables["trajectories"]))
    return ModelLayout(tuple(coords), tuple(groups), tuple(statics))


# ---- what one item needs in memory (`hosejax.model.Model.memory_terms`) ------------------------------

#: bytes per fold sample of one line: the discriminant and the cubic's coefficients at each sample,
#: the sign-change masks and XLA's temporaries
FOLD_SAMPLE_BYTES = 128
#: bytes per fold slot of one line: the bracket, the bisection state and the refined values
FOLD_SLOT_BYTES = 512


def fold_memory(cfg) -> dict[str, int]:
    """The working memory of one line along the fold axis (the samples and the fold slots)."""
    return {
        "fold_samples": cfg.fold_samples * FOLD_SAMPLE_BYTES,
        "max_folds": cfg.max_folds * FOLD_SLOT_BYTES,
    }


def trajectory_memory(cfg, group, sizes, dof: int) -> dict[str, int]:
    """One trajectory: the solver's saved states (2 dof per saved time) and the traj_x/traj_xdot
    outputs made of them (on the device and on the host), by saveat.num; the scalars by ""."""
    from hosejax.model import item_output_bytes

    num = len(cfg.trajectories.saveat)
    per_time = 2 * dof * 8
    scalars = tuple(v for v in group.variables if "time" not in v.dims)
    rest = dataclasses.replace(group, variables=scalars)
    return {
        "trajectories.saveat.num": num * per_time * 5,
        "": 2 * item_output_bytes(rest, sizes) + 8 * (len(group.base_dims) + 4 + 4 * dof),
    }


def equilibrium_memory(model, cfg, group, sizes) -> dict[str, int]:
    """`Model.memory_terms` of a one-dof model laid out by `equilibrium_layout`."""
    if group.name == "traj":
        return trajectory_memory(cfg, group, sizes, 1)
    terms = {"": 2 * _outputs(group, sizes) + 8 * (len(group.base_dims) + 2)}
    if group.name == "folds":
        terms.update(fold_memory(cfg))
    return terms


def _outputs(group, sizes) -> int:
    from hosejax.model import item_output_bytes

    return item_output_bytes(group, sizes)
