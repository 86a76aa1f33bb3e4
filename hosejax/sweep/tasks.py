"""The tasks of a sweep, asked of its model: the result file's layout (the swept axes' coordinates plus
what the model adds) and each task group's compiled-once kernel. No model is named here.

Before anything is allocated, `layout` fits every group's chunk into memory: each item (a point, a
line, a trajectory) needs `Model.memory_per_item` bytes while its chunk runs, so a chunk of `per_task`
items needs `per_task` times that. Where the config leaves the chunk size at its default (the group's
`chunk_key` is not in the file), a chunk that does not fit is made smaller, down to one item; a chunk
size given in the config that does not fit, or one item alone that does not fit, is refused
(`hosejax.settings.ConfigSizeError`, exit 2) with one line naming the key to lower.
`Layout.data_bytes` (`hosejax.sweep.store`) is the size of the result on disk.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hosejax import limits
from hosejax.model import Coordinate, Group, GroupKernel
from hosejax.models import MODELS
from hosejax.numerics.columns import stack_columns
from hosejax.settings import Reader
from hosejax.spec import SweepConfig
from hosejax.sweep.store import Layout

__all__ = ["layout", "groups", "group_kernel", "assemble", "BOOKKEEPING_BYTES"]

#: bytes of memory per chunk (task) for the run's bookkeeping: the done/share/to-do flags, the list of
#: pending chunks and the `task_done` byte
BOOKKEEPING_BYTES = 64


def layout(cfg: SweepConfig, per_task: dict[str, int] | None = None) -> Layout:
    """Coordinates, task groups and fixed variables of a sweep's result file, every group's chunk
    fitted to memory (see the module docstring). `per_task` (group name -> items per chunk) imposes
    the chunks of an existing result (its `plan`), e.g. to resume it: they are checked, never changed.
    """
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
    coords = (*axes, *own.coords)
    sizes = {c.name: len(c.values) for c in coords}
    fitted = tuple(
        _fit_chunk(cfg, model, g, sizes, (per_task or {}).get(g.name)) for g in own.groups
    )
    lay = Layout(coords=coords, groups=fitted, statics=own.statics, shrink=own.shrink)
    tasks = lay.n_tasks
    _reader(cfg).check_memory(
        ("grid",),
        f"the bookkeeping of {tasks:,} chunks (one flag and one entry per chunk)",
        tasks * BOOKKEEPING_BYTES,
        "split the grid into several runs (or raise chunk, if the config lowers it)",
    )
    return lay


def groups(cfg: SweepConfig) -> list[Group]:
    """The task groups of a sweep, in the order they run (their chunks fitted to memory)."""
    return list(layout(cfg).groups)


def group_kernel(cfg: SweepConfig, group: Group, task: int = 0) -> GroupKernel:
    """The kernel of `group` (of task `task`, for groups whose kernel varies per task)."""
    return MODELS[cfg.model].kernel(cfg, group, task)


def assemble(results: dict) -> dict:
    """The kernel's unstacked outputs as stacked arrays (use in a separate `jit`)."""
    return {name: stack_columns(v) for name, v in results.items()}


# ---- fitting the chunks into memory ------------------------------------------------------------------


def _reader(cfg: SweepConfig) -> Reader:
    source = cfg.source_name or (str(cfg.path) if cfg.path is not None else "<config>")
    return Reader(source, cfg.source or "")


def _one(unit: str) -> str:
    """'points' -> 'point', 'lines along u0' -> 'line along u0', 'trajectories' -> 'trajectory'."""
    words = unit.split(" ")
    for i, w in enumerate(words):
        if w.endswith("ies") or w.endswith("s"):
            words[i] = w[:-3] + "y" if w.endswith("ies") else w[:-1]
            break
    return " ".join(words)


def _value_of(cfg: SweepConfig, key: str):
    """The value of a dotted config key ("search.starts", "trajectories.saveat.num"), or None."""
    parts = key.split(".")
    obj = cfg.settings[parts[0]] if parts[0] in cfg.settings else getattr(cfg, parts[0], None)
    for part in parts[1:]:
        if obj is None:
            return None
        if isinstance(obj, np.ndarray) and part == "num":
            obj = len(obj)
        elif isinstance(obj, dict):
            obj = obj.get(part)
        else:
            obj = getattr(obj, part, None)
    return obj


def _fit_chunk(cfg, model, group: Group, sizes: dict, imposed: int | None) -> Group:
    """`group` with `per_task` lowered to what memory holds (where the config leaves it automatic)."""
    terms = model.memory_terms(cfg, group, sizes)
    item = max(1, int(sum(terms.values())))
    have = limits.MEMORY_SHARE * limits.available_memory()
    reader = _reader(cfg)
    one = _one(group.unit)
    if item > have:  # one item alone: name the key that asks for most of it
        named = {k: v for k, v in terms.items() if k}
        key = max(named, key=named.get) if named else ""
        value = _value_of(cfg, key) if key else None
        shown = f"{value:,}" if isinstance(value, int | np.integer) else str(value)
        what = f"with {key} = {shown}, one {one}" if key else f"one {one}"
        how = f"lower {key}" if key else "split the work into several runs"
        others = [
            k
            for k in sorted(named, key=named.get, reverse=True)
            if k != key and named[k] > item / 10
        ]
        if others:
            how += f" (or {', '.join(others)})"
        try:
            limits.check_memory(what, item, how)
        except limits.SizeError as err:
            raise reader.size_error(tuple(key.split(".")) if key else (), err) from None
    per = group.per_task if imposed is None else int(imposed)
    if per * item <= have:
        return group if per == group.per_task else dataclasses.replace(group, per_task=per)
    fit = max(1, int(have // item))
    key = group.chunk_key
    given = key is not None and tuple(key.split(".")) in reader.lines
    if imposed is None and key is not None and not given:
        return dataclasses.replace(group, per_task=fit)
    unit = group.unit
    if imposed is not None:
        what = f"a chunk of the existing result ({per:,} {unit})"
        how = f"continue it on a machine with more memory (at most {fit:,} {unit} fit here)"
        path: tuple = ()
    else:
        what = f"one chunk of {per:,} {unit}"
        how = (
            f"lower {key} so that at most {fit:,} {unit} make a chunk "
            f"(or leave {key} out: a chunk that fits is then chosen)"
            if key is not None
            else "split the work into several runs"
        )
        path = tuple(key.split(".")) if key is not None else ()
    try:
        limits.check_memory(what, per * item, how)
    except limits.SizeError as err:
        raise reader.size_error(path, err) from None
    return group  # pragma: no cover (check_memory refused)
