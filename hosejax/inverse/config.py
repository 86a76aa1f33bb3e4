"""The YAML schema of `hosejax fit`, validated like the sweep configs (one line naming the problem)."""

from __future__ import annotations

import csv
import dataclasses
import math
from pathlib import Path

import numpy as np

from hosejax.errors import ConfigError, ParameterError
from hosejax.models import MODELS
from hosejax.settings import Reader, load_yaml, read_config_text, read_settings
from hosejax.settings import got as _got
from hosejax.spec import SettingsAttributes
from hosejax.sweep.config import parse_params

__all__ = ["FitConfig", "Free", "Target", "DataSpec", "OptimizerSpec", "load_fit", "parse_fit"]

TOP_KEYS = (
    "name",
    "description",
    "model",
    "params",
    "free",
    "target_fold",
    "target_stability",
    "data",
    "optimizer",
    "polish",
    "output",
)
OPTIMIZERS = ("adam", "adamw", "sgd", "rmsprop", "adabelief", "lbfgs")


@dataclasses.dataclass(frozen=True)
class Free:
    """A parameter to fit, kept in [lo, hi] by a reparameterization (None: unbounded on that side)."""

    name: str
    init: float
    lo: float | None = None
    hi: float | None = None


@dataclasses.dataclass(frozen=True)
class Target:
    """Put a fold or a stability threshold of the model at `value` of `axis`."""

    kind: str  # "fold" or "stability"
    axis: str
    value: float
    search: tuple[float, float]  # where the event is looked for at the initial parameters
    equilibrium: str = "zero"  # stability: the straight tube x = 0 ("zero") or another ("other")
    tol: float = 1e-10

    def describe(self) -> str:
        what = "fold" if self.kind == "fold" else "stability change"
        return f"{what} at {self.axis} = {self.value:g}"


@dataclasses.dataclass(frozen=True)
class DataSpec:
    """Measured equilibria: parameter columns (one value per row) and positions x (or x1..xd)."""

    path: Path
    columns: tuple[str, ...]  # the parameter columns
    params: np.ndarray  # (rows, len(columns))
    positions: np.ndarray  # (rows, dof)
    sigma: np.ndarray | None  # (rows,), the measurement error of each row, if given


@dataclasses.dataclass(frozen=True)
class OptimizerSpec:
    name: str = "adam"
    learning_rate: float = 0.05
    steps: int = 500
    tol: float = 1e-12  # stop when the loss falls below this


@dataclasses.dataclass(frozen=True)
class FitConfig(SettingsAttributes):
    name: str
    description: str
    model: str
    params: dict[str, float]  # the fixed values, thesis defaults for the rest
    free: tuple[Free, ...]
    targets: tuple[Target, ...]
    data: DataSpec | None
    optimizer: OptimizerSpec
    polish: bool
    output: Path
    #: the model's own settings (`Model.fit_settings`), also readable as attributes
    settings: dict = dataclasses.field(default_factory=dict)
    dof: int = 1
    source: str = ""
    path: Path | None = None

    def position_columns(self) -> tuple[str, ...]:
        return ("x",) if self.dof == 1 else tuple(f"x{i + 1}" for i in range(self.dof))


