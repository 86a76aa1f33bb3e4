"""What every command shares: the one-line-error argument parser, the number and count types, the
persistent compilation cache and the number formats of the JSON and table output."""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import re
from pathlib import Path

from hosejax.errors import EXIT_FAILURE, EXIT_USAGE, UserError

__all__ = [
    "EXIT_FAILURE",
    "EXIT_USAGE",
    "EXIT_INTERRUPTED",
    "UsageError",
    "Parser",
    "Range",
    "Bounded",
    "FlagValueError",
    "number",
    "count",
    "json_number",
    "fmt",
    "params_line",
    "enable_compilation_cache",
    "input_file",
    "input_files",
]

EXIT_INTERRUPTED = 130

#: the largest whole number a flag takes (int64, what numpy and XLA index with)
MAX_WHOLE = 2**63 - 1


class UsageError(UserError):
    """A mistake in the command line itself (a flag, a combination of flags): exit code 2."""


#: what a negative number looks like on the command line (argparse's own misses -2e0 and -1e-3)
NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|nan)$")


class _Store(argparse._StoreAction):
    """argparse's store action that writes a `Bounded` type's range into the flag's help (so the
    help, ``--help`` and the generated CLI reference say it), unless the help says it already."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        if isinstance(self.type, Bounded) and self.help not in (None, argparse.SUPPRESS):
            self.help = _with_range(self.help, self.type.help())


def _with_range(help_text: str, text: str) -> str:
    """'end of the u range (default 20)' -> 'end of the u range, a finite number > 0 (default 20)'."""
    if text in help_text:
        return help_text
    head, sep, tail = help_text.rpartition(" (default")
    if sep and tail.endswith(")"):
        return f"{head}, {text}{sep}{tail}"
    return f"{help_text}; {text}" if help_text else text[0].upper() + text[1:]


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (argparse's own print the whole usage block) that takes negative
    numbers in any float form (-2, -0.5, -2e0, -1e-3) as values, not as flags, and checks every
    `Bounded` flag against its declared range while parsing (``--gamma must be a finite number, got
    nan``)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBER
        self.register("action", None, _Store)
        self.register("action", "store", _Store)

    def _get_value(self, action, arg_string):
        if isinstance(action.type, Bounded):
            try:
                return action.type(arg_string)
            except FlagValueError as err:
                flag = action.option_strings[-1] if action.option_strings else action.metavar
                self.error(err.message(flag or action.dest))
        return super()._get_value(action, arg_string)

    def error(self, message):  # noqa: D401 - argparse API
        raise UsageError(f"{message} (see '{self.prog} --help')")


# ---- the numeric flags: one declaration of each flag's range -------------------------------------


@dataclasses.dataclass(frozen=True)
class Range:
    """The values a numeric flag takes: finite numbers (or whole numbers, `whole`) with `lo` <= value
    (< where `lo_open`) and value <= `hi` (< where `hi_open`); a missing bound is no bound.

    `rule()` says it in the words of the errors ("> 0 and <= 1", "at least 2"), `text()` in the help's
    ("a finite number > 0", "a whole number >= 2"); `refusal(value)` is None for a value inside and
    else what the value must be."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    whole: bool = False

    def rule(self) -> str:
        parts = []
        if self.whole:
            if self.lo is not None:
                parts.append(f"at least {_int_text(self.lo + (1 if self.lo_open else 0))}")
            if self.hi is not None:
                parts.append(f"at most {_int_text(self.hi - (1 if self.hi_open else 0))}")
        else:
            if self.lo is not None:
                parts.append(f"{'>' if self.lo_open else '>='} {_num_text(self.lo)}")
            if self.hi is not None:
                parts.append(f"{'<' if self.hi_open else '<='} {_num_text(self.hi)}")
        return " and ".join(parts)

    def text(self) -> str:
        if self.whole:
            lo = None if self.lo is None else self.lo + (1 if self.lo_open else 0)
            hi = None if self.hi is None else self.hi - (1 if self.hi_open else 0)
            bounds = [f">= {_int_text(lo)}"] if lo is not None else []
            bounds += [f"<= {_int_text(hi)}"] if hi is not None else []
            return " ".join(["a whole number", " and ".join(bounds)]).strip()
        rule = self.rule()
        return f"a finite number {rule}" if rule else "a finite number"

    def inside(self, value: float) -> bool:
        if not math.isfinite(value):
            return False
        if self.lo is not None and (value <= self.lo if self.lo_open else value < self.lo):
            return False
        if self.hi is not None and (value >= self.hi if self.hi_open else value > self.hi):
            return False
        return True

    def union(self, other: Range) -> Range:
        """The values either range takes (the loosest bounds of the two)."""

        def pick(a, a_open, b, b_open, loosest):
            if a is None or b is None:
                return None, False
            if a == b:
                return a, a_open and b_open
            return (a, a_open) if loosest(a, b) == a else (b, b_open)

        lo, lo_open = pick(self.lo, self.lo_open, other.lo, other.lo_open, min)
        hi, hi_open = pick(self.hi, self.hi_open, other.hi, other.hi_open, max)
        return Range(lo, hi, lo_open, hi_open, self.whole and other.whole)

    def outside(self) -> list[float]:
        """Finite values just outside the range (for the tests): below `lo` and above `hi`."""
        out = []
        step = 1 if self.whole else max(1.0, abs(self.lo or 0)) * 0.5
        if self.lo is not None:
            out.append(self.lo if self.lo_open else self.lo - step)
        if self.hi is not None:
            out.append(self.hi if self.hi_open else self.hi + (1 if self.whole else step))
        return out


