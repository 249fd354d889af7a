"""The overhead camera (thesis Sec. 5.3: pose by radio): every tick a pose per
robot, with Gaussian noise on position and heading, a fixed latency and
random dropout, all seeded."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

FArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class PoseFix:
    robot: int  # index
    t_us: int  # capture time (simulated)
    x: float
    y: float
    heading: float


@dataclass
class OverheadCamera:
    noise: float = 0.0  # m per axis
    heading_noise: float = 0.0  # rad
    latency_ms: int = 0
    dropout: float = 0.0
    seed: int = 0
    sent: int = 0
    dropped: int = 0
    _queue: deque[tuple[int, list[PoseFix]]] = field(default_factory=deque)

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng([self.seed, 0xCA])

    def capture(self, t_ms: int, poses: FArray) -> list[PoseFix]:
        """Captures the poses at t_ms and returns the fixes due now (captured
        latency_ms ago), dropouts removed."""
        fixes = []
        for i, (x, y, h) in enumerate(poses):
            nx, ny, nh = self.rng.standard_normal(3)
            lost = self.rng.random() < self.dropout
            if lost:
                self.dropped += 1
                continue
            fixes.append(PoseFix(i, t_ms * 1000, float(x + self.noise * nx),
                                 float(y + self.noise * ny),
                                 float((h + self.heading_noise * nh + math.pi) % (2 * math.pi)
                                       - math.pi)))
        self._queue.append((t_ms + self.latency_ms, fixes))
        due: list[PoseFix] = []
        while self._queue and self._queue[0][0] <= t_ms:
            due += self._queue.popleft()[1]
        self.sent += len(due)
        return due
