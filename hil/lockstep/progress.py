"""A small progress bar for long runs (stderr; silent when not a terminal
unless forced)."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """``Progress("reference", total)(done, total)`` redraws one line."""

    def __init__(self, label: str, total: int, stream: TextIO | None = None,
                 force: bool = False, unit: str = "steps") -> None:
        self.label = label
        self.unit = unit
        self.total = max(1, total)
        self.stream = stream or sys.stderr
        self.enabled = force or self.stream.isatty()
        self.start = time.monotonic()
        self.last = -1.0

    def __call__(self, done: int, total: int | None = None) -> None:
        total = total or self.total
        now = time.monotonic()
        if not self.enabled or (done < total and now - self.last < 0.1):
            return
        self.last = now
        frac = done / total
        bar = "#" * int(30 * frac)
        rate = done / max(now - self.start, 1e-9)
        eta = (total - done) / rate if rate > 0 else 0.0
        self.stream.write(f"\r{self.label:>10} [{bar:<30}] {done}/{total} "
                          f"{rate:6.1f} {self.unit}/s  eta {eta:5.1f} s")
        if done >= total:
            self.stream.write("\n")
        self.stream.flush()
