"""An independent float64 model of the quad-rotor position PID and of the
vehicle it flies, written from the documentation only.

Sources (nothing here calls the firmware or its binding, nor the harness's
plant hil/world/world_quad.py):

* the controller: the update equations at the top of
  firmware/include/covctl/pid.h (velocity filter, P + I - D on the
  measurement, the vector limit of the horizontal command, conditional
  integration, attitude from the acceleration command, yaw rate), the
  default tuning stated there, and the formats of firmware/docs/formats.md
  (every parameter is a Q16.16 number: :meth:`PidParams.quantised`);
* the frame: x East, y North, z Up, yaw counter-clockwise from East (pid.h;
  the Vicon pose (x, y, z, yaw) of thesis Sec. 6.4); the attitude signs
  are pid.h's: roll positive right side down (accelerates to the right of
  the heading), pitch positive nose up (accelerates backwards), yaw rate
  positive counter-clockwise, thrust 1 = m g.  The thesis itself states no
  roll/pitch sign (Sec. 6.4: "pitch and roll were fully stabilized by the
  commercial controller");
* the vehicle: a point mass whose thrust acts along the body z axis of
  Z-Y-X Euler angles, gravity, linear drag 0.3 /s (pid.h's design model),
  optionally the white velocity noise of thesis Sec. 6.5.

The controller model is exact arithmetic: where a branch of the update (an
integrator held or not) is decided by a quantity within the firmware's
rounding of its threshold, :meth:`ReferencePid.step` returns both
outcomes, and a comparison accepts either.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import numpy as np
import numpy.typing as npt

FArray = npt.NDArray[np.float64]
Q16 = 65536.0


def q16(x: float) -> float:
    """``x`` as a Q16.16 number holds it (nearest, formats.md)."""
    return round(x * Q16) / Q16


@dataclass(frozen=True)
class PidParams:
    """The controller's parameters in SI units (pid.h's config fields)."""

    dt: float = 1.0 / 33.0
    g: float = 9.80665
    kp_xy: float = 2.5
    ki_xy: float = 0.3
    kd_xy: float = 2.4
    kp_z: float = 4.0
    ki_z: float = 0.8
    kd_z: float = 3.2
    i_max_xy: float = 0.5
    i_max_z: float = 2.0
    i_zone_xy: float = 0.2
    i_zone_z: float = 0.2
    i_vel_zone: float = 0.02
    a_xy_max: float = 3.0
    a_up_max: float = 3.0
    a_down_max: float = 3.0
    tilt_max: float = 0.35
    thrust_min: float = 0.3
    thrust_max: float = 1.6
    k_yaw: float = 1.5
    yaw_rate_max: float = 1.0
    vel_alpha: float = 0.5

    def quantised(self) -> PidParams:
        """Every field as the firmware's Q16.16 config holds it."""
        return replace(self, **{f.name: q16(getattr(self, f.name)) for f in fields(self)})

    def as_dict(self) -> dict[str, float]:
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}


#: pid.h's stated default tuning (kp, ki, kd, zones, a_xy_max, tilt_max);
#: the other fields are the values pid_config_defaults documents by its
#: FX_RATIO constants (pid.c), which a test checks against the firmware.
DOCUMENTED = PidParams()


@dataclass(frozen=True)
class Rounding:
    """How far from its threshold a branch decision must be for the
    firmware's fixed point to decide it as exact arithmetic does: a few
    times the resolution of the quantity (formats.md: Q16.16, 1.5e-5, the
    velocity through a division and a filter, accelerations through the
    gains, angles through fixed_trig.h)."""

    pos: float = 1e-9  # errors are exact differences of Q16.16 inputs
    vel: float = 1e-4  # m/s
    acc: float = 1e-3  # m/s^2
    angle: float = 1e-4  # rad
    thrust: float = 1e-4
    integ: float = 1e-6  # m/s^2, the Q31.32 integrators


