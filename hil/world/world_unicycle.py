"""SwarmBot bodies: unicycle (differential-drive) kinematics under the motor
board's wheel-speed commands, with a wheel-speed limit and actuator noise.

    v = (left + right) / 2,   omega = (right - left) / base

integrated exactly over each tick (an arc).  The motor board stops the
wheels when MOTOR_CMD stops arriving (timeout, as swarmbot_motor.dbc says)
or says ``enable = 0``.  A body never leaves the (convex) environment: a move
that would is cut at the boundary.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from shapely.geometry import LineString, Point, Polygon

FArray = npt.NDArray[np.float64]


@dataclass
class MotorBoard:
    """One robot's motor board: the last command and when it came."""

    left: float = 0.0  # m/s commanded
    right: float = 0.0
    enable: bool = False
    cmd_time_s: float = -math.inf
    measured_left: float = 0.0  # m/s achieved (odometry)
    measured_right: float = 0.0
    commands: int = 0


@dataclass
class UnicycleWorld:
    """N unicycle bodies: poses (x, y, heading) in the East-North frame."""

    env: FArray
    poses: FArray  # (N, 3)
    base: float = 0.12  # wheel separation, m
    wheel_max: float = 0.2  # m/s
    actuator_noise: float = 0.0  # relative std of each wheel's achieved speed
    cmd_timeout_s: float = 0.5
    seed: int = 0
    boards: list[MotorBoard] = field(default_factory=list)
    saturated: int = 0  # wheel commands beyond the limit (clamped)
    boundary_hits: int = 0

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng([self.seed, 0x57])
        self.poly = Polygon(self.env)
        if not self.boards:
            self.boards = [MotorBoard() for _ in range(self.n)]

    @property
    def n(self) -> int:
        return int(self.poses.shape[0])

    def command(self, i: int, left: float, right: float, enable: bool, t_s: float) -> None:
        """A MOTOR_CMD for robot i (index) received at t_s."""
        b = self.boards[i]
        b.left, b.right, b.enable, b.cmd_time_s = left, right, enable, t_s
        b.commands += 1

    def stop(self, i: int) -> None:
        b = self.boards[i]
        b.left = b.right = 0.0
        b.enable = False

    def step(self, dt: float, t_s: float, moving: list[bool] | None = None) -> None:
        """Integrates every body over dt (moving[i] False: that body stays)."""
        for i in range(self.n):
            b = self.boards[i]
            live = b.enable and t_s - b.cmd_time_s <= self.cmd_timeout_s
            if moving is not None and not moving[i]:
                live = False
            lw, rw = (b.left, b.right) if live else (0.0, 0.0)
            if abs(lw) > self.wheel_max or abs(rw) > self.wheel_max:
                self.saturated += 1
            lw = max(-self.wheel_max, min(self.wheel_max, lw))
            rw = max(-self.wheel_max, min(self.wheel_max, rw))
            if self.actuator_noise > 0.0 and live:
                lw *= 1.0 + self.actuator_noise * float(self.rng.standard_normal())
                rw *= 1.0 + self.actuator_noise * float(self.rng.standard_normal())
            b.measured_left, b.measured_right = lw, rw
            self._integrate(i, lw, rw, dt)

    def _integrate(self, i: int, lw: float, rw: float, dt: float) -> None:
        x, y, h = self.poses[i]
        v = 0.5 * (lw + rw)
        w = (rw - lw) / self.base
        if abs(w) < 1e-9:
            nx, ny = x + v * dt * math.cos(h), y + v * dt * math.sin(h)
        else:
            r = v / w
            nx = x + r * (math.sin(h + w * dt) - math.sin(h))
            ny = y - r * (math.cos(h + w * dt) - math.cos(h))
        nh = (h + w * dt + math.pi) % (2.0 * math.pi) - math.pi
        if not self.poly.covers(Point(nx, ny)):
            self.boundary_hits += 1
            cut = self.poly.intersection(LineString([(x, y), (nx, ny)]))
            if isinstance(cut, LineString) and not cut.is_empty:
                ends = np.asarray(cut.coords)
                far = ends[int(np.argmax(np.hypot(*(ends - [x, y]).T)))]
                nx, ny = float(far[0]), float(far[1])
            else:
                nx, ny = x, y
        self.poses[i] = (nx, ny, nh)
