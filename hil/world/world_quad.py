"""Quad-rotor bodies: translational dynamics under the flight controller's
commands (FC_ATT_CMD: roll, pitch, yaw rate, collective thrust), the model
the position PID (covctl/pid.h, hil/bindings/pid_core.py) is designed and
tested on (tests/firmware/test_pid.py):

    p' = v + n,   v' = T g R(roll, pitch, yaw) e3 - g e3 - drag v,
    yaw' = yaw_rate,

with T = thrust / hover the thrust normalised to the hover thrust m g (the
FC_ATT_CMD thrust is a fraction of full thrust; quad.h: hover at
``FC_HOVER`` of it), the attitude tracked instantly by the flight
controller, the command held between updates (zero-order hold) and the
linear drag integrated exactly over each tick.  ``n`` is the velocity
noise of thesis Sec. 6.5 (white, covariance ``velocity_noise_std^2 I_3``,
one draw per tick), seeded.

The ground is z = 0: a body at or below it with no lift rests there.  A
disarmed or silent flight controller (no command within ``cmd_timeout_s``)
cuts the motors.  A removed robot (a failure, thesis Sec. 6.4) no longer
moves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

FArray = npt.NDArray[np.float64]
G = 9.80665  # m/s^2, as covctl/pid.h (FX_RATIO(980665, 100000))
HOVER = 0.5  # hover thrust as a fraction of full thrust (quad.c FC_HOVER default)
DRAG = 0.3  # 1/s, the drag the PID is designed for (tests/firmware/test_pid.py)


def thrust_acceleration(
    roll: float, pitch: float, thrust: float, yaw: float, g: float = G
) -> FArray:
    """World acceleration (East, North, Up) of normalised thrust ``thrust``
    (1 = m g) along the body axis of Z-Y-X Euler angles (aerospace signs:
    roll right-side-down, pitch nose-up positive), gravity included."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    a_fwd = -thrust * g * sp * cr
    a_right = thrust * g * sr
    a_up = thrust * g * cp * cr - g
    cy, sy = math.cos(yaw), math.sin(yaw)
    # forward = (cos yaw, sin yaw), right = (sin yaw, -cos yaw) in East-North
    return np.array([a_fwd * cy + a_right * sy, a_fwd * sy - a_right * cy, a_up])


@dataclass
class AttitudeCommand:
    """The flight controller's last command, in physical units."""

    roll: float = 0.0  # rad
    pitch: float = 0.0  # rad
    yaw_rate: float = 0.0  # rad/s, counter-clockwise
    thrust: float = 0.0  # fraction of full thrust
    armed: bool = False
    t_s: float = -math.inf


@dataclass
class QuadWorld:
    """N quad-rotors: positions (N, 3) East-North-Up, velocities, yaws."""

    pos: FArray
    yaw: FArray
    vel: FArray = field(default_factory=lambda: np.zeros((0, 3)))
    drag: float = DRAG
    hover: float = HOVER
    g: float = G
    velocity_noise_std: float = 0.0  # m/s per axis
    cmd_timeout_s: float = 0.5
    seed: int = 0
    cmds: list[AttitudeCommand] = field(default_factory=list)
    removed: list[bool] = field(default_factory=list)
    ground_contacts: int = 0  # times a flying body came down on the ground
    grounded: list[bool] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.pos = np.array(self.pos, dtype=np.float64).reshape(-1, 3)
        self.yaw = np.array(self.yaw, dtype=np.float64).reshape(-1)
        if self.yaw.shape[0] != self.n:
            raise ValueError(f"yaw: expected {self.n} values, got {self.yaw.shape[0]}")
        if self.vel.shape[0] != self.n:
            self.vel = np.zeros((self.n, 3))
        if not self.cmds:
            self.cmds = [AttitudeCommand() for _ in range(self.n)]
        if not self.removed:
            self.removed = [False] * self.n
        if not self.grounded:
            self.grounded = [bool(z <= 0.0) for z in self.pos[:, 2]]
        if not 0.0 < self.hover <= 1.0 or self.drag <= 0.0 or self.g <= 0.0:
            raise ValueError("need 0 < hover <= 1, drag > 0, g > 0")
        self.rng = np.random.default_rng([self.seed, 0x0AD])

    @property
    def n(self) -> int:
        return int(self.pos.shape[0])

    @property
    def poses(self) -> FArray:
        """(N, 4): x, y, z, yaw."""
        return np.column_stack([self.pos, self.yaw])

    def command(self, i: int, cmd: AttitudeCommand) -> None:
        self.cmds[i] = cmd

    def remove(self, i: int) -> None:
        self.removed[i] = True
        self.vel[i] = 0.0

    def restore(self, i: int) -> None:
        self.removed[i] = False

    def acceleration(self, i: int, t_s: float) -> FArray:
        """World acceleration of body i under its command at t_s (drag aside)."""
        c = self.cmds[i]
        live = c.armed and t_s - c.t_s <= self.cmd_timeout_s
        thrust = c.thrust / self.hover if live else 0.0
        return thrust_acceleration(c.roll, c.pitch, thrust, float(self.yaw[i]), self.g)

    def step(self, dt: float, t_s: float) -> None:
        """Advance every body by dt (exact for the linear drag under the held
        command), then add the velocity noise's displacement."""
        e = math.exp(-self.drag * dt)
        for i in range(self.n):
            if self.removed[i]:
                continue
            a = self.acceleration(i, t_s)
            c = self.cmds[i]
            live = c.armed and t_s - c.t_s <= self.cmd_timeout_s
            v_inf = a / self.drag
            v0 = self.vel[i]
            self.pos[i] = self.pos[i] + v_inf * dt + (v0 - v_inf) * (1.0 - e) / self.drag
            self.vel[i] = v_inf + (v0 - v_inf) * e
            if live:
                self.yaw[i] = math.remainder(float(self.yaw[i]) + c.yaw_rate * dt, 2 * math.pi)
            if self.velocity_noise_std > 0.0:
                self.pos[i] += self.velocity_noise_std * dt * self.rng.standard_normal(3)
            if self.pos[i, 2] <= 0.0:
                if not self.grounded[i]:
                    self.ground_contacts += 1
                self.grounded[i] = True
                self.pos[i, 2] = 0.0
                self.vel[i] = 0.0
            else:
                self.grounded[i] = False