def _free(ctx, info, data) -> tuple[Free, ...]:
    block = ctx.mapping(("free",), data)
    if not block:
        raise ctx.error(("free",), "name at least one parameter to fit")
    out = []
    for name, spec in block.items():
        path = ("free", name)
        if name not in info.parameters:
            raise ctx.error(
                path, f"not a parameter of {info.name}; the parameters are: {', '.join(info.names)}"
            )
        spec = ctx.mapping(path, spec, ("init", "min", "max"))
        if "init" not in spec:
            raise ctx.error(path, "missing required key 'init' (the starting value)")
        init = ctx.number((*path, "init"), spec["init"])
        lo = ctx.number((*path, "min"), spec["min"]) if "min" in spec else None
        hi = ctx.number((*path, "max"), spec["max"]) if "max" in spec else None
        for key, v in (("init", init), ("min", lo), ("max", hi)):
            if v is None:
                continue
            try:
                info.check(name, v)
            except ParameterError as err:
                raise ctx.error((*path, key), str(err)) from None
        if lo is not None and hi is not None and not lo < hi:
            raise ctx.error(path, f"min must be below max, got min {lo:g}, max {hi:g}")
        if (lo is not None and init <= lo) or (hi is not None and init >= hi):
            raise ctx.error(
                (*path, "init"),
                f"must lie strictly inside (min, max), got {init:g} in [{lo}, {hi}]",
            )
        # a parameter that must be > 0 (or >= 0) is kept there even without a min
        bound = info.parameters[name].lower
        if lo is None and bound is not None and math.isfinite(bound):
            lo = bound
        out.append(Free(name, init, lo, hi))
    return tuple(out)


def _targets(ctx, info, data, free_names) -> tuple[Target, ...]:
    out = []
    for key, kind in (("target_fold", "fold"), ("target_stability", "stability")):
        if key not in data:
            continue
        raw = data[key]
        items = raw if isinstance(raw, list) else [raw]
        for i, spec in enumerate(items):
            path = (key, i) if isinstance(raw, list) else (key,)
            allowed = ("axis", "value", "range", "tol") + (
                ("equilibrium",) if kind == "stability" else ()
            )
            spec = ctx.mapping(path, spec, allowed)
            for need in ("axis", "value"):
                if need not in spec:
                    raise ctx.error(path, f"missing required key {need!r}")
            axis = ctx.string((*path, "axis"), spec["axis"])
            if axis not in info.parameters:
                raise ctx.error(
                    (*path, "axis"),
                    f"not a parameter of {info.name}; the parameters are: {', '.join(info.names)}",
                )
            if axis in free_names:
                raise ctx.error(
                    (*path, "axis"), f"{axis} is also a free parameter; it cannot be both"
                )
            value = ctx.number((*path, "value"), spec["value"])
            try:
                info.check(axis, value)
            except ParameterError as err:
                raise ctx.error((*path, "value"), str(err)) from None
            if "range" in spec:
                rng = spec["range"]
                if not isinstance(rng, list) or len(rng) != 2:
                    raise ctx.error((*path, "range"), f"expected [low, high], {_got(rng)}")
                lo, hi = (ctx.number((*path, "range", j), v) for j, v in enumerate(rng))
            elif value > 0:
                lo, hi = value / 4, value * 4
            else:
                raise ctx.error(path, "give range: [low, high] where the event is to be looked for")
            if not lo < hi:
                raise ctx.error((*path, "range"), f"expected low < high, got [{lo:g}, {hi:g}]")
            equilibrium = spec.get("equilibrium", "zero")
            if equilibrium not in ("zero", "other"):
                raise ctx.error(
                    (*path, "equilibrium"),
                    f"expected 'zero' (the straight tube x = 0) or 'other', {_got(equilibrium)}",
                )
            tol = ctx.positive((*path, "tol"), spec.get("tol", 1e-10 * max(1.0, abs(value))))
            out.append(Target(kind, axis, value, (lo, hi), equilibrium, tol))
    return tuple(out)


