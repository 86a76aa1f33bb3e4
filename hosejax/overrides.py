"""Config values given on the command line: ``hosejax sweep CONFIG grid.u0.num=400 params.rho=9``.

An override is ``KEY=VALUE``: `KEY` a dotted path of mapping keys (``grid.u0.num``), `VALUE` a YAML
value (``400``, ``9.5``, ``[equilibria, folds]``, ``{start: 0, stop: 1, num: 50}``, ``null``). It is
set into the config's YAML document before the config is validated, so it is checked exactly like
the file, and an error about it names the override instead of a line of the file. Missing mappings
on the way are created (``params.rho=9`` in a config without ``params``).
"""

from __future__ import annotations

import dataclasses
import re
import sys

import yaml

from hosejax.errors import ConfigError

__all__ = [
    "STDIN",
    "read_stdin_config",
    "Override",
    "parse_override",
    "apply_overrides",
    "dump_config",
    "OVERRIDE_HINT",
]

_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z0-9_]+)*$")

#: the config name that reads the config from standard input (``hosejax sweep - < config.yaml``)
STDIN = "-"

OVERRIDE_HINT = "give KEY=VALUE with a dotted key, e.g. grid.u0.num=400 or params.rho=9"


@dataclasses.dataclass(frozen=True)
class Override:
    """One ``KEY=VALUE`` from the command line: `path` its keys, `value` the YAML value."""

    text: str
    path: tuple[str, ...]
    value: object


def parse_override(text: str) -> Override:
    """``"grid.u0.num=400"`` -> Override(path=("grid", "u0", "num"), value=400); a malformed one
    raises `ConfigError` naming it."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not _KEY.match(key):
        raise ConfigError(f"override {text!r}: {OVERRIDE_HINT}")
    try:
        value = yaml.safe_load(raw) if raw.strip() else None
    except yaml.YAMLError as err:
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise ConfigError(f"override {text!r}: the value is not valid YAML: {problem}") from None
    return Override(text, tuple(key.split(".")), value)


def apply_overrides(data, overrides: list[Override], source: str):
    """`data` (the config's YAML document, a mapping or None) with every override set, in order."""
    data = {} if data is None else data
    if not isinstance(data, dict):
        return data  # the reader refuses a config that is not a mapping, with its own message
    for o in overrides:
        node = data
        for depth, key in enumerate(o.path[:-1]):
            child = node.get(key)
            if child is None:
                child = node[key] = {}
            elif not isinstance(child, dict):
                where = ".".join(o.path[: depth + 1])
                raise ConfigError(
                    f"{source}: override {o.text}: {where} is {type(child).__name__} "
                    f"{child!r} in the config, not a mapping, so it has no key {o.path[depth + 1]!r}"
                )
            node = child
        node[o.path[-1]] = o.value
    return data


def dump_config(data, header: str = "") -> str:
    """YAML text of a config document (keys in their order), after `header` comment lines."""
    body = yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    return "\n".join([*lines, body]) if lines else body


def read_stdin_config() -> str:
    """The config text on standard input (``hosejax sweep - < config.yaml``); a terminal or an
    empty input is refused."""
    if sys.stdin is None or sys.stdin.isatty():
        raise ConfigError(
            "config '-' reads the config from standard input, which is a terminal; pipe one in "
            "(hosejax sweep - < config.yaml) or give a file"
        )
    text = sys.stdin.read()
    if not text.strip():
        raise ConfigError("<stdin>: no config arrived on standard input; pipe a YAML config in")
    return text
