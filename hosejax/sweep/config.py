"""Sweep configs: YAML read with `yaml.safe_load`, validated completely before anything runs.

Every mistake raises `ConfigError` whose message names the file, the line (where the YAML has one), the
key, what was expected and what was found, e.g.::

    configs/fig3_6.yaml:7: grid.xi.num: expected a whole number >= 1, got 0

Numbers written like ``1e-8`` (which YAML 1.1 reads as a string) are accepted as numbers.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
from pathlib import Path

import numpy as np
import yaml

from hosejax.models.registry import MODELS
from hosejax.models.tube3.params import PARAMETER_INFO, ParameterError

__all__ = [
    "ConfigError",
    "Axis",
    "PlotSpec",
    "SweepConfig",
    "load_config",
    "parse_config",
    "MODELS",
    "COMPUTE_KINDS",
    "DEFAULT_CHUNK",
]

#: what a sweep can compute (which kinds a model allows: hosejax.models.registry)
COMPUTE_KINDS = ("equilibria", "stability", "folds", "trajectories", "integrate")
#: the time-stepping schemes of thesis §1, per model
SCHEMES = {
    "oscillator": ("variational", "euler", "rk4", "del", "midpoint", "trapezoid"),
    "circle": ("polar", "euler", "rk4", "del", "midpoint", "trapezoid"),
}
DEFAULT_SCHEMES = {"oscillator": ("variational", "euler"), "circle": ("polar", "rk4")}
INTEGRATE_KEYS = (
    "h",
    "steps",
    "save_every",
    "schemes",
    "x0",
    "v0",
    "theta0",
    "omega0",
    "tol",
    "max_iterations",
    "rolling_window",
)
PLOT_KINDS = (
    "vi",
    "vi_trajectory",
    "vi_energy",
    "trajectories",
    "equilibria",
    "equilibria_stability",
    "equilibrium_surface",
    "stability_surface",
    "slices",
)
DEFAULT_CHUNK = 262_144
DEFAULT_FOLD_SAMPLES = 1024
DEFAULT_MAX_FOLDS = 4
TOP_KEYS = (
    "name",
    "description",
    "model",
    "params",
    "grid",
    "compute",
    "fold_axis",
    "fold_samples",
    "max_folds",
    "chunk",
    "output",
    "plot",
    "trajectories",
    "integrate",
    "n_segments",
    "mu_closure",
    "search",
    "study",
    "scalings",
    "n_joints",
    "e",
    "critical_flow",
    "limit_cycle",
)
CYCLE_KEYS = ("t1", "samples", "amplitude0", "rtol", "settle_tol")
FLOW_KEYS = ("u_max", "samples", "max_crossings")
SCALINGS = ("fixed_h", "fixed_length")
SEARCH_KEYS = ("box", "starts", "method", "max_iterations", "ftol", "xtol", "max_roots")
#: diffrax solvers a trajectories block may name (explicit and implicit ODE solvers)
SOLVERS = (
    "Tsit5",
    "Dopri5",
    "Dopri8",
    "Bosh3",
    "Heun",
    "Midpoint",
    "Ralston",
    "Euler",
    "ImplicitEuler",
    "Kvaerno3",
    "Kvaerno4",
    "Kvaerno5",
)
ADAPTIVE_SOLVERS = (
    "Tsit5",
    "Dopri5",
    "Dopri8",
    "Bosh3",
    "Heun",
    "Midpoint",
    "Ralston",
    "Kvaerno3",
    "Kvaerno4",
    "Kvaerno5",
)
TRAJECTORY_KEYS = (
    "t0",
    "t1",
    "saveat",
    "x0",
    "xdot0",
    "rtol",
    "atol",
    "solver",
    "dt0",
    "max_steps",
    "diverge",
    "diverge_xdot",
    "singular_tol",
    "settle_tol",
    "chunk",
)
_NAME_RE = re.compile(r"^[A-Za-z0-9_.-]+$")


class ConfigError(ValueError):
    """A config that cannot run; the message names the file, line and key and what to fix."""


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
    """The `trajectories:` block: an ensemble of time integrations of (3.38), time tau = t/T."""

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
    singular_tol: float  # (A + 1 + beta Z x)/(A + 1) below this: status 2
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
        out = {
            k: getattr(self, k)
            for k in (
                "t0",
                "t1",
                "rtol",
                "atol",
                "solver",
                "dt0",
                "max_steps",
                "diverge",
                "diverge_xdot",
                "singular_tol",
                "settle_tol",
                "chunk",
            )
        }
        for k in ("saveat", "x0", "xdot0"):
            out[k] = hashlib.sha256(np.ascontiguousarray(getattr(self, k)).tobytes()).hexdigest()
        return out


@dataclasses.dataclass(frozen=True)
class IntegrateSpec:
    """The `integrate:` block of a §1 model: fixed-step schemes from one initial condition."""

    h: float
    steps: int
    save_every: int
    schemes: tuple[str, ...]
    x0: float  # oscillator: position; circle: unused
    v0: float  # oscillator: velocity
    theta0: float  # circle: angle of the start (x, y) = (cos theta0, sin theta0)
    omega0: float  # circle: angular velocity at the start
    tol: float  # Newton tolerance of the general stepper
    max_iterations: int
    rolling_window: int  # for the energy plots (Fig 1.6b: 100)

    @property
    def saved(self) -> int:
        return self.steps // self.save_every + 1

    def semantic(self) -> dict:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class FlowSpec:
    """Where the critical flow velocity is looked for: u in (0, u_max], `samples` values, then bisection."""

    u_max: float = 20.0
    samples: int = 200
    max_crossings: int = 4


@dataclasses.dataclass(frozen=True)
class CycleSpec:
    """Nonlinear runs of the articulated pipe from near the straight state (`compute: [limit_cycle]`)."""

    t1: float = 300.0
    samples: int = 3001
    amplitude0: float = 1e-3
    rtol: float = 1e-8
    settle_tol: float = 1e-3


@dataclasses.dataclass(frozen=True)
class SweepConfig:
    """A validated sweep: everything the engine needs, nothing it has to check again."""

    name: str
    model: str
    params: dict[str, float]  # the fixed parameters, thesis defaults filled in
    axes: tuple[Axis, ...]
    compute: tuple[str, ...]
    fold_axis: str | None
    fold_samples: int
    max_folds: int
    chunk: int
    output: Path
    plot: PlotSpec
    trajectories: TrajectorySpec | None = None
    integrate: IntegrateSpec | None = None
    n_segments: int | None = None  # mpoint
    mu_closure: str = "uniform"  # mpoint
    search: object = None  # mpoint: hosejax.numerics.roots.Search
    n_joints: int | None = None  # articulated
    e: float = 0.5  # articulated: the last tube's length in units of l
    flow: FlowSpec | None = None  # articulated: the u range of the critical-flow search
    cycle: CycleSpec | None = None  # articulated: nonlinear runs (limit cycles)
    study: str | None = None  # "refinement": n_segments is a list
    n_segments_list: tuple[int, ...] = ()
    scalings: tuple[str, ...] = ()
    description: str = ""
    source: str = ""  # the YAML text
    path: Path | None = None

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
            "axes": [
                {
                    "name": a.name,
                    "num": a.num,
                    "sha256": hashlib.sha256(np.ascontiguousarray(a.values).tobytes()).hexdigest(),
                }
                for a in self.axes
            ],
            "compute": sorted(self.compute),
            "fold_axis": self.fold_axis,
            "fold_samples": self.fold_samples if "folds" in self.compute else None,
            "max_folds": self.max_folds if "folds" in self.compute else None,
            "chunk": self.chunk,
            "trajectories": self.trajectories.semantic() if self.trajectories else None,
            "integrate": self.integrate.semantic() if self.integrate else None,
            "mpoint": {
                "n_segments": self.n_segments,
                "mu_closure": self.mu_closure,
                "search": dataclasses.asdict(self.search),
            }
            if self.model == "mpoint"
            else None,
            "articulated": {
                "n_joints": self.n_joints,
                "e": self.e,
                "flow": dataclasses.asdict(self.flow) if self.flow else None,
                "cycle": dataclasses.asdict(self.cycle) if self.cycle else None,
            }
            if self.model == "articulated"
            else None,
        }

    def fingerprint(self) -> str:
        return hashlib.sha256(json.dumps(self.semantic(), sort_keys=True).encode()).hexdigest()


# ---- YAML with line numbers ------------------------------------------------------------------


def _line_map(text: str) -> dict[tuple, int]:
    """Map key paths, e.g. ('grid', 'xi', 'num'), to 1-based line numbers of their values."""
    lines: dict[tuple, int] = {}
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError:
        return lines

    def walk(node, path):
        lines.setdefault(path, node.start_mark.line + 1)
        if isinstance(node, yaml.MappingNode):
            for key_node, value_node in node.value:
                key = key_node.value
                lines[(*path, key)] = key_node.start_mark.line + 1
                walk(value_node, (*path, key))
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                walk(item, (*path, i))

    if root is not None:
        walk(root, ())
    return lines


class _Context:
    def __init__(self, source: str, text: str):
        self.source = source
        self.lines = _line_map(text)

    def error(self, path: tuple, message: str) -> ConfigError:
        line = None
        for k in range(len(path), -1, -1):
            if path[:k] in self.lines:
                line = self.lines[path[:k]]
                break
        where = f"{self.source}:{line}" if line else self.source
        key = ".".join(str(p) for p in path) if path else "(top level)"
        return ConfigError(f"{where}: {key}: {message}")


def _got(value) -> str:
    return (
        f"got {value!r}" if not isinstance(value, dict | list) else f"got a {type(value).__name__}"
    )


def _number(ctx, path, value) -> float:
    if isinstance(value, bool) or value is None:
        raise ctx.error(path, f"expected a number, {_got(value)}")
    if isinstance(value, int | float):
        out = float(value)
    elif isinstance(value, str):
        try:
            out = float(value.strip())  # YAML 1.1 reads 1e-8 as a string
        except ValueError:
            raise ctx.error(path, f"expected a number, {_got(value)}") from None
    else:
        raise ctx.error(path, f"expected a number, {_got(value)}")
    if not math.isfinite(out):
        raise ctx.error(path, f"expected a finite number, {_got(value)}")
    return out


def _whole(ctx, path, value, minimum: int) -> int:
    out = _number(ctx, path, value)
    if out != int(out) or out < minimum:
        raise ctx.error(path, f"expected a whole number >= {minimum}, {_got(value)}")
    return int(out)


def _string(ctx, path, value) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ctx.error(path, f"expected a non-empty string, {_got(value)}")
    return value.strip()


def _mapping(ctx, path, value, allowed: tuple[str, ...] | None = None) -> dict:
    if not isinstance(value, dict):
        raise ctx.error(path, f"expected a mapping (key: value lines), {_got(value)}")
    for key in value:
        if not isinstance(key, str):
            raise ctx.error(path, f"keys must be names, got {key!r}")
        if allowed is not None and key not in allowed:
            raise ctx.error(
                (*path, key), f"unknown key; the keys allowed here are: {', '.join(allowed)}"
            )
    return value


def _parse_axis(ctx, name: str, spec, path=None, ordered: bool = True, check=None) -> Axis:
    path = ("grid", name) if path is None else path
    if isinstance(spec, list):
        spec = {"values": spec}
    spec = _mapping(ctx, path, spec, ("start", "stop", "num", "spacing", "values"))
    if "values" in spec:
        extra = sorted(set(spec) - {"values"})
        if extra:
            raise ctx.error(
                (*path, extra[0]), "give either values: [...] or start/stop/num, not both"
            )
        raw = spec["values"]
        if not isinstance(raw, list) or not raw:
            raise ctx.error((*path, "values"), f"expected a non-empty list of numbers, {_got(raw)}")
        values = np.array([_number(ctx, (*path, "values", i), v) for i, v in enumerate(raw)])
        if ordered and len(values) > 1 and not np.all(np.diff(values) > 0):
            raise ctx.error((*path, "values"), "values must be strictly increasing")
        axis = Axis(name, values, "values")
    else:
        for key in ("start", "stop", "num"):
            if key not in spec:
                raise ctx.error(path, f"missing key {key!r} (an axis is start/stop/num or values)")
        start = _number(ctx, (*path, "start"), spec["start"])
        stop = _number(ctx, (*path, "stop"), spec["stop"])
        num = _whole(ctx, (*path, "num"), spec["num"], 1)
        spacing = spec.get("spacing", "linear")
        if spacing not in ("linear", "log"):
            raise ctx.error((*path, "spacing"), f"expected 'linear' or 'log', {_got(spacing)}")
        if num > 1 and ordered and not start < stop:
            raise ctx.error((*path, "stop"), f"expected stop > start ({start:g}), got {stop:g}")
        if num > 1 and start == stop:
            raise ctx.error((*path, "stop"), f"expected stop != start, got {stop:g} twice")
        if num == 1 and start != stop:
            raise ctx.error((*path, "num"), "num: 1 needs start == stop (or use values: [v])")
        if spacing == "log":
            if start <= 0:
                raise ctx.error((*path, "start"), f"log spacing needs start > 0, got {start:g}")
            values = np.geomspace(start, stop, num)
        else:
            values = np.linspace(start, stop, num)
        values[0], values[-1] = start, stop
        axis = Axis(name, values, spacing)
    if check is not None:
        try:
            check(name, axis.values)
        except ParameterError as err:
            raise ctx.error(path, f"a value leaves the parameter's valid range: {err}") from None
    return axis


def _positive(ctx, path, value) -> float:
    out = _number(ctx, path, value)
    if out <= 0:
        raise ctx.error(path, f"expected a number > 0, {_got(value)}")
    return out


def _parse_integrate(ctx, data, model: str) -> IntegrateSpec:
    path = ("integrate",)
    block = _mapping(ctx, path, data, INTEGRATE_KEYS)
    for key in ("h", "steps"):
        if key not in block:
            raise ctx.error(path, f"missing key {key!r} (the step size and the number of steps)")
    steps = _whole(ctx, (*path, "steps"), block["steps"], 1)
    save_every = _whole(ctx, (*path, "save_every"), block.get("save_every", 1), 1)
    if steps % save_every:
        raise ctx.error((*path, "save_every"), f"must divide steps ({steps}), got {save_every}")
    schemes_in = block.get("schemes", list(DEFAULT_SCHEMES[model]))
    if isinstance(schemes_in, str):
        schemes_in = [schemes_in]
    if not isinstance(schemes_in, list) or not schemes_in:
        raise ctx.error((*path, "schemes"), f"expected a list of scheme names, {_got(schemes_in)}")
    schemes = []
    for i, name in enumerate(schemes_in):
        if name not in SCHEMES[model]:
            raise ctx.error(
                (*path, "schemes", i),
                f"unknown scheme {name!r} for {model}; the schemes are: {', '.join(SCHEMES[model])}",
            )
        if name not in schemes:
            schemes.append(name)
    allowed_ic = ("x0", "v0") if model == "oscillator" else ("theta0", "omega0")
    for key in ("x0", "v0", "theta0", "omega0"):
        if key in block and key not in allowed_ic:
            raise ctx.error(
                (*path, key), f"not an initial condition of {model}; use {' and '.join(allowed_ic)}"
            )
    return IntegrateSpec(
        h=_positive(ctx, (*path, "h"), block["h"]),
        steps=steps,
        save_every=save_every,
        schemes=tuple(schemes),
        x0=_number(ctx, (*path, "x0"), block.get("x0", 0.0)),
        v0=_number(ctx, (*path, "v0"), block.get("v0", 1.0)),
        theta0=_number(ctx, (*path, "theta0"), block.get("theta0", 0.0)),
        omega0=_number(ctx, (*path, "omega0"), block.get("omega0", 1.0)),
        tol=_positive(ctx, (*path, "tol"), block.get("tol", 1e-12)),
        max_iterations=_whole(ctx, (*path, "max_iterations"), block.get("max_iterations", 20), 1),
        rolling_window=_whole(ctx, (*path, "rolling_window"), block.get("rolling_window", 100), 1),
    )


def _parse_search(ctx, data):
    from hosejax.numerics.roots import Search

    path = ("search",)
    block = _mapping(ctx, path, data or {}, SEARCH_KEYS)
    method = block.get("method", "halton")
    if method not in ("halton", "grid"):
        raise ctx.error((*path, "method"), f"expected 'halton' or 'grid', {_got(method)}")
    return Search(
        box=_positive(ctx, (*path, "box"), block.get("box", 12.0)),
        starts=_whole(ctx, (*path, "starts"), block.get("starts", 256), 1),
        method=method,
        max_iterations=_whole(ctx, (*path, "max_iterations"), block.get("max_iterations", 40), 1),
        ftol=_positive(ctx, (*path, "ftol"), block.get("ftol", 1e-10)),
        xtol=_positive(ctx, (*path, "xtol"), block.get("xtol", 1e-6)),
        max_roots=_whole(ctx, (*path, "max_roots"), block.get("max_roots", 16), 1),
    )


def _parse_trajectories(ctx, data) -> TrajectorySpec:
    path = ("trajectories",)
    block = _mapping(ctx, path, data, TRAJECTORY_KEYS)
    if "t1" not in block:
        raise ctx.error(path, "missing key 't1' (the end time, in tau = t/T)")
    t0 = _number(ctx, (*path, "t0"), block.get("t0", 0.0))
    t1 = _number(ctx, (*path, "t1"), block["t1"])
    if not t1 > t0:
        raise ctx.error((*path, "t1"), f"expected t1 > t0 ({t0:g}), got {t1:g}")
    saveat_in = _mapping(ctx, (*path, "saveat"), block.get("saveat", {"num": 201}), ("num",))
    num = _whole(ctx, (*path, "saveat", "num"), saveat_in.get("num", 201), 2)
    saveat = np.linspace(t0, t1, num)
    axes = {}
    for key in ("x0", "xdot0"):
        spec = block.get(key, {"values": [0.0]})
        axes[key] = _parse_axis(ctx, key, spec, path=(*path, key), ordered=False).values
    solver = _string(ctx, (*path, "solver"), block.get("solver", "Tsit5"))
    if solver not in SOLVERS:
        raise ctx.error(
            (*path, "solver"), f"unknown solver {solver!r}; the solvers are: {', '.join(SOLVERS)}"
        )
    dt0 = _positive(ctx, (*path, "dt0"), block["dt0"]) if "dt0" in block else None
    if solver not in ADAPTIVE_SOLVERS and dt0 is None:
        raise ctx.error((*path, "solver"), f"{solver} has no error estimate: give a fixed step dt0")
    return TrajectorySpec(
        t0=t0,
        t1=t1,
        saveat=saveat,
        x0=axes["x0"],
        xdot0=axes["xdot0"],
        rtol=_positive(ctx, (*path, "rtol"), block.get("rtol", 1e-8)),
        atol=_positive(ctx, (*path, "atol"), block.get("atol", 1e-8)),
        solver=solver,
        dt0=dt0,
        max_steps=_whole(ctx, (*path, "max_steps"), block.get("max_steps", 16384), 1),
        diverge=_positive(ctx, (*path, "diverge"), block.get("diverge", 1e3)),
        diverge_xdot=_positive(ctx, (*path, "diverge_xdot"), block.get("diverge_xdot", 1e4)),
        singular_tol=_positive(ctx, (*path, "singular_tol"), block.get("singular_tol", 1e-3)),
        settle_tol=_positive(ctx, (*path, "settle_tol"), block.get("settle_tol", 1e-3)),
        chunk=_whole(ctx, (*path, "chunk"), block.get("chunk", 1024), 1),
    )


def parse_params(ctx, data: dict, info) -> dict[str, float]:
    """The `params:` block: fixed values of the model's parameters, each checked against its range."""
    fixed: dict[str, float] = {}
    for key, value in _mapping(ctx, ("params",), data.get("params") or {}).items():
        if key not in info.parameters:
            raise ctx.error(
                ("params", key),
                f"not a parameter of {info.name}; the parameters are: {', '.join(info.names)}",
            )
        fixed[key] = _number(ctx, ("params", key), value)
        try:
            info.check(key, fixed[key])
        except ParameterError as err:
            raise ctx.error(("params", key), str(err)) from None
    return fixed