def _int_text(v: float) -> str:
    return f"{int(v):,}" if abs(v) >= 10_000 else str(int(v))


def _num_text(v: float) -> str:
    return _int_text(v) if v == int(v) and abs(v) < 1e15 else f"{v:g}"


class FlagValueError(Exception):
    """A flag's value outside its range; `Parser` names the flag (`message(flag)`)."""

    def __init__(self, text: str, shown: str, rule: str, subject: str = "", parse: bool = False):
        super().__init__(text)
        self.text, self.shown, self.rule, self.subject, self.parse = (
            text,
            shown,
            rule,
            subject,
            parse,
        )

    def message(self, flag: str) -> str:
        tail = f" for {self.subject}" if self.subject else ""
        if self.parse and " or " in self.rule:  # not a number, nor a word it takes
            return f"{flag} expects {self.rule}, got {self.text!r}{tail}"
        if self.parse:  # not a number at all
            return f"{flag}: expected {self.rule}, got {self.text!r}{tail}"
        return f"{flag} must be {self.rule}, got {self.shown}{tail}"


class Bounded:
    """An argparse type: a number or whole number in a declared `Range` (made by `number`, `count`
    or, for the flags generated from a model, `hosejax.cli.flags`).

    `Parser` gives the help the range ("a finite number > 0") and turns a value outside it into one
    line naming the flag: ``--gamma must be a finite number, got nan``. `subject` names what the flag
    sets in that line (a model parameter: ``for h (rest length of one segment, m)``). `checked_by`:
    where the bounds (not the finiteness) are checked later, by the model that owns the flag once
    ``--model`` is known, with its own messages (None: here). `words`: non-numeric values the flag
    also takes (``auto``), returned as they are."""

    def __init__(
        self,
        range: Range,
        *,
        subject: str = "",
        checked_by: str | None = None,
        words: tuple[str, ...] = (),
    ):
        self.range, self.subject, self.checked_by, self.words = range, subject, checked_by, words
        self.__name__ = "whole number" if range.whole else "number"  # argparse's fallback text

    def __repr__(self) -> str:
        return f"{'count' if self.range.whole else 'number'}({self.range.text()})"

    def help(self) -> str:
        """The range in the words of the help."""
        text = self.range.text()
        if self.words:
            text += " or " + " or ".join(repr(w) for w in self.words)
        return text

    def _expected(self) -> str:
        first = "a whole number" if self.range.whole else "a number"
        return " or ".join([first, *(repr(w) for w in self.words)])

    def __call__(self, text: str):
        if text in self.words:
            return text
        raw = text.strip()
        try:
            value = float(raw)
        except ValueError:
            raise FlagValueError(text, text, self._expected(), self.subject, parse=True) from None
        r = self.range
        if r.whole:
            try:
                whole = int(raw)
            except ValueError:
                whole = int(value) if math.isfinite(value) and value == int(value) else None
            if whole is None:
                raise FlagValueError(text, raw, r.text(), self.subject)
            if abs(whole) > MAX_WHOLE:  # what an index (int64) can hold, whatever the range
                raise FlagValueError(text, raw, f"at most {MAX_WHOLE:,}", self.subject)
            value = whole
        elif not math.isfinite(value):
            raise FlagValueError(text, raw.lower().lstrip("+"), r.text(), self.subject)
        if self.checked_by is None and not r.inside(value):
            shown = str(value) if r.whole else repr(float(value))
            raise FlagValueError(text, shown, r.rule(), self.subject)
        return value


def number(
    lo: float | None = None,
    hi: float | None = None,
    *,
    exclusive: bool | str = False,
    subject: str = "",
) -> Bounded:
    """The type of a numeric flag: a finite number in [lo, hi]. `exclusive`: True or "lo" leaves
    `lo` out, "hi" leaves `hi` out, "both" both (e.g. ``number(0, exclusive=True)``: > 0)."""
    lo_open = exclusive in (True, "lo", "both")
    hi_open = exclusive in ("hi", "both")
    return Bounded(Range(lo, hi, lo_open, hi_open), subject=subject)


def count(lo: int | None = 0, hi: int | None = None, *, words: tuple[str, ...] = ()) -> Bounded:
    """The type of a whole-number flag: lo <= value <= hi (``1e5`` is 100000). `words`: other values
    it takes as they are (``words=("auto",)``)."""
    return Bounded(Range(lo, hi, whole=True), words=words)


def input_file(text: str, what: str, hint: str) -> Path:
    """The path of an input file given on the command line; an empty name or a folder is a
    `UsageError` (one line: `what` the file should be, `hint` where to get one)."""
    if not str(text).strip():
        raise UsageError(f"an empty file name ('') is not {what}; {hint}")
    path = Path(text)
    if path.is_dir():
        raise UsageError(f"{text}: is a folder, not {what}; {hint}")
    return path


def input_files(texts: list[str], what: str, hint: str) -> list[Path]:
    """Input files given on the command line, in order; a name with glob characters (``*?[``) that
    is not itself a file is expanded (sorted), as a shell would, for quoted globs and shells that do
    not expand them. A glob that matches nothing is a `UsageError` naming it."""
    import glob

    paths: list[Path] = []
    for text in texts:
        if any(c in str(text) for c in "*?[") and not Path(text).exists():
            matches = sorted(glob.glob(str(text)))
            if not matches:
                raise UsageError(f"{text}: no file matches this pattern; {hint}")
            paths += [input_file(m, what, hint) for m in matches]
        else:
            paths.append(input_file(text, what, hint))
    return paths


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
