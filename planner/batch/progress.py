"""The progress of a batch: a redrawn line on a terminal, one log line per
run otherwise."""

from __future__ import annotations

import math
import time
from typing import Mapping, TextIO

from .runs import RunStatus

def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "--:--"
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


class _Progress:
    """A redrawn progress line on a terminal, one log line per run otherwise."""

    def __init__(self, stream: TextIO | None, total: int, skipped: int):
        self.stream, self.total, self.done = stream, total, skipped
        self.failed, self.started, self.new = 0, time.monotonic(), 0
        self.tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())
        self._drawn = 0.0
        if stream is not None and skipped:
            self._write(f"planner batch: {skipped} of {total} runs already done, skipped\n")

    def _write(self, text: str) -> None:
        if self.stream is None:
            return
        try:
            self.stream.write(text)
            self.stream.flush()
        except (OSError, ValueError):
            pass

    def _rate_eta(self) -> tuple[float, float]:
        elapsed = time.monotonic() - self.started
        rate = self.new / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else math.inf
        return rate, eta

    def update(self, row: Mapping) -> None:
        self.done += 1
        self.new += 1
        if not RunStatus(row["status"]).solved:
            self.failed += 1
        if self.stream is None:
            return
        rate, eta = self._rate_eta()
        if self.tty:
            now = time.monotonic()
            if now - self._drawn < 0.1 and self.done < self.total:
                return
            self._drawn = now
            width = 24
            filled = int(width * self.done / self.total) if self.total else width
            self._write(f"\r[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} "
                        f"({self.failed} unsolved)  {rate:.2f} runs/s  ETA {_clock(eta)} \x1b[K")
        else:
            t = row.get("planning_time_s")
            note = f" - {row['error']}" if row.get("error") else ""
            self._write(f"planner batch: [{self.done}/{self.total}] {row['scenario']}: "
                        f"{row['status']}" + (f" ({t:.3f} s)" if t is not None else "")
                        + f"{note}; {rate:.2f} runs/s, ETA {_clock(eta)}\n")

    def close(self) -> None:
        if self.stream is not None and self.tty:
            self._write("\n")
