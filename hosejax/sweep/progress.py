"""A one-line progress bar on stderr: items done, rate and ETA (only when stderr is a terminal)."""

from __future__ import annotations

import sys
import time


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class Progress:
    """`update(n)` after each piece of work; `close()` at the end. Silent unless `enabled`."""

    def __init__(
        self, total: int, unit: str, enabled: bool = True, stream=None, min_interval=0.2, label=""
    ):
        self.total = max(int(total), 1)
        self.label = label  # e.g. "[1/4] " for process 1 of 4
        self.unit = unit
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.done = 0
        self.t0 = time.perf_counter()
        self._last = 0.0
        self._drawn_done = -1
        self._min_interval = min_interval

    def update(self, n: int) -> None:
        self.done += int(n)
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self._last >= self._min_interval or self.done >= self.total:
            self._last = now
            self._draw(now)

    def _draw(self, now: float) -> None:
        self._drawn_done = self.done
        elapsed = max(now - self.t0, 1e-9)
        rate = self.done / elapsed
        frac = min(self.done / self.total, 1.0)
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        width = 24
        filled = int(frac * width)
        bar = "#" * filled + "-" * (width - filled)
        eta_text = _duration(eta) if eta != float("inf") else "?"
        self.stream.write(
            f"\r{self.label}[{bar}] {frac:6.1%}  {self.done:,}/{self.total:,} {self.unit}  "
            f"{rate:,.0f}/s  ETA {eta_text} "
        )
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            if self._drawn_done != self.done:
                self._draw(time.perf_counter())
            self.stream.write("\n")
            self.stream.flush()