EXACT = Rounding(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class RefState:
    integ: tuple[float, float, float] = (0.0, 0.0, 0.0)
    prev: tuple[float, float, float] = (0.0, 0.0, 0.0)
    vel: tuple[float, float, float] = (0.0, 0.0, 0.0)
    primed: bool = False


@dataclass(frozen=True)
class RefCommand:
    """One update's output.  ``flags`` are the flags the update raises
    (pid.h's names, as the binding spells them), ``unsure`` those whose
    deciding quantity is within rounding of its threshold."""

    roll: float
    pitch: float
    yaw_rate: float
    thrust: float
    acc: tuple[float, float, float]
    vel: tuple[float, float, float]
    integ: tuple[float, float, float]
    flags: frozenset[str]
    unsure: frozenset[str]


def wrap(a: float) -> float:
    """``a`` in [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def clip(x: float, lo: float, hi: float) -> tuple[float, bool]:
    """(``x`` clipped to [lo, hi], whether it was)."""
    if x < lo:
        return lo, True
    if x > hi:
        return hi, True
    return x, False


class _Flags:
    """Flags with the robustness of their decisions."""

    def __init__(self) -> None:
        self.on: set[str] = set()
        self.unsure: set[str] = set()

    def set(self, name: str, value: bool, margin: float, tol: float) -> None:
        if margin < tol:
            self.unsure.add(name)
        if value:
            self.on.add(name)


class ReferencePid:
    """The position loop of pid.h in float64.

    :meth:`update` advances one state (for closed loops); :meth:`step` is
    the pure transition, returning every outcome the rounding allows."""

    def __init__(self, params: PidParams = DOCUMENTED, rounding: Rounding = EXACT) -> None:
        self.p = params
        self.r = rounding
        self.state = RefState()

    def update(self, target: npt.ArrayLike, pose: npt.ArrayLike) -> RefCommand:
        cmd, self.state = self.step(self.state, target, pose)[0]
        return cmd

    # -- the documented equations, one part each (overridable by a test)
    def velocity(
        self, st: RefState, p: tuple[float, float, float]
    ) -> tuple[tuple[float, float, float], bool]:
        """v = v + alpha ((p - p_prev) / dt - v); 0 on the first update."""
        if not st.primed:
            return (0.0, 0.0, 0.0), True
        a, dt = self.p.vel_alpha, self.p.dt
        v = tuple(st.vel[k] + a * ((p[k] - st.prev[k]) / dt - st.vel[k]) for k in range(3))
        return (v[0], v[1], v[2]), False

    def demand(self, e: float, i: float, v: float, axis: int) -> float:
        """u = kp e + I - kd v."""
        kp = self.p.kp_xy if axis < 2 else self.p.kp_z
        kd = self.p.kd_xy if axis < 2 else self.p.kd_z
        return kp * e + i - kd * v

    def attitude(self, u: tuple[float, float, float], yaw: float) -> tuple[float, float, float]:
        """(roll, pitch, thrust) before their limits: (a_f, a_l) the
        horizontal command in the heading frame, a_up = g + u_z."""
        g = self.p.g
        c, s = math.cos(yaw), math.sin(yaw)
        a_f = c * u[0] + s * u[1]
        a_l = -s * u[0] + c * u[1]
        a_up = g + u[2]
        pitch = -math.atan2(a_f, a_up)
        roll = math.atan2(-a_l, math.hypot(a_f, a_up))
        thrust = math.sqrt(a_f * a_f + a_l * a_l + a_up * a_up) / g
        return roll, pitch, thrust

    def yaw_rate(self, yaw_target: float, yaw: float) -> float:
        return self.p.k_yaw * wrap(yaw_target - yaw)

    # -- one update
    def step(
        self, st: RefState, target: npt.ArrayLike, pose: npt.ArrayLike
    ) -> list[tuple[RefCommand, RefState]]:
        P, R = self.p, self.r
        t = [float(x) for x in np.asarray(target, dtype=np.float64).reshape(-1)[:4]]
        q = [float(x) for x in np.asarray(pose, dtype=np.float64).reshape(-1)[:4]]
        t += [0.0] * (4 - len(t))
        q += [0.0] * (4 - len(q))
        p = (q[0], q[1], q[2])
        fl = _Flags()
        v, first = self.velocity(st, p)
        if first:
            fl.on.add("first")
        e = [t[k] - p[k] for k in range(3)]
        u_raw = [self.demand(e[k], st.integ[k], v[k], k) for k in range(3)]
        # |u_xy| <= a_xy_max as a vector, -a_down_max <= u_z <= a_up_max
        u = list(u_raw)
        n_xy = math.hypot(u[0], u[1])
        xy_lim = n_xy > P.a_xy_max
        fl.set("xy_limited", xy_lim, abs(n_xy - P.a_xy_max), R.acc)
        if xy_lim:
            u[0] *= P.a_xy_max / n_xy
            u[1] *= P.a_xy_max / n_xy
        u[2], z_lim = clip(u[2], -P.a_down_max, P.a_up_max)
        fl.set("z_limited", z_lim,
               min(abs(u_raw[2] + P.a_down_max), abs(u_raw[2] - P.a_up_max)), R.acc)
        roll0, pitch0, thrust0 = self.attitude((u[0], u[1], u[2]), q[3])
        roll, r_lim = clip(roll0, -P.tilt_max, P.tilt_max)
        pitch, p_lim = clip(pitch0, -P.tilt_max, P.tilt_max)
        tilt_lim = r_lim or p_lim
        fl.set("tilt_limited", tilt_lim,
               min(abs(abs(roll0) - P.tilt_max), abs(abs(pitch0) - P.tilt_max)), R.angle)
        thrust, th_lim = clip(thrust0, P.thrust_min, P.thrust_max)
        fl.set("thrust_limited", th_lim,
               min(abs(thrust0 - P.thrust_min), abs(thrust0 - P.thrust_max)), R.thrust)
        # a limited tilt or thrust limits the axes it shapes
        def dec(name: str, value: bool) -> tuple[bool, bool]:
            return value, name not in fl.unsure

        lim_xy = _any([dec("xy_limited", xy_lim), dec("tilt_limited", tilt_lim)])
        lim_z = _any([dec("z_limited", z_lim), dec("thrust_limited", th_lim)])
        # conditional integration: frozen if (limited and e u > 0) or
        # |e| > zone or |v| > i_vel_zone, each decision with its robustness
        choices: list[list[bool]] = []
        for k in range(3):
            zone = P.i_zone_xy if k < 2 else P.i_zone_z
            push = (e[k] > 0 and u_raw[k] > 0) or (e[k] < 0 and u_raw[k] < 0)
            push_sure = abs(e[k]) >= R.pos and abs(u_raw[k]) >= R.acc
            frozen, sure = _any([
                _all([lim_xy if k < 2 else lim_z, (push, push_sure)]),
                (abs(e[k]) > zone, abs(abs(e[k]) - zone) >= R.pos),
                (abs(v[k]) > P.i_vel_zone, abs(abs(v[k]) - P.i_vel_zone) >= R.vel),
            ])
            choices.append([frozen] if sure else [frozen, not frozen])
        yr0 = self.yaw_rate(t[3], q[3])
        yr, y_lim = clip(yr0, -P.yaw_rate_max, P.yaw_rate_max)
        fl.set("yaw_limited", y_lim, abs(abs(yr0) - P.yaw_rate_max), R.angle)
        if math.pi - abs(wrap(t[3] - q[3])) < R.angle:  # the wrap itself: sign unsure
            fl.unsure.add("yaw_limited")
        out: list[tuple[RefCommand, RefState]] = []
        for fz in _product(choices):
            f2 = _Flags()
            f2.on, f2.unsure = set(fl.on), set(fl.unsure)
            integ = list(st.integ)
            for k in range(3):
                if fz[k]:
                    continue
                ki = P.ki_xy if k < 2 else P.ki_z
                lim = P.i_max_xy if k < 2 else P.i_max_z
                integ[k] += ki * e[k] * P.dt
                if abs(integ[k]) >= lim - R.integ and abs(integ[k]) <= lim + R.integ:
                    f2.unsure.add("i_clamped")
                if abs(integ[k]) > lim:
                    integ[k] = math.copysign(lim, integ[k])
                    f2.on.add("i_clamped")
            if any(fz):
                f2.on.add("i_frozen")
            cmd = RefCommand(
                roll=roll, pitch=pitch, yaw_rate=yr, thrust=thrust,
                acc=(u[0], u[1], u[2]), vel=v, integ=(integ[0], integ[1], integ[2]),
                flags=frozenset(f2.on), unsure=frozenset(f2.unsure),
            )
            out.append((cmd, RefState(integ=cmd.integ, prev=p, vel=v, primed=True)))
        return out


def _any(terms: list[tuple[bool, bool]]) -> tuple[bool, bool]:
    """OR of (value, decided robustly) terms: robust if a robust term is
    true, or every term is false and robust."""
    value = any(v for v, _ in terms)
    if value:
        return True, any(v and ok for v, ok in terms)
    return False, all(ok for _, ok in terms)


def _all(terms: list[tuple[bool, bool]]) -> tuple[bool, bool]:
    """AND, likewise."""
    value = all(v for v, _ in terms)
    if not value:
        return False, any(not v and ok for v, ok in terms)
    return True, all(ok for _, ok in terms)


def _product(choices: list[list[bool]]) -> list[tuple[bool, ...]]:
    combos: list[tuple[bool, ...]] = [()]
    for c in choices:
        combos = [(*x, y) for x in combos for y in c]
    return combos


# ------------------------------------------------------------------ plant
def rot_x(a: float) -> FArray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> FArray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> FArray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def body_to_world(roll: float, pitch: float, yaw: float) -> FArray:
    """The rotation of a body (x forward, y left, z up) into East-North-Up,
    Z-Y-X: yaw about Up (counter-clockwise), then pitch, then roll.  With
    right-handed rotations about the body axes, a positive rotation about
    the forward axis lowers the right side (pid.h's positive roll), and a
    positive rotation about the left axis lowers the nose, so pid.h's
    nose-up pitch is the negative rotation about it."""
    return rot_z(yaw) @ rot_y(-pitch) @ rot_x(roll)


@dataclass
class PointMassQuad:
    """One vehicle: p' = v, v' = T g R e3 - g e3 - drag v + bias, yaw' = r,
    the attitude tracked at once, the command held over each period, RK4
    substeps (the thrust direction turns with the yaw within a period)."""

    pos: FArray
    yaw: float = 0.0
    vel: FArray = field(default_factory=lambda: np.zeros(3))
    drag: float = 0.3
    g: float = 9.80665
    bias: FArray = field(default_factory=lambda: np.zeros(3))  # m/s^2, a wind
    thrust_gain: float = 1.0  # the thrust the vehicle makes per commanded unit
    velocity_noise_std: float = 0.0  # m/s per axis (thesis Sec. 6.5: 1e-2)
    seed: int = 0
    substeps: int = 4

    def __post_init__(self) -> None:
        self.pos = np.array(self.pos, dtype=np.float64).reshape(3)
        self.vel = np.array(self.vel, dtype=np.float64).reshape(3)
        self.bias = np.array(self.bias, dtype=np.float64).reshape(3)
        self.rng = np.random.default_rng([self.seed, 0x9ACE])

    @property
    def pose(self) -> FArray:
        return np.array([*self.pos, self.yaw])

    def acceleration(self, roll: float, pitch: float, thrust: float, yaw: float,
                     vel: FArray) -> FArray:
        up = np.array([0.0, 0.0, 1.0])
        f = thrust * self.thrust_gain * self.g * (body_to_world(roll, pitch, yaw) @ up)
        return f - self.g * up - self.drag * vel + self.bias

    def step(self, roll: float, pitch: float, yaw_rate: float, thrust: float,
             dt: float) -> None:
        h = dt / self.substeps
        for _ in range(self.substeps):
            y0, p0, v0 = self.yaw, self.pos, self.vel

            def f(yaw: float, v: FArray) -> tuple[FArray, FArray]:
                return v, self.acceleration(roll, pitch, thrust, yaw, v)

            k1p, k1v = f(y0, v0)
            k2p, k2v = f(y0 + 0.5 * h * yaw_rate, v0 + 0.5 * h * k1v)
            k3p, k3v = f(y0 + 0.5 * h * yaw_rate, v0 + 0.5 * h * k2v)
            k4p, k4v = f(y0 + h * yaw_rate, v0 + h * k3v)
            self.pos = p0 + h / 6.0 * (k1p + 2 * k2p + 2 * k3p + k4p)
            self.vel = v0 + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
            self.yaw = y0 + h * yaw_rate
        if self.velocity_noise_std > 0.0:
            self.pos = self.pos + self.velocity_noise_std * dt * self.rng.standard_normal(3)
