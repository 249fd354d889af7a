"""The quad-rotors' position sources (thesis Sec. 6.4: Vicon motion capture,
neighbours' poses by radio; Sec. 6.5: lossy neighbour links).

* :class:`Vicon`: every capture a pose (x, y, z, yaw) per robot with
  Gaussian noise on position and yaw, a fixed latency and random dropout.
* :class:`NeighbourRelay`: which neighbour poses reach which robot.  Each
  robot's latest Vicon fix is relayed to every other live robot; with a
  communication range R (Sec. 6.5) a message from j reaches i with
  probability max(0, 1 - d_ij / R), "a linear function of the distance
  between them decreasing from 1 at a distance of 0, to 0 at R"; without one
  every message arrives.

All draws are seeded.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

FArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ViconFix:
    robot: int  # index
    t_us: int  # capture time (simulated)
    x: float  # East, m
    y: float  # North, m
    z: float  # Up, m
    yaw: float  # rad, counter-clockwise from East


@dataclass
class Vicon:
    noise: float = 0.0  # m per axis
    yaw_noise: float = 0.0  # rad
    latency_ms: int = 0
    dropout: float = 0.0  # probability that one fix is lost
    seed: int = 0
    sent: int = 0
    dropped: int = 0
    _queue: deque[tuple[int, list[ViconFix]]] = field(default_factory=deque)

    def __post_init__(self) -> None:
        if self.noise < 0 or self.yaw_noise < 0 or self.latency_ms < 0 \
                or not 0.0 <= self.dropout <= 1.0:
            raise ValueError("Vicon: need noise, yaw_noise, latency >= 0 and dropout in [0, 1]")
        self.rng = np.random.default_rng([self.seed, 0x71C0])

    def capture(self, t_ms: int, poses: FArray, present: list[bool]) -> list[ViconFix]:
        """Captures the (N, 4) poses of the present robots at t_ms; returns the
        fixes due now (captured latency_ms ago), dropouts removed."""
        fixes = []
        for i, (x, y, z, yaw) in enumerate(poses):
            nx, ny, nz, nh = self.rng.standard_normal(4)
            lost = self.rng.random() < self.dropout
            if not present[i]:
                continue
            if lost:
                self.dropped += 1
                continue
            fixes.append(ViconFix(i, t_ms * 1000, float(x + self.noise * nx),
                                  float(y + self.noise * ny), float(z + self.noise * nz),
                                  math.remainder(float(yaw + self.yaw_noise * nh),
                                                 2 * math.pi)))
        self._queue.append((t_ms + self.latency_ms, fixes))
        due: list[ViconFix] = []
        while self._queue and self._queue[0][0] <= t_ms:
            due += self._queue.popleft()[1]
        self.sent += len(due)
        return due


@dataclass(frozen=True)
class Relay:
    receiver: int  # index
    fix: ViconFix  # the sender's pose (fix.robot is the sender)


@dataclass
class NeighbourRelay:
    comm_range: float | None = None  # m; None: every message arrives
    seed: int = 0
    delivered: int = 0
    lost: int = 0

    def __post_init__(self) -> None:
        if self.comm_range is not None and not self.comm_range > 0:
            raise ValueError(f"NeighbourRelay: comm_range must be > 0, got {self.comm_range}")
        self.rng = np.random.default_rng([self.seed, 0x4E8])

    def p_link(self, d: float) -> float:
        """Probability that one message travels distance d."""
        if self.comm_range is None:
            return 1.0
        return max(0.0, 1.0 - d / self.comm_range)

    def relay(self, latest: dict[int, ViconFix], true_pos: FArray,
              alive: list[bool]) -> list[Relay]:
        """Each live sender's latest fix to each other live robot; the link's
        success is drawn on the true distance between them."""
        out = []
        for j in sorted(latest):
            if not alive[j]:
                continue
            for i in range(len(alive)):
                if i == j or not alive[i]:
                    continue
                d = float(np.linalg.norm(true_pos[i, :3] - true_pos[j, :3]))
                u = self.rng.random()
                if u < self.p_link(d):
                    out.append(Relay(i, latest[j]))
                    self.delivered += 1
                else:
                    self.lost += 1
        return out