def _read_data(ctx, path_text, base: Path, info, dof, free_names) -> DataSpec:
    path = Path(path_text)
    if not path.is_absolute() and not path.exists():
        path = base / path
    if not path.exists():
        raise ctx.error(("data",), f"{path_text}: no such file (a CSV with a header row)")
    try:
        with open(path, newline="") as fh:
            rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
    except (OSError, UnicodeDecodeError) as err:
        raise ctx.error(("data",), f"{path}: cannot read it ({err})") from None
    if len(rows) < 2:
        raise ctx.error(("data",), f"{path}: needs a header row and at least one data row")
    header = [h.strip() for h in rows[0]]
    positions = ("x",) if dof == 1 else tuple(f"x{i + 1}" for i in range(dof))
    missing = [c for c in positions if c not in header]
    if missing:
        raise ctx.error(
            ("data",), f"{path}: missing position column(s) {', '.join(missing)} (header: {header})"
        )
    known = set(positions) | {"sigma"} | set(info.parameters)
    unknown = [h for h in header if h not in known]
    if unknown:
        raise ctx.error(
            ("data",),
            f"{path}: unknown column(s) {', '.join(unknown)}; the columns are model parameters, "
            f"{', '.join(positions)} and optionally sigma",
        )
    clash = [h for h in header if h in free_names]
    if clash:
        raise ctx.error(("data",), f"{path}: column {clash[0]} is a free parameter; drop it")
    values = np.empty((len(rows) - 1, len(header)))
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise ctx.error(
                ("data",), f"{path}:{i}: {len(row)} values, the header has {len(header)}"
            )
        for j, text in enumerate(row):
            try:
                values[i - 2, j] = float(text)
            except ValueError:
                raise ctx.error(
                    ("data",), f"{path}:{i}: {header[j]}: not a number: {text!r}"
                ) from None
    if not np.all(np.isfinite(values)):
        raise ctx.error(("data",), f"{path}: every value must be finite")
    columns = tuple(h for h in header if h in info.parameters)
    for c in columns:
        for v in values[:, header.index(c)]:
            try:
                info.check(c, v)
            except ParameterError as err:
                raise ctx.error(("data",), f"{path}: column {c}: {err}") from None
    sigma = values[:, header.index("sigma")] if "sigma" in header else None
    if sigma is not None and not np.all(sigma > 0):
        raise ctx.error(("data",), f"{path}: sigma must be > 0 in every row")
    return DataSpec(
        path,
        columns,
        values[:, [header.index(c) for c in columns]],
        values[:, [header.index(c) for c in positions]],
        sigma,
    )


#: bytes per optimizer step kept in memory (the loss history and its report)
STEP_BYTES = 64


def _check_sizes(ctx, info, settings, optimizer, spec) -> None:
    """The fit's sizes against memory: the loss history of `optimizer.steps`, and the model's
    equilibrium search at every point searched at once (the samples of an event scan, or the data
    rows)."""
    steps = optimizer.steps
    ctx.check_memory(
        ("optimizer", "steps"),
        f"optimizer.steps = {steps:,}",
        (steps + 1) * STEP_BYTES,
        "lower optimizer.steps (a fit stops earlier at optimizer.tol anyway)",
    )
    terms = {k: v for k, v in info.fit_memory(settings).items() if v}
    if not terms:
        return
    points = max(info.scan_samples, len(spec.params) if spec is not None else 0)
    key = max(terms, key=terms.get)
    ctx.check_memory(
        tuple(key.split(".")),
        f"the equilibrium search at {points:,} points at once ({key} = {_value(settings, key):,})",
        points * sum(terms.values()),
        f"lower {key}",
    )


def _value(settings: dict, key: str):
    obj = settings
    for part in key.split("."):
        obj = obj.get(part) if isinstance(obj, dict) else getattr(obj, part, None)
    return obj


