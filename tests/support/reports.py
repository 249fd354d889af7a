"""Measured maxima that tests record for the README and closing notes.

Each test module records the largest deviations it saw; at the end of the
session they are written to build/reports/<name>.json.
"""

from __future__ import annotations

import json
from pathlib import Path

REPORTS = Path(__file__).resolve().parents[2] / "build" / "reports"


class MaxRecorder:
    """Keeps the running maximum of named quantities and writes them as JSON."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.values: dict[str, float] = {}
        self.counts: dict[str, int] = {}

    def record(self, key: str, value: float) -> None:
        self.values[key] = max(self.values.get(key, float("-inf")), float(value))
        self.counts[key] = self.counts.get(key, 0) + 1

    def write(self) -> Path:
        REPORTS.mkdir(parents=True, exist_ok=True)
        path = REPORTS / f"{self.name}.json"
        data = {k: {"max": v, "n": self.counts[k]} for k, v in sorted(self.values.items())}
        path.write_text(json.dumps(data, indent=2) + "\n")
        return path
