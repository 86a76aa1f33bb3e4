"""A validated sweep: the plain data the engine and the models read (no parsing, no I/O here).

`hosejax.sweep.config` reads a YAML file into a `SweepConfig`; a model's kernels and layout read it.
The model-specific settings (declared by each model, e.g. `n_segments`) are in `settings` and are also
readable as attributes (`cfg.n_segments`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["Axis", "PlotSpec", "TrajectorySpec", "SweepConfig", "SettingsAttributes", "digest"]


def digest(values: np.ndarray) -> str:
    """The SHA-256 of an array's bytes (how fingerprints record axis values)."""
    return hashlib.sha256(np.ascontiguousarray(values).tobytes()).hexdigest()


@dataclasses.dataclass(frozen=True)
class Axis:
    """One swept parameter: its name, its values (float64, strictly increasing) and how they were given."""

    name: str
    values: np.ndarray
    spacing: str  # "linear", "log" or "values"

    @property
    def num(self) -> int:
        return len(self.values)

    def describe(self) -> str:
        if self.num == 1:
            return f"{self.name} = {self.values[0]:g}"
        return f"{self.name}: {self.num} values, {self.spacing} {self.values[0]:g} ... {self.values[-1]:g}"


@dataclasses.dataclass(frozen=True)
class PlotSpec:
    kind: str | None = None
    branches: tuple[int, ...] | None = None
    title: str | None = None


@dataclasses.dataclass(frozen=True)
class TrajectorySpec:
    """The `trajectories:` block: an ensemble of time integrations of a model's vector field."""

    t0: float
    t1: float
    saveat: np.ndarray  # the saved times, equally spaced in [t0, t1]
    x0: np.ndarray  # initial displacements (an axis)
    xdot0: np.ndarray  # initial velocities dx/dtau (an axis)
    rtol: float
    atol: float
    solver: str
    dt0: float | None
    max_steps: int
    diverge: float  # |x| beyond this: status 1
    diverge_xdot: float  # |x'| beyond this: status 1
    singular_tol: float  # the model's singularity indicator below this: status 2
    settle_tol: float  # |x - x_eq| and |x'| below this at t1: settled on that branch
    chunk: int  # trajectories per kernel call

    @property
    def n_ic(self) -> int:
        return len(self.x0) * len(self.xdot0)

    def initial_conditions(self) -> tuple[np.ndarray, np.ndarray]:
        """(x0, xdot0) of every initial condition, x0 outer, xdot0 inner (the `ic` dimension)."""
        x0, v0 = np.meshgrid(self.x0, self.xdot0, indexing="ij")
        return x0.reshape(-1), v0.reshape(-1)

    def semantic(self) -> dict:
        keys = ("t0", "t1", "rtol", "atol", "solver", "dt0", "max_steps", "diverge")
        keys += ("diverge_xdot", "singular_tol", "settle_tol", "chunk")
        out = {k: getattr(self, k) for k in keys}
        for k in ("saveat", "x0", "xdot0"):
            out[k] = digest(getattr(self, k))
        return out


class SettingsAttributes:
    """For a config dataclass with a `settings` dict (its model's own settings): each setting is also
    readable as an attribute (`cfg.n_segments` for `cfg.settings["n_segments"]`)."""

    def __getattr__(self, name: str):
        settings = self.__dict__.get("settings", {})
        if name in settings:
            return settings[name]
        raise AttributeError(f"{type(self).__name__!s} has no attribute or setting {name!r}")


@dataclasses.dataclass(frozen=True)
class SweepConfig(SettingsAttributes):
    """A validated sweep: everything the engine needs, nothing it has to check again."""

    name: str
    model: str
    params: dict[str, float]  # the fixed parameters, defaults filled in
    axes: tuple[Axis, ...]
    compute: tuple[str, ...]
    fold_axis: str | None
    fold_samples: int
    max_folds: int
    chunk: int
    output: Path
    plot: PlotSpec
    trajectories: TrajectorySpec | None = None
    #: the model's own settings (declared by the model), by key
    settings: dict[str, Any] = dataclasses.field(default_factory=dict)
    #: what the model's settings add to the fingerprint (`Model.semantic`)
    model_semantic: dict[str, Any] = dataclasses.field(default_factory=dict)
    description: str = ""
    source: str = ""  # the YAML text
    path: Path | None = None
    source_name: str = ""  # where the YAML text came from, as errors name it (the file's path)
    #: `storage: {compress: true}`: pack the result once complete (how it is stored: not semantic)
    compress: bool = False

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(a.num for a in self.axes)

    @property
    def size(self) -> int:
        return int(np.prod(self.shape, dtype=np.int64))

    @property
    def axis_names(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.axes)

    def semantic(self) -> dict:
        """What determines the numbers in the result (not its name, output path or plot style)."""
        return {
            "model": self.model,
            "params": {k: float(v) for k, v in sorted(self.params.items())},
            "axes": [{"name": a.name, "num": a.num, "sha256": digest(a.values)} for a in self.axes],
            "compute": sorted(self.compute),
            "fold_axis": self.fold_axis,
            "fold_samples": self.fold_samples if "folds" in self.compute else None,
            "max_folds": self.max_folds if "folds" in self.compute else None,
            "chunk": self.chunk,
            "trajectories": self.trajectories.semantic() if self.trajectories else None,
            **self.model_semantic,
        }

    def fingerprint(self) -> str:
        return hashlib.sha256(json.dumps(self.semantic(), sort_keys=True).encode()).hexdigest()
