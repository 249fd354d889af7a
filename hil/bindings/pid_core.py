"""ctypes binding of the quad-rotor position PID (covctl/pid.h).

The controller turns a waypoint and the Vicon pose into roll, pitch, yaw
rate and thrust normalised to the hover thrust (1 = m g) for a stabilised
flight controller.  The vehicle it is designed on is the harness's
quad-rotor model, hil/world/world_quad.py.
"""

from __future__ import annotations

import ctypes as C  # noqa: N812  (C.Structure reads like the C it mirrors)
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from hil.bindings.camera_core import load_library as load_camera_library
from hil.bindings.firmware_lib import check_abi
from hil.problem.qformat import FX_ONE, to_fx

Q32 = float(1 << 32)

FLAG_NAMES = {
    1 << 0: "first",
    1 << 1: "xy_limited",
    1 << 2: "z_limited",
    1 << 3: "tilt_limited",
    1 << 4: "thrust_limited",
    1 << 5: "yaw_limited",
    1 << 6: "i_frozen",
    1 << 7: "i_clamped",
    1 << 8: "saturated",
}

ERROR_NAMES = {
    1: "a required pointer is NULL",
    2: "dt must be in (0, 1] s and g > 0",
    3: "gains must be >= 0",
    4: "a limit is out of range",
    5: "vel_alpha must be in (0, 1]",
    6: "config or state not initialised",
}

GAINS = (
    "dt",
    "g",
    "kp_xy",
    "ki_xy",
    "kd_xy",
    "kp_z",
    "ki_z",
    "kd_z",
    "i_max_xy",
    "i_max_z",
    "i_zone_xy",
    "i_zone_z",
    "i_vel_zone",
    "a_xy_max",
    "a_up_max",
    "a_down_max",
    "tilt_max",
    "thrust_min",
    "thrust_max",
    "k_yaw",
    "yaw_rate_max",
    "vel_alpha",
)


class Pose(C.Structure):
    _fields_ = [("x", C.c_int32), ("y", C.c_int32), ("z", C.c_int32), ("yaw", C.c_int32)]


class Config(C.Structure):
    _fields_ = [*[(name, C.c_int32) for name in GAINS], ("magic", C.c_uint32)]


class State(C.Structure):
    _fields_ = [
        ("integ", C.c_int64 * 3),
        ("prev", C.c_int32 * 3),
        ("vel", C.c_int32 * 3),
        ("primed", C.c_uint8),
        ("updates", C.c_uint32),
        ("sat", C.c_uint32),
        ("magic", C.c_uint32),
    ]


class Output(C.Structure):
    _fields_ = [
        ("roll", C.c_int32),
        ("pitch", C.c_int32),
        ("yaw_rate", C.c_int32),
        ("thrust", C.c_int32),
        ("acc", C.c_int32 * 3),
        ("vel", C.c_int32 * 3),
        ("flags", C.c_uint32),
        ("sat_step", C.c_uint32),
    ]


class PidError(ValueError):
    """The firmware rejected a configuration or an update."""


def load_library() -> C.CDLL:
    """libcovctl.so with the PID's signatures (struct sizes checked)."""
    lib = load_camera_library()
    check_abi(lib, "camera_struct_size", ((7, Config), (8, State), (9, Output)), "pid ")
    lib.pid_config_defaults.restype = C.c_int
    lib.pid_config_defaults.argtypes = [C.POINTER(Config)]
    lib.pid_config_init.restype = C.c_int
    lib.pid_config_init.argtypes = [C.POINTER(Config)]
    lib.pid_state_init.restype = C.c_int
    lib.pid_state_init.argtypes = [C.POINTER(State), C.POINTER(Config)]
    lib.pid_update.restype = C.c_int
    lib.pid_update.argtypes = [
        C.POINTER(Config),
        C.POINTER(State),
        C.POINTER(Pose),
        C.POINTER(Pose),
        C.POINTER(Output),
    ]
    return lib


def default_config(lib: C.CDLL | None = None, **overrides: float) -> Config:
    """The firmware's default tuning, with fields overridden (SI floats)."""
    lib = lib or load_library()
    cfg = Config()
    rc = lib.pid_config_defaults(C.byref(cfg))
    if rc != 0:
        raise PidError(ERROR_NAMES.get(rc, str(rc)))
    for name, value in overrides.items():
        if name not in GAINS:
            raise KeyError(name)
        setattr(cfg, name, to_fx(value))
    rc = lib.pid_config_init(C.byref(cfg))
    if rc != 0:
        raise PidError(f"pid_config_init: {ERROR_NAMES.get(rc, str(rc))}")
    return cfg


@dataclass
class Command:
    """One update's output in SI units."""

    roll: float
    pitch: float
    yaw_rate: float
    thrust: float
    acc: npt.NDArray[np.float64]
    vel: npt.NDArray[np.float64]
    flags: set[str]
    sat_step: int


def _pose(p: npt.ArrayLike) -> Pose:
    a = np.asarray(p, dtype=np.float64).reshape(-1)
    yaw = float(a[3]) if a.size > 3 else 0.0
    return Pose(to_fx(a[0]), to_fx(a[1]), to_fx(a[2]), to_fx(yaw))


class PositionPid:
    """One quad-rotor's position loop in the firmware."""

    def __init__(self, cfg: Config | None = None, lib: C.CDLL | None = None) -> None:
        self.lib = lib or load_library()
        self.cfg = cfg if cfg is not None else default_config(self.lib)
        self.state = State()
        self.out = Output()
        rc = self.lib.pid_state_init(C.byref(self.state), C.byref(self.cfg))
        if rc != 0:
            raise PidError(f"pid_state_init: {ERROR_NAMES.get(rc, str(rc))}")

    @property
    def dt(self) -> float:
        return self.cfg.dt / FX_ONE

    @property
    def integrators(self) -> npt.NDArray[np.float64]:
        """The integral terms (m/s^2)."""
        return np.array(self.state.integ[:], dtype=np.float64) / Q32

    def update(self, target: npt.ArrayLike, pose: npt.ArrayLike) -> Command:
        """One 33 Hz update: ``target`` and ``pose`` are [x, y, z, yaw]."""
        t = _pose(target)
        p = _pose(pose)
        rc = self.lib.pid_update(
            C.byref(self.cfg), C.byref(self.state), C.byref(t), C.byref(p), C.byref(self.out)
        )
        if rc != 0:
            raise PidError(f"pid_update: {ERROR_NAMES.get(rc, str(rc))}")
        o = self.out
        return Command(
            roll=o.roll / FX_ONE,
            pitch=o.pitch / FX_ONE,
            yaw_rate=o.yaw_rate / FX_ONE,
            thrust=o.thrust / FX_ONE,
            acc=np.array(o.acc[:], dtype=np.float64) / FX_ONE,
            vel=np.array(o.vel[:], dtype=np.float64) / FX_ONE,
            flags={n for b, n in FLAG_NAMES.items() if o.flags & b},
            sat_step=int(o.sat_step),
        )
