"""The tasks of a sweep, asked of its model: the result file's layout (the swept axes' coordinates plus
what the model adds) and each task group's compiled-once kernel. No model is named here."""

from __future__ import annotations

import numpy as np

from hosejax.model import Coordinate, Group, GroupKernel
from hosejax.models import MODELS
from hosejax.numerics.columns import stack_columns
from hosejax.spec import SweepConfig
from hosejax.sweep.store import Layout

__all__ = ["layout", "groups", "group_kernel", "assemble"]


def layout(cfg: SweepConfig) -> Layout:
    """Coordinates, task groups and fixed variables of a sweep's result file."""
    model = MODELS[cfg.model]
    axes = [
        Coordinate(
            a.name,
            np.asarray(a.values, np.float64),
            {
                "long_name": model.parameters[a.name].description,
                "units": model.parameters[a.name].unit,
                "spacing": a.spacing,
            },
        )
        for a in cfg.axes
    ]
    own = model.layout(cfg)
    return Layout(
        coords=(*axes, *own.coords),
        groups=own.groups,
        statics=own.statics,
        shrink=own.shrink,
    )


def groups(cfg: SweepConfig) -> list[Group]:
    """The task groups of a sweep, in the order they run."""
    return list(MODELS[cfg.model].layout(cfg).groups)


def group_kernel(cfg: SweepConfig, group: Group, task: int = 0) -> GroupKernel:
    """The kernel of `group` (of task `task`, for groups whose kernel varies per task)."""
    return MODELS[cfg.model].kernel(cfg, group, task)


def assemble(results: dict) -> dict:
    """The kernel's unstacked outputs as stacked arrays (use in a separate `jit`)."""
    return {name: stack_columns(v) for name, v in results.items()}
