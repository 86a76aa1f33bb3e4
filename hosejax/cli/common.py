"""What every command shares: the one-line-error argument parser, the number and count types, the
persistent compilation cache and the number formats of the JSON and table output."""

from __future__ import annotations

import argparse
import math
import os
import re

from hosejax.errors import EXIT_FAILURE, EXIT_USAGE, UserError

__all__ = [
    "EXIT_FAILURE",
    "EXIT_USAGE",
    "EXIT_INTERRUPTED",
    "UsageError",
    "Parser",
    "number",
    "count",
    "json_number",
    "fmt",
    "params_line",
    "enable_compilation_cache",
]

EXIT_INTERRUPTED = 130


class UsageError(UserError):
    """A mistake in the command line itself (a flag, a combination of flags): exit code 2."""


#: what a negative number looks like on the command line (argparse's own misses -2e0 and -1e-3)
NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|nan)$")


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (argparse's own print the whole usage block) that takes negative
    numbers in any float form (-2, -0.5, -2e0, -1e-3) as values, not as flags."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBER

    def error(self, message):  # noqa: D401 - argparse API
        raise UsageError(f"{message} (see '{self.prog} --help')")


def number(text: str) -> float:
    """An argparse type: a number (nan and inf pass; the range checks name them)."""
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def count(text: str) -> int:
    """An argparse type: a whole number."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None


def json_number(v):
    """A float for JSON: None where it is not finite (JSON has no NaN)."""
    v = float(v)
    return v if math.isfinite(v) else None


def fmt(v, width: int = 14) -> str:
    """A float right-aligned in `width` columns, 10 significant digits ('nan' where not finite)."""
    v = float(v)
    text = f"{v:.10g}" if math.isfinite(v) else "nan"
    return text.rjust(width)


def params_line(params: dict, skip: str | None = None) -> str:
    """'h=0.1 T=1 ...': parameter values on one line (without `skip`)."""
    return " ".join(f"{k}={v:g}" for k, v in params.items() if k != skip)


def enable_compilation_cache() -> None:
    """Keep compiled XLA programs between runs (~3x faster start of a repeated sweep).

    In $HOSEJAX_CACHE_DIR, else $XDG_CACHE_HOME/hosejax/xla or ~/.cache/hosejax/xla; set
    HOSEJAX_CACHE_DIR=off to turn it off.
    """
    import jax

    where = os.environ.get("HOSEJAX_CACHE_DIR")
    if where == "off":
        return
    if not where:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        where = os.path.join(base, "hosejax", "xla")
    try:
        os.makedirs(where, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", where)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    except (OSError, AttributeError):  # an unwritable home, or an older JAX: just compile
        pass