def parse_config(text: str, source: str = "<config>", path: Path | None = None) -> SweepConfig:
    """Validate a config given as YAML text; raise `ConfigError` naming the first problem found."""
    ctx = _Context(source, text)
    data = load_yaml(text, source)
    if data is None:
        raise ConfigError(f"{source}: the file is empty; a config needs at least model and grid")
    data = _mapping(ctx, (), data, TOP_KEYS)

    if "model" not in data:
        raise ctx.error((), "missing required key 'model'")
    model = _string(ctx, ("model",), data["model"])
    if model not in MODELS:
        raise ctx.error(("model",), f"unknown model {model!r}; the models are: {', '.join(MODELS)}")
    info = MODELS[model]
    names = info.names
    grid_optional = model != "tube3" or "trajectories" in (data.get("compute") or [])
    if "grid" not in data and not grid_optional:
        raise ctx.error((), "missing required key 'grid'")

    default_name = Path(source).stem if path is not None else "sweep"
    name = _string(ctx, ("name",), data["name"]) if "name" in data else default_name
    if not _NAME_RE.match(name):
        raise ctx.error(("name",), f"use letters, digits, '_', '-' or '.', {_got(name)}")
    description = (
        _string(ctx, ("description",), data["description"]) if "description" in data else ""
    )

    fixed = parse_params(ctx, data, info)

    grid_in = _mapping(ctx, ("grid",), data.get("grid") or {})
    if not grid_in and not grid_optional:
        raise ctx.error(
            ("grid",), "expected at least one axis, e.g. u0: {start: 0.01, stop: 1, num: 100}"
        )
    axes = []
    for key, spec in grid_in.items():
        if key not in names:
            raise ctx.error(
                ("grid", key),
                f"not a parameter of {model}, so it cannot be an axis; the parameters are: {', '.join(names)}",
            )
        if key in fixed:
            raise ctx.error(
                ("grid", key), f"{key} is also fixed under params; keep only one of the two"
            )
        axes.append(_parse_axis(ctx, key, spec, check=info.check))
    axis_names = tuple(a.name for a in axes)

    compute_in = data.get("compute", list(info.default_compute))
    if isinstance(compute_in, str):
        compute_in = [compute_in]
    if not isinstance(compute_in, list) or not compute_in:
        raise ctx.error(
            ("compute",), f"expected a list such as [equilibria, stability], {_got(compute_in)}"
        )
    compute = []
    for i, kind in enumerate(compute_in):
        if kind not in info.compute:
            raise ctx.error(
                ("compute", i),
                f"unknown kind {kind!r} for {model}; the kinds are: {', '.join(info.compute)}",
            )
        if kind not in compute:
            compute.append(kind)
    if "stability" in compute and "equilibria" not in compute and "equilibria" in info.compute:
        compute.insert(0, "equilibria")  # stability is of the equilibria: store them too
    trajectories = None
    if "trajectories" in compute:
        if "trajectories" not in data:
            raise ctx.error(
                ("compute",), "compute includes trajectories: add a trajectories: block with t1"
            )
        trajectories = _parse_trajectories(ctx, data["trajectories"])
    elif "trajectories" in data:
        raise ctx.error(("trajectories",), "a trajectories block needs trajectories in compute")
    integrate = None
    if "integrate" in compute:
        if "integrate" not in data:
            raise ctx.error(
                ("compute",), "compute includes integrate: add an integrate: block with h and steps"
            )
        integrate = _parse_integrate(ctx, data["integrate"], model)
    elif "integrate" in data:
        raise ctx.error(
            ("integrate",),
            f"an integrate block is for the models oscillator and circle, not {model}",
        )

    fold_axis = None
    if "fold_axis" in data:
        fold_axis = _string(ctx, ("fold_axis",), data["fold_axis"])
        if fold_axis not in axis_names:
            raise ctx.error(
                ("fold_axis",),
                f"{fold_axis!r} is not swept; choose one of the grid axes: {', '.join(axis_names)}",
            )
        if "folds" not in compute:
            raise ctx.error(("fold_axis",), "fold_axis is set but compute does not include folds")
    elif "folds" in compute:
        if len(axes) == 1:
            fold_axis = axis_names[0]
        else:
            raise ctx.error(
                ("compute",),
                f"folds need fold_axis: one of the grid axes ({', '.join(axis_names)})",
            )
    if fold_axis is not None and next(a for a in axes if a.name == fold_axis).num < 2:
        raise ctx.error(("grid", fold_axis), "the fold axis needs at least 2 values")

    fold_samples = DEFAULT_FOLD_SAMPLES
    if "fold_samples" in data:
        fold_samples = _whole(ctx, ("fold_samples",), data["fold_samples"], 2)
    max_folds = DEFAULT_MAX_FOLDS
    if "max_folds" in data:
        max_folds = _whole(ctx, ("max_folds",), data["max_folds"], 1)
    chunk = DEFAULT_CHUNK
    if "chunk" in data:
        chunk = _whole(ctx, ("chunk",), data["chunk"], 1)

    output = (
        Path(_string(ctx, ("output",), data["output"]))
        if "output" in data
        else Path("sweeps") / f"{name}.h5"
    )

    plot = PlotSpec()
    if "plot" in data:
        plot_in = _mapping(ctx, ("plot",), data["plot"], ("kind", "branches", "title"))
        kind = plot_in.get("kind")
        if kind is not None and kind not in PLOT_KINDS:
            raise ctx.error(
                ("plot", "kind"),
                f"unknown plot kind {kind!r}; the kinds are: {', '.join(PLOT_KINDS)}",
            )
        branches = plot_in.get("branches")
        if branches is not None:
            if not isinstance(branches, list) or not branches:
                raise ctx.error(
                    ("plot", "branches"), f"expected a list of branch numbers, {_got(branches)}"
                )
            branches = tuple(
                _whole(ctx, ("plot", "branches", i), b, 0) for i, b in enumerate(branches)
            )
        title = _string(ctx, ("plot", "title"), plot_in["title"]) if "title" in plot_in else None
        plot = PlotSpec(kind, branches, title)

    n_segments, mu_closure, search = None, "uniform", None
    study, n_list, scalings = None, (), ()
    if "study" in data:
        study = data["study"]
        if study != "refinement":
            raise ctx.error(("study",), f"the only study is 'refinement', {_got(study)}")
        if model != "mpoint":
            raise ctx.error(("study",), "the refinement study is of model mpoint")
        raw = data.get("n_segments")
        if not isinstance(raw, list) or not raw:
            raise ctx.error(
                ("n_segments",), f"the refinement study needs a list of segment counts, {_got(raw)}"
            )
        n_list = tuple(_whole(ctx, ("n_segments", i), v, 2) for i, v in enumerate(raw))
        if len(set(n_list)) != len(n_list) or list(n_list) != sorted(n_list):
            raise ctx.error(("n_segments",), "the segment counts must be increasing")
        if len(axes) != 1:
            raise ctx.error(("grid",), "the refinement study needs exactly one grid axis (e.g. u0)")
        sc = data.get("scalings", list(SCALINGS))
        if not isinstance(sc, list) or not sc or any(v not in SCALINGS for v in sc):
            raise ctx.error(
                ("scalings",), f"expected a list from {', '.join(SCALINGS)}, {_got(sc)}"
            )
        scalings = tuple(sc)
        if "h" in axis_names:
            raise ctx.error(
                ("grid",),
                "h is set by the scaling in the refinement study; sweep another parameter",
            )
        data = {**data, "n_segments": n_list[0]}
    elif "scalings" in data:
        raise ctx.error(("scalings",), "scalings belong to study: refinement")
    if model == "mpoint":
        if "n_segments" not in data:
            raise ctx.error((), "model mpoint needs n_segments (a whole number >= 2)")
        n_segments = _whole(ctx, ("n_segments",), data["n_segments"], 2)
        mu_closure = data.get("mu_closure", "uniform")
        if mu_closure not in ("uniform", "momentum"):
            raise ctx.error(
                ("mu_closure",), f"expected 'uniform' or 'momentum', {_got(mu_closure)}"
            )
        search = _parse_search(ctx, data.get("search"))
        if search.method == "halton" and max((n_segments, *n_list)) - 1 > 44:
            raise ctx.error(
                ("n_segments",), "halton starts support up to 45 segments; use search.method: grid"
            )
    else:
        for key in ("n_segments", "mu_closure", "search", "study"):
            if key in data:
                raise ctx.error((key,), f"{key} is a setting of model mpoint, not {model}")
    n_joints, e, flow, cycle = None, 0.5, None, None
    if model == "articulated":
        n_joints = _whole(ctx, ("n_joints",), data.get("n_joints", 8), 1)
        e = _positive(ctx, ("e",), data.get("e", 0.5))
        if e > 1:
            raise ctx.error(
                ("e",), f"the last tube's length in units of l must be in (0, 1], got {e:g}"
            )
        block = _mapping(ctx, ("critical_flow",), data.get("critical_flow") or {}, FLOW_KEYS)
        flow = FlowSpec(
            _positive(ctx, ("critical_flow", "u_max"), block.get("u_max", 20.0)),
            _whole(ctx, ("critical_flow", "samples"), block.get("samples", 200), 3),
            _whole(ctx, ("critical_flow", "max_crossings"), block.get("max_crossings", 4), 1),
        )
        if "limit_cycle" in compute:
            block = _mapping(ctx, ("limit_cycle",), data.get("limit_cycle") or {}, CYCLE_KEYS)
            cycle = CycleSpec(
                _positive(ctx, ("limit_cycle", "t1"), block.get("t1", 300.0)),
                _whole(ctx, ("limit_cycle", "samples"), block.get("samples", 3001), 16),
                _positive(ctx, ("limit_cycle", "amplitude0"), block.get("amplitude0", 1e-3)),
                _positive(ctx, ("limit_cycle", "rtol"), block.get("rtol", 1e-8)),
                _positive(ctx, ("limit_cycle", "settle_tol"), block.get("settle_tol", 1e-3)),
            )
        elif "limit_cycle" in data:
            raise ctx.error(("limit_cycle",), "a limit_cycle block needs limit_cycle in compute")
        for a in axes:
            if a.name == "beta" and np.any(np.asarray(a.values) > 1):
                raise ctx.error(("grid", "beta"), "the mass ratio beta = M/(M+m) must be <= 1")
        if fixed.get("beta", 0.2) > 1:
            raise ctx.error(("params", "beta"), "the mass ratio beta = M/(M+m) must be <= 1")
    else:
        for key in ("n_joints", "e", "critical_flow", "limit_cycle"):
            if key in data:
                raise ctx.error((key,), f"{key} is a setting of model articulated, not {model}")
    params = {k: float(info.defaults[k]) for k in names if k not in axis_names}
    params.update(fixed)
    return SweepConfig(
        name=name,
        model=model,
        params=params,
        axes=tuple(axes),
        compute=tuple(compute),
        fold_axis=fold_axis,
        fold_samples=fold_samples,
        max_folds=max_folds,
        chunk=chunk,
        output=output,
        plot=plot,
        trajectories=trajectories,
        integrate=integrate,
        n_segments=n_segments,
        mu_closure=mu_closure,
        search=search,
        study=study,
        n_segments_list=n_list,
        scalings=scalings,
        n_joints=n_joints,
        e=e,
        flow=flow,
        cycle=cycle,
        description=description,
        source=text,
        path=path,
    )


def read_config_text(path: Path, what: str = "a YAML config (see configs/)") -> str:
    """The text of a config file; a missing, unreadable or non-text file raises `ConfigError`."""
    try:
        return Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file; give the path of {what}") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a folder, not a config file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"{path}: cannot read it ({err})") from None


def load_yaml(text: str, source: str):
    """The YAML document in `text`; a syntax error raises `ConfigError` naming the line."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f"{source}:{mark.line + 1}" if mark is not None else source
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise ConfigError(f"{where}: not valid YAML: {problem}") from None


def load_config(path: str | Path) -> SweepConfig:
    """Read and validate a config file; unreadable files raise `ConfigError` too."""
    path = Path(path)
    return parse_config(read_config_text(path), source=str(path), path=path)


def units(name: str) -> str:
    return PARAMETER_INFO[name][1]


def long_name(name: str) -> str:
    return PARAMETER_INFO[name][0]