def parse_fit(text: str, source: str = "<fit config>", path: Path | None = None) -> FitConfig:
    ctx = Reader(source, text)
    data = load_yaml(text, source)
    if data is None:
        raise ConfigError(
            f"{source}: the file is empty; a fit needs model, free and a target or data"
        )
    data = ctx.mapping((), data)
    fittable = [m for m in MODELS.values() if m.offers("residual")]
    model = ctx.string(("model",), data.get("model", fittable[0].name))
    if model not in [m.name for m in fittable]:
        names = " and ".join(m.name for m in fittable)
        raise ctx.error(("model",), f"fits are for {names}, {_got(model)}")
    info = MODELS[model]
    own = info.fit_settings
    for key in data:
        owners = [
            m.name for m in fittable if m is not info and any(s.key == key for s in m.fit_settings)
        ]
        if key not in TOP_KEYS and owners and not any(s.key == key for s in own):
            raise ctx.error((key,), f"only for model: {' and '.join(owners)}")
    data = ctx.mapping((), data, (*TOP_KEYS, *(s.key for s in own)))
    settings = read_settings(ctx, data, own, ())
    settings = info.check_fit(settings)
    params = {**info.defaults, **parse_params(ctx, data, info)}
    if "free" not in data:
        raise ctx.error((), "missing required key 'free' (the parameters to fit)")
    free = _free(ctx, info, data["free"])
    names = {f.name for f in free}
    both = sorted(names & set(data.get("params") or {}))
    if both:
        raise ctx.error(
            ("free", both[0]), f"{both[0]} is also fixed under params; keep only one of the two"
        )
    targets = _targets(ctx, info, data, names)
    base = path.parent if path is not None else Path(".")
    dof = info.residual(settings).dof
    spec = None
    if "data" in data:
        spec = _read_data(ctx, ctx.string(("data",), data["data"]), base, info, dof, names)
        if spec.positions.size < len(free):
            raise ctx.error(
                ("data",),
                f"{spec.positions.size} measured values cannot determine {len(free)} parameters",
            )
    if not targets and spec is None:
        raise ctx.error(
            (), "give target_fold, target_stability or data: what should the fit match?"
        )
    if targets and spec is not None:
        raise ctx.error(("data",), "give either targets or data, not both")
    opt = ctx.mapping(
        ("optimizer",), data.get("optimizer") or {}, ("name", "learning_rate", "steps", "tol")
    )
    opt_name = opt.get("name", "adam")
    if opt_name not in OPTIMIZERS:
        raise ctx.error(
            ("optimizer", "name"), f"expected one of {', '.join(OPTIMIZERS)}, {_got(opt_name)}"
        )
    optimizer = OptimizerSpec(
        opt_name,
        ctx.positive(
            ("optimizer", "learning_rate"),
            opt.get("learning_rate", 0.05 if opt_name != "lbfgs" else 1.0),
        ),
        ctx.whole(("optimizer", "steps"), opt.get("steps", 500), 0),
        ctx.positive(("optimizer", "tol"), opt.get("tol", 1e-12)),
    )
    _check_sizes(ctx, info, settings, optimizer, spec)
    polish = data.get("polish", True)
    if not isinstance(polish, bool):
        raise ctx.error(("polish",), f"expected true or false, {_got(polish)}")
    default_name = Path(source).stem if path is not None else "fit"
    name = ctx.string(("name",), data["name"]) if "name" in data else default_name
    output = (
        Path(ctx.string(("output",), data["output"]))
        if "output" in data
        else Path("sweeps") / f"{name}.yaml"
    )
    if output.suffix not in (".yaml", ".yml"):
        raise ctx.error(("output",), f"give a file name ending in .yaml, {_got(str(output))}")
    return FitConfig(
        name=name,
        description=str(data.get("description", "")),
        model=model,
        params=params,
        free=free,
        targets=targets,
        data=spec,
        optimizer=optimizer,
        polish=polish,
        output=output,
        settings=settings,
        dof=dof,
        source=text,
        path=path,
    )


def load_fit(path: str | Path) -> FitConfig:
    """Read and validate a fit config (``-``: from standard input; its data files are then found
    from the current folder)."""
    from hosejax.overrides import STDIN, read_stdin_config

    if str(path) == STDIN:
        return parse_fit(read_stdin_config(), "<stdin>", None)
    path = Path(path)
    return parse_fit(
        read_config_text(path, "a fit config (see configs/fit_*.yaml)"), str(path), path
    )
