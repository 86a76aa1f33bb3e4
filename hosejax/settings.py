"""Declared settings and the YAML reader that validates them (with file, line and key in every error).

A model declares its config keys as `Setting`s (type, default, range, documentation); the config reader
validates a model's block from those declarations (`read_settings`), the docs' config reference is
generated from them, and `json_schema` turns them into a JSON Schema fragment. Every mistake raises
`ConfigError` whose message names the file, the line (where the YAML has one), the key, what was
expected and what was found, e.g.::

    configs/fig3_6.yaml:7: grid.xi.num: expected a whole number >= 1, got 0

Numbers written like ``1e-8`` (which YAML 1.1 reads as a string) are accepted as numbers.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from hosejax import limits
from hosejax.errors import ConfigError, ParameterError
from hosejax.spec import Axis

__all__ = [
    "ConfigSizeError",
    "Reader",
    "Setting",
    "REQUIRED",
    "read_settings",
    "json_schema",
    "read_config_text",
    "load_yaml",
    "got",
]


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


#: the default of a setting that must be given
REQUIRED = _Required()


def _line_map(text: str) -> dict[tuple, int]:
    """Map key paths, e.g. ('grid', 'xi', 'num'), to 1-based line numbers of their values."""
    lines: dict[tuple, int] = {}
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError:
        return lines

    seen: set[int] = set()

    def walk(node, path):
        lines.setdefault(path, node.start_mark.line + 1)
        if id(node) in seen:  # an alias: its lines are those of its anchor (no re-walk: no blow-up)
            return
        seen.add(id(node))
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


def got(value) -> str:
    """'got 3' for a scalar, 'got a dict' for a mapping or list (the tail of an error message)."""
    return (
        f"got {value!r}" if not isinstance(value, dict | list) else f"got a {type(value).__name__}"
    )


class ConfigSizeError(ConfigError, limits.SizeError):
    """A size in a config larger than the machine can hold or than a hard limit (exit 2), named by
    file, line and key like every `ConfigError`."""


#: bytes each value of an axis costs while the config is read and laid out (the values, the
#: coordinate's copy, linspace/geomspace temporaries)
AXIS_VALUE_BYTES = 32


class Reader:
    """Reads values out of a YAML document, raising `ConfigError` with the file, line and key."""

    def __init__(self, source: str, text: str, overrides=()):
        self.source = source
        self.lines = _line_map(text)
        #: the command line's KEY=VALUE overrides (`hosejax.overrides`): errors under one name it
        self.overrides = {tuple(o.path): o.text for o in overrides}

    def error(self, path: tuple, message: str) -> ConfigError:
        path = tuple(path)
        key = ".".join(str(p) for p in path) if path else "(top level)"
        for k in range(len(path), 0, -1):  # the value, or a block around it, came from an override
            if path[:k] in self.overrides:
                return ConfigError(
                    f"{self.source}: override {self.overrides[path[:k]]}: {key}: {message}"
                )
        line = None
        for k in range(len(path), -1, -1):
            if path[:k] in self.lines:
                line = self.lines[path[:k]]
                break
        where = f"{self.source}:{line}" if line else self.source
        inside = [t for p, t in self.overrides.items() if p[: len(path)] == path]
        with_overrides = f" (with override {', '.join(inside)})" if inside else ""
        return ConfigError(f"{where}: {key}: {message}{with_overrides}")

    def size_error(self, path: tuple, err: limits.SizeError) -> ConfigSizeError:
        """`err` (a `limits.SizeError`) as a `ConfigSizeError` naming the file, line and key."""
        return ConfigSizeError(str(self.error(path, str(err))))

    def check_memory(self, path: tuple, what: str, nbytes: float, how: str) -> None:
        """`limits.check_memory`, refusing with the file, line and key of `path`."""
        try:
            limits.check_memory(what, nbytes, how)
        except limits.SizeError as err:
            raise self.size_error(path, err) from None

    def check_count(self, path: tuple, what: str, value: int, most: int, how: str) -> None:
        """`limits.check_count`, refusing with the file, line and key of `path`."""
        try:
            limits.check_count(what, value, most, how)
        except limits.SizeError as err:
            raise self.size_error(path, err) from None

    def number(self, path, value) -> float:
        if isinstance(value, bool) or value is None:
            raise self.error(path, f"expected a number, {got(value)}")
        if isinstance(value, int | float):
            out = float(value)
        elif isinstance(value, str):
            try:
                out = float(value.strip())  # YAML 1.1 reads 1e-8 as a string
            except ValueError:
                raise self.error(path, f"expected a number, {got(value)}") from None
        else:
            raise self.error(path, f"expected a number, {got(value)}")
        if not math.isfinite(out):
            raise self.error(path, f"expected a finite number, {got(value)}")
        return out

    def positive(self, path, value) -> float:
        out = self.number(path, value)
        if out <= 0:
            raise self.error(path, f"expected a number > 0, {got(value)}")
        return out

    def whole(self, path, value, minimum: int) -> int:
        out = self.number(path, value)
        if out != int(out) or out < minimum:
            raise self.error(path, f"expected a whole number >= {minimum}, {got(value)}")
        return int(out)

    def string(self, path, value) -> str:
        if not isinstance(value, str) or not value.strip():
            raise self.error(path, f"expected a non-empty string, {got(value)}")
        return value.strip()

    def mapping(self, path, value, allowed: tuple[str, ...] | None = None) -> dict:
        if not isinstance(value, dict):
            raise self.error(path, f"expected a mapping (key: value lines), {got(value)}")
        for key in value:
            if not isinstance(key, str):
                raise self.error(path, f"keys must be names, got {key!r}")
            if allowed is not None and key not in allowed:
                raise self.error(
                    (*path, key), f"unknown key; the keys allowed here are: {', '.join(allowed)}"
                )
        return value

    def axis(self, name: str, spec, path=None, ordered: bool = True, check=None) -> Axis:
        """An axis: `{start, stop, num[, spacing: linear|log]}` or `{values: [...]}` (or a list)."""
        path = ("grid", name) if path is None else path
        if isinstance(spec, list):
            spec = {"values": spec}
        spec = self.mapping(path, spec, ("start", "stop", "num", "spacing", "values"))
        if "values" in spec:
            extra = sorted(set(spec) - {"values"})
            if extra:
                raise self.error(
                    (*path, extra[0]), "give either values: [...] or start/stop/num, not both"
                )
            raw = spec["values"]
            if not isinstance(raw, list) or not raw:
                raise self.error(
                    (*path, "values"), f"expected a non-empty list of numbers, {got(raw)}"
                )
            values = np.array([self.number((*path, "values", i), v) for i, v in enumerate(raw)])
            if ordered and len(values) > 1 and not np.all(np.diff(values) > 0):
                raise self.error((*path, "values"), "values must be strictly increasing")
            axis = Axis(name, values, "values")
        else:
            for key in ("start", "stop", "num"):
                if key not in spec:
                    raise self.error(
                        path, f"missing key {key!r} (an axis is start/stop/num or values)"
                    )
            start = self.number((*path, "start"), spec["start"])
            stop = self.number((*path, "stop"), spec["stop"])
            num = self.whole((*path, "num"), spec["num"], 1)
            key = ".".join(str(p) for p in (*path, "num"))
            self.check_memory(
                (*path, "num"),
                f"{key} = {num:,} values",
                num * AXIS_VALUE_BYTES,
                f"lower {key} or split the axis into several runs (start/stop of each part)",
            )
            spacing = spec.get("spacing", "linear")
            if spacing not in ("linear", "log"):
                raise self.error((*path, "spacing"), f"expected 'linear' or 'log', {got(spacing)}")
            if num > 1 and ordered and not start < stop:
                raise self.error(
                    (*path, "stop"), f"expected stop > start ({start:g}), got {stop:g}"
                )
            if num > 1 and start == stop:
                raise self.error((*path, "stop"), f"expected stop != start, got {stop:g} twice")
            if not math.isfinite(stop - start):
                raise self.error(
                    (*path, "stop"),
                    f"the axis from {start:g} to {stop:g} is wider than float64 can hold; "
                    "narrow it",
                )
            if num == 1 and start != stop:
                raise self.error((*path, "num"), "num: 1 needs start == stop (or use values: [v])")
            if spacing == "log":
                if start <= 0:
                    raise self.error(
                        (*path, "start"), f"log spacing needs start > 0, got {start:g}"
                    )
                values = np.geomspace(start, stop, num)
            else:
                values = np.linspace(start, stop, num)
            values[0], values[-1] = start, stop
            axis = Axis(name, values, spacing)
        if check is not None:
            try:
                check(name, axis.values)
            except ParameterError as err:
                raise self.error(
                    path, f"a value leaves the parameter's valid range: {err}"
                ) from None
        return axis


# ---- declared settings ---------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Setting:
    """One config key of a model: its type, default, valid range and meaning.

    `kind` is one of

    - ``number`` (a finite number, optionally `minimum` < value (`exclusive`) or <= value, and
      value <= `maximum`), ``positive`` (a number > 0), ``whole`` (a whole number >= `minimum`),
    - ``choice`` (one of `choices`), ``whole_list`` (a non-empty increasing list of whole numbers >=
      `minimum`), ``choice_list`` (a non-empty list from `choices`),
    - ``block`` (a mapping of the `fields`, each itself a `Setting`, read into `build(**values)`).

    A ``whole`` setting that sizes arrays may say so: `maximum` is then a hard limit (refused with
    `limits.check_count`'s message) and `bytes_each` the memory each unit costs as soon as the config is
    laid out (coordinates, fixed arrays: refused with `limits.check_memory`'s); `hint` says how to
    split the work ("lower ..." by default). `check_size` applies both (custom `parse`s call it).

    `parse(reader, path, value, settings)` replaces the declarative reading for a block whose rules
    need more than types and ranges (the declared `fields` still document it); `when` names the
    `compute` kind a block belongs to (then it is read only when that kind is computed, and refused
    otherwise).
    """

    key: str
    kind: str
    doc: str
    default: Any = None
    minimum: float | None = None
    maximum: float | None = None
    exclusive: bool = False
    choices: tuple = ()
    fields: tuple[Setting, ...] = ()
    build: Callable | None = None
    parse: Callable | None = None
    when: str | None = None
    unit: str = ""
    bytes_each: int = 0
    hint: str = ""

    def check_size(self, reader: Reader, path: tuple, value: int) -> None:
        """Refuse a count above `maximum` (a hard limit) or whose arrays (`bytes_each` per unit) do
        not fit in memory (`ConfigSizeError`, naming the file, line and key)."""
        key = ".".join(str(p) for p in path)
        how = self.hint or f"lower {key}"
        if self.maximum is not None:
            reader.check_count(path, f"{key}", value, int(self.maximum), how)
        if self.bytes_each:
            reader.check_memory(path, f"{key} = {value:,}", value * self.bytes_each, how)

    def read(self, reader: Reader, path: tuple, value, values: dict | None = None):
        """The validated value of this setting as given in a config (`value`)."""
        if self.parse is not None:
            return self.parse(reader, path, value, values or {})
        k = self.kind
        if k == "number":
            out = reader.number(path, value)
            lo = self.minimum
            if lo is not None and (out <= lo if self.exclusive else out < lo):
                raise reader.error(path, f"expected a number {self.range_text()}, {got(value)}")
            if self.maximum is not None and out > self.maximum:
                raise reader.error(path, f"expected a number {self.range_text()}, {got(value)}")
            return out
        if k == "positive":
            return reader.positive(path, value)
        if k == "whole":
            out = reader.whole(path, value, int(self.minimum or 0))
            self.check_size(reader, path, out)
            return out
        if k == "choice":
            if value not in self.choices:
                quoted = " or ".join(repr(c) for c in self.choices)
                raise reader.error(path, f"expected {quoted}, {got(value)}")
            return value
        if k == "choice_list":
            if isinstance(value, str):
                value = [value]
            if (
                not isinstance(value, list)
                or not value
                or any(v not in self.choices for v in value)
            ):
                raise reader.error(
                    path, f"expected a list from {', '.join(self.choices)}, {got(value)}"
                )
            return tuple(value)
        if k == "whole_list":
            if not isinstance(value, list) or not value:
                raise reader.error(path, f"expected a list of whole numbers, {got(value)}")
            out = tuple(
                reader.whole((*path, i), v, int(self.minimum or 0)) for i, v in enumerate(value)
            )
            if len(set(out)) != len(out) or list(out) != sorted(out):
                raise reader.error(path, "the values must be increasing")
            return out
        if k == "block":
            block = reader.mapping(path, value or {}, tuple(f.key for f in self.fields))
            got_values = {}
            for f in self.fields:
                if f.key in block:
                    got_values[f.key] = f.read(reader, (*path, f.key), block[f.key], got_values)
                elif f.default is REQUIRED:
                    raise reader.error(path, f"missing key {f.key!r} ({f.doc})")
                else:
                    got_values[f.key] = f.default
            return self.build(**got_values) if self.build is not None else got_values
        raise ValueError(f"unknown setting kind {k!r}")

    def range_text(self) -> str:
        parts = []
        if self.minimum is not None:
            parts.append(f"{'>' if self.exclusive else '>='} {self.minimum:g}")
        if self.maximum is not None:
            parts.append(f"<= {self.maximum:g}")
        return " and ".join(parts)

    def describe_type(self) -> str:
        """The type and range in words, for the config reference."""
        k = self.kind
        if k == "number":
            r = self.range_text()
            return f"number {r}" if r else "number"
        if k == "positive":
            return "number > 0"
        if k == "whole":
            top = f" and <= {int(self.maximum):,}" if self.maximum is not None else ""
            return f"whole number >= {int(self.minimum or 0)}{top}"
        if k == "choice":
            return "one of " + ", ".join(f"`{c}`" for c in self.choices)
        if k == "choice_list":
            return "list from " + ", ".join(f"`{c}`" for c in self.choices)
        if k == "whole_list":
            return f"increasing list of whole numbers >= {int(self.minimum or 0)}"
        return "mapping"


def read_settings(
    reader: Reader, data: dict, settings: tuple[Setting, ...], compute, owner: str = ""
) -> dict:
    """The values of a model's declared top-level settings in `data`, defaults filled in.

    A block that belongs to a compute kind (`when`) is read only when that kind is computed; given
    without it, it is refused."""
    values: dict[str, Any] = {}
    for s in settings:
        if s.when is not None and s.when not in compute:
            if s.key in data:
                raise reader.error((s.key,), f"a {s.key} block needs {s.when} in compute")
            values[s.key] = None
            continue
        if s.key in data:
            values[s.key] = s.read(reader, (s.key,), data[s.key], values)
        elif s.default is REQUIRED:
            need = f"model {owner} needs {s.key}" if owner else f"missing required key {s.key!r}"
            raise reader.error((), f"{need} ({s.describe_type()}: {s.doc})")
        elif s.kind == "block":
            values[s.key] = s.read(reader, (s.key,), None, values)
        else:
            values[s.key] = s.default
    return values


def json_schema(setting: Setting) -> dict:
    """A JSON Schema fragment for one setting (editors use it to complete and check configs)."""
    k = setting.kind
    out: dict[str, Any] = {"description": setting.doc}
    if k in ("number", "positive"):
        out["type"] = ["number", "string"]  # YAML 1.1 reads 1e-8 as a string
        if k == "positive":
            out["exclusiveMinimum"] = 0
        elif setting.minimum is not None:
            out["exclusiveMinimum" if setting.exclusive else "minimum"] = setting.minimum
        if setting.maximum is not None:
            out["maximum"] = setting.maximum
    elif k == "whole":
        out.update(type="integer", minimum=int(setting.minimum or 0))
        if setting.maximum is not None:
            out["maximum"] = int(setting.maximum)
    elif k == "choice":
        out["enum"] = list(setting.choices)
    elif k == "choice_list":
        out.update(type="array", items={"enum": list(setting.choices)}, minItems=1)
    elif k == "whole_list":
        out.update(type="array", items={"type": "integer", "minimum": int(setting.minimum or 0)})
    elif k == "block":
        out.update(
            type="object",
            additionalProperties=False,
            properties={f.key: json_schema(f) for f in setting.fields},
        )
        required = [f.key for f in setting.fields if f.default is REQUIRED]
        if required:
            out["required"] = required
    if setting.default not in (None, REQUIRED) and k != "block":
        default = setting.default
        out["default"] = list(default) if isinstance(default, tuple) else default
    return out


# ---- files --------------------------------------------------------------------------------------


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


class _DuplicateKey(Exception):
    def __init__(self, key, first: int, again: int):
        self.key, self.first, self.again = key, first, again


class _UniqueKeyLoader(yaml.SafeLoader):
    """`yaml.SafeLoader` that refuses a key given twice in one mapping (the last would win silently)."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            lines: dict = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=deep)
                line = key_node.start_mark.line + 1
                try:
                    if key in lines:
                        raise _DuplicateKey(key, lines[key], line)
                    lines[key] = line
                except TypeError:  # an unhashable key: the reader reports it
                    continue
        return super().construct_mapping(node, deep)


def load_yaml(text: str, source: str):
    """The YAML document in `text`; a syntax error, or a key given twice in one mapping, raises
    `ConfigError` naming the line(s)."""
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)
    except _DuplicateKey as dup:
        raise ConfigError(
            f"{source}:{dup.again}: {dup.key}: given twice (also on line {dup.first}); keep one"
        ) from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f"{source}:{mark.line + 1}" if mark is not None else source
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise ConfigError(f"{where}: not valid YAML: {problem}") from None
