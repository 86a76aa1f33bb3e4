"""Progress of long work and log lines, through the `logging` module (logger ``hosejax``).

Every long computation in hosejax reports through one mechanism, `Progress`::

    with Progress(total=n_points, unit="points", desc="sweep grid") as bar:
        for chunk in chunks:
            ...
            bar.update(len(chunk))

What the user sees depends on where stderr goes and on the log level, never on the caller:

- on a terminal, a `tqdm` bar on stderr with the count, rate and ETA (it disappears when the work
  ends, so that a command leaves only its one-line report);
- without a terminal (a batch job's log, a pipe), one plain line every `interval` seconds (default 30,
  ``--progress-interval`` or ``HOSEJAX_PROGRESS_INTERVAL``) with the same numbers, logged at INFO::

      hosejax: sweep grid: 12,288/40,401 points (30.4%), 4,105 points/s, elapsed 0:03, ETA 0:07

- nothing when the ``hosejax`` logger is not enabled for INFO (``--quiet``, or a library user who has
  not configured logging: by default `logging` shows warnings only).

The command line calls `configure` once (``-v``/``--log-level``/``--quiet``); a notebook user can call
``hosejax.progress.configure()`` to get the same bars from `hosejax.run`.
"""

from __future__ import annotations

import logging
import math
import os
import sys
import time

__all__ = [
    "LOGGER",
    "DEFAULT_INTERVAL_S",
    "Progress",
    "configure",
    "duration",
    "interval_from_env",
]

#: the logger every hosejax module reports to (a child logger per module: ``hosejax.<module>``)
LOGGER = logging.getLogger("hosejax")

#: seconds between plain progress lines when stderr is not a terminal
DEFAULT_INTERVAL_S = 30.0

_INTERVAL_ENV = "HOSEJAX_PROGRESS_INTERVAL"


class _Settings:
    interval_s: float | None = None  # None: HOSEJAX_PROGRESS_INTERVAL or DEFAULT_INTERVAL_S
    bars: bool | None = None  # None: a bar exactly when the stream is a terminal
    stream = None  # None: sys.stderr at the time of use


_SETTINGS = _Settings()
_HANDLER_NAME = "hosejax-cli"


def interval_from_env() -> float:
    """``HOSEJAX_PROGRESS_INTERVAL`` (seconds, > 0) or the default 30 s."""
    text = os.environ.get(_INTERVAL_ENV)
    if text is None:
        return DEFAULT_INTERVAL_S
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        from hosejax.errors import UserError

        raise UserError(f"{_INTERVAL_ENV} must be a number of seconds > 0, got {text!r}")
    return value


def configure(
    level: int | str = logging.INFO,
    interval_s: float | None = None,
    bars: bool | None = None,
    stream=None,
) -> None:
    """Send hosejax's log lines and progress to `stream` (default stderr) as ``hosejax: message``.

    `level`: a `logging` level or its name (``"debug"``, ``"info"``, ``"warning"``, ``"error"``);
    progress shows at INFO and below. `interval_s`: seconds between plain progress lines when the
    stream is not a terminal. `bars`: force (True) or forbid (False) terminal bars; None decides by
    ``stream.isatty()``. Calling it again replaces the earlier settings (one handler, never two).
    """
    if isinstance(level, str):
        level = logging.getLevelNamesMapping()[level.upper()]
    _SETTINGS.interval_s = interval_s
    _SETTINGS.bars = bars
    _SETTINGS.stream = stream
    for handler in list(LOGGER.handlers):
        if handler.get_name() == _HANDLER_NAME:
            LOGGER.removeHandler(handler)
    handler = _StderrHandler(stream)
    handler.set_name(_HANDLER_NAME)
    handler.setFormatter(logging.Formatter("hosejax: %(message)s"))
    LOGGER.addHandler(handler)
    LOGGER.setLevel(level)
    LOGGER.propagate = False


class _StderrHandler(logging.StreamHandler):
    """A stream handler that looks up sys.stderr when it writes (pytest and the CLI swap it), and
    writes around a live tqdm bar instead of through it."""

    def __init__(self, stream=None):
        super().__init__(stream)
        self._fixed = stream

    def emit(self, record):
        self.stream = self._fixed or sys.stderr
        if Progress.live_bars:
            from tqdm import tqdm

            try:
                tqdm.write(self.format(record), file=self.stream)
            except Exception:  # noqa: BLE001 - logging must never end a run
                self.handleError(record)
            return
        super().emit(record)


def duration(seconds: float) -> str:
    """4 -> '0:04', 3725 -> '1:02:05'."""
    if not math.isfinite(seconds):
        return "?"
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class Progress:
    """Progress of `total` items of work (`unit`: "points", "frames", ...), reported as the module
    docstring says. `desc` names the work ("sweep grid", "track"); `label` prefixes it (a process's
    "[1/4] "). Use as a context manager or call `close()`; `update(n)` after each piece of work."""

    #: bars open now (log lines are written around them)
    live_bars = 0

    def __init__(self, total: int, unit: str, desc: str = "", label: str = "", *, logger=None):
        self.total = max(int(total), 0)
        self.unit = unit
        self.desc = f"{label}{desc}"
        self.done = 0
        self.t0 = time.perf_counter()
        self._logger = logger or LOGGER
        self._bar = None
        self._lines = 0
        self._logged = -1  # `done` when the last plain line was logged
        self.enabled = self._logger.isEnabledFor(logging.INFO)
        if not self.enabled:
            return
        stream = _SETTINGS.stream or sys.stderr
        bars = _SETTINGS.bars
        if bars is None:
            bars = bool(getattr(stream, "isatty", lambda: False)())
        if bars:
            from tqdm import tqdm

            self._bar = tqdm(
                total=self.total,
                unit=f" {unit}",
                desc=self.desc or None,
                file=stream,
                leave=False,
                dynamic_ncols=True,
                mininterval=0.2,
                smoothing=0.1,
            )
            Progress.live_bars += 1
        else:
            interval = _SETTINGS.interval_s
            self.interval_s = interval if interval is not None else interval_from_env()
            self._next = self.t0 + self.interval_s

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def update(self, n: int = 1) -> None:
        self.done += int(n)
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.update(int(n))
            return
        now = time.perf_counter()
        if now >= self._next:
            self._next = now + self.interval_s
            self._log_line(now)

    def line(self, now: float | None = None) -> str:
        """The plain progress line: done/total (share), rate, elapsed, ETA."""
        now = time.perf_counter() if now is None else now
        elapsed = max(now - self.t0, 1e-9)
        rate = self.done / elapsed
        share = f" ({self.done / self.total:.1%})" if self.total else ""
        left = (self.total - self.done) / rate if rate > 0 else math.inf
        head = f"{self.desc}: " if self.desc else ""
        return (
            f"{head}{self.done:,}/{self.total:,} {self.unit}{share}, {_rate(rate)} {self.unit}/s, "
            f"elapsed {duration(elapsed)}, ETA {duration(max(left, 0.0))}"
        )

    def _log_line(self, now: float) -> None:
        self._lines += 1
        self._logged = self.done
        self._logger.info(self.line(now))

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
            Progress.live_bars -= 1
        elif self.enabled and self._lines:  # a log that had lines gets the last one too
            if self._logged != self.done:
                self._logger.info(self.line())
            self.enabled = False


def _rate(rate: float) -> str:
    if rate >= 100:
        return f"{rate:,.0f}"
    if rate >= 1:
        return f"{rate:.1f}"
    return f"{rate:.3g}"
