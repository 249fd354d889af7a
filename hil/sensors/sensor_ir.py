"""The SwarmBot IR ring: range and bearing (counter-clockwise from the
robot's heading) of every neighbour within IR range, with Gaussian noise,
and frame loss; seeded.  The ring also relays the a-hat entries neighbours
send by IR (IR_AHAT_TX of one robot becomes IR_AHAT_RX at the robots in
range), see hil/hil_run.py."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class IrSighting:
    observer: int  # index
    sender: int  # index
    range_m: float
    bearing: float  # rad, [-pi, pi)


@dataclass
class IrRing:
    range_m: float = math.inf
    range_noise: float = 0.0
    bearing_noise: float = 0.0
    loss: float = 0.0
    seed: int = 0
    sightings: int = 0
    lost: int = 0  # range/bearing sightings lost
    relayed: int = 0  # a-hat frames relayed
    relays_lost: int = 0  # a-hat frames lost in the relay

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng([self.seed, 0x1E])

    def in_range(self, poses: FArray, i: int, alive: list[bool]) -> list[int]:
        d = np.hypot(*(poses[:, :2] - poses[i, :2]).T)
        return [j for j in range(poses.shape[0])
                if j != i and alive[j] and d[j] <= self.range_m]

    def observe(self, poses: FArray, alive: list[bool]) -> list[IrSighting]:
        """Every (observer, sender) pair of live robots within range."""
        out: list[IrSighting] = []
        for i in range(poses.shape[0]):
            if not alive[i]:
                continue
            for j in self.in_range(poses, i, alive):
                dx, dy = poses[j, 0] - poses[i, 0], poses[j, 1] - poses[i, 1]
                nr, nb = self.rng.standard_normal(2)
                if self.rng.random() < self.loss:
                    self.lost += 1
                    continue
                r = max(0.0, math.hypot(dx, dy) + self.range_noise * nr)
                b = math.atan2(dy, dx) - poses[i, 2] + self.bearing_noise * nb
                b = (b + math.pi) % (2.0 * math.pi) - math.pi
                out.append(IrSighting(i, j, min(r, 65.535), b))
                self.sightings += 1
        return out

    def relay_lost(self) -> bool:
        """Whether one relayed a-hat frame is lost (counted either way)."""
        lost = bool(self.loss > 0.0 and self.rng.random() < self.loss)
        if lost:
            self.relays_lost += 1
        else:
            self.relayed += 1
        return lost
