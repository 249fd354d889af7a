"""The quad-rotor position PID (covctl/pid.h) on a translational model.

The firmware loop runs at 33 Hz through ctypes and drives one body of the
harness's quad-rotor model (hil.world.world_quad.QuadWorld): a double
integrator with linear drag whose acceleration is the thrust vector of the
commanded roll, pitch and thrust (the flight controller tracks attitude
instantly), integrated exactly between updates.  Stated bounds (pid.h): a
1 m step settles within 2 cm in under 3.5 s horizontally and 3.0 s
vertically, with under 5 % overshoot.
Also: the attitude/thrust command is the exact inverse of the model's
thrust vector, the integrator removes a constant bias, anti-windup and
output limits.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pytest

from hil.bindings.pid_core import (
    Command,
    PidError,
    PositionPid,
    default_config,
    load_library,
)
from hil.world.world_quad import AttitudeCommand, QuadWorld, thrust_acceleration
from tests.support.reports import MaxRecorder

REC = MaxRecorder("pid_step_response")

SETTLE_TOL_M = 0.02
SETTLE_XY_S = 3.5
SETTLE_Z_S = 3.0
OVERSHOOT_MAX = 0.05


@pytest.fixture(scope="module", autouse=True)
def _report() -> Iterator[None]:
    yield
    REC.write()


def _quad(pos: list[float], yaw: float = 0.0) -> QuadWorld:
    """One quad-rotor body at ``pos`` (x, y, z), at rest."""
    return QuadWorld(pos=np.array([pos]), yaw=np.array([yaw]))


@dataclass(frozen=True)
class StepResponse:
    """A closed-loop run: times, positions (T, 3), yaws and the commands."""

    t: npt.NDArray[np.float64]
    pos: npt.NDArray[np.float64]
    yaw: npt.NDArray[np.float64]
    commands: list[Command]


def run_closed_loop(
    pid: PositionPid,
    quad: QuadWorld,
    target: npt.ArrayLike,
    duration: float,
    *,
    frozen: bool = False,
) -> StepResponse:
    """Drive body 0 of ``quad`` to ``target`` ([x, y, z, yaw]) for
    ``duration`` seconds at the PID's rate, each command held over one PID
    period (thrust 1 = m g becomes the hover fraction of full thrust, as the
    node sends it). ``frozen`` holds the vehicle in place (a tether: the
    commands are computed but do not move it)."""
    dt = pid.dt
    n = round(duration / dt)
    ts, ps, ys = [0.0], [quad.pos[0].copy()], [float(quad.yaw[0])]
    cmds: list[Command] = []
    for k in range(1, n + 1):
        cmd = pid.update(target, quad.poses[0])
        cmds.append(cmd)
        if not frozen:
            t_s = (k - 1) * dt
            quad.command(0, AttitudeCommand(roll=cmd.roll, pitch=cmd.pitch,
                                            yaw_rate=cmd.yaw_rate, thrust=cmd.thrust * quad.hover,
                                            armed=True, t_s=t_s))
            quad.step(dt, t_s)
        ts.append(k * dt)
        ps.append(quad.pos[0].copy())
        ys.append(float(quad.yaw[0]))
    return StepResponse(np.array(ts), np.array(ps), np.array(ys), cmds)


def _settle(r: StepResponse, axis: int, start: float, step: float) -> tuple[float, float]:
    """(overshoot as a fraction of the step, time after which the position
    stays within SETTLE_TOL_M of the target)."""
    x = (r.pos[:, axis] - start) / step
    over = max(0.0, float(x.max()) - 1.0)
    bad = np.flatnonzero(np.abs(r.pos[:, axis] - (start + step)) > SETTLE_TOL_M)
    assert bad.size == 0 or bad[-1] + 1 < len(r.t), "never settled"
    return over, float(r.t[bad[-1] + 1]) if bad.size else 0.0


@pytest.mark.parametrize(
    ("axis", "yaw"), [(0, 0.0), (1, 0.0), (0, 2.3), (1, -1.0)], ids=["x", "y", "x-yawed", "y-yawed"]
)
def test_horizontal_step_response(axis: int, yaw: float) -> None:
    pid = PositionPid()
    quad = _quad([0.0, 0.0, 1.0], yaw)
    target = np.array([0.0, 0.0, 1.0, yaw])
    target[axis] = 1.0
    r = run_closed_loop(pid, quad, target, 8.0)
    over, settle = _settle(r, axis, 0.0, 1.0)
    REC.record("xy_overshoot", over)
    REC.record("xy_settle_s", settle)
    assert over < OVERSHOOT_MAX, over
    assert settle < SETTLE_XY_S, settle
    other = 1 - axis
    assert np.abs(r.pos[:, other]).max() < 2e-3  # no cross-coupling
    assert np.abs(r.pos[:, 2] - 1.0).max() < 1e-2  # the tilt does not lose height
    assert all(c.sat_step == 0 for c in r.commands)


def test_vertical_step_response() -> None:
    pid = PositionPid()
    quad = _quad([0.5, -0.5, 1.0])
    r = run_closed_loop(pid, quad, [0.5, -0.5, 2.0, 0.0], 8.0)
    over, settle = _settle(r, 2, 1.0, 1.0)
    REC.record("z_overshoot", over)
    REC.record("z_settle_s", settle)
    assert over < OVERSHOOT_MAX, over
    assert settle < SETTLE_Z_S, settle
    assert np.abs(r.pos[:, :2] - [0.5, -0.5]).max() < 1e-3


def test_down_step_and_yaw() -> None:
    pid = PositionPid()
    quad = _quad([0.0, 0.0, 2.0], 0.0)
    r = run_closed_loop(pid, quad, [0.0, 0.0, 1.0, 1.0], 8.0)
    over, settle = _settle(r, 2, 2.0, -1.0)
    assert over < OVERSHOOT_MAX and settle < SETTLE_Z_S, (over, settle)
    assert abs(math.remainder(r.yaw[-1] - 1.0, 2 * math.pi)) < 1e-3


def test_waypoints_at_1hz_are_tracked() -> None:
    """The Algorithm 2 use: a new waypoint every second, 0.1 m apart."""
    pid = PositionPid()
    quad = _quad([0.0, 0.0, 1.0])
    target = np.array([0.0, 0.0, 1.0, 0.0])
    for _ in range(10):
        target[:3] += [0.06, -0.06, 0.05]
        run_closed_loop(pid, quad, target, 1.0)
    run_closed_loop(pid, quad, target, 3.0)
    assert float(np.linalg.norm(quad.pos[0] - target[:3])) < 0.01


def test_command_is_the_exact_inverse_of_the_thrust_vector() -> None:
    """Unlimited commands: the model's acceleration equals the commanded one."""
    pid = PositionPid()
    rng = np.random.default_rng(4)
    for _ in range(200):
        pose = np.array([*rng.uniform(-2, 2, 2), rng.uniform(0.5, 3), rng.uniform(-4, 4)])
        target = pose.copy()
        target[:3] += rng.uniform(-0.4, 0.4, 3)
        cmd = pid.update(target, pose)
        if cmd.flags & {"tilt_limited", "thrust_limited"}:
            continue
        a = thrust_acceleration(cmd.roll, cmd.pitch, cmd.thrust, pose[3])
        assert np.allclose(a, cmd.acc, atol=2e-4), (a, cmd.acc)


def test_integrator_removes_a_constant_bias() -> None:
    """A 0.3 m/s^2 wind and a 4 % thrust deficit: zero steady error."""

    class Biased(QuadWorld):
        def step(self, dt: float, t_s: float) -> None:
            self.cmds[0].thrust *= 0.96
            super().step(dt, t_s)
            self.vel[0] = self.vel[0] + np.array([0.3, -0.2, 0.0]) * dt

    pid = PositionPid()
    quad = Biased(pos=np.array([[0.0, 0.0, 1.0]]), yaw=np.zeros(1))
    run_closed_loop(pid, quad, [0.0, 0.0, 1.0, 0.0], 30.0)
    assert float(np.linalg.norm(quad.pos[0] - [0.0, 0.0, 1.0])) < 5e-3
    assert abs(pid.integrators[2]) > 0.3  # it is the integrator that holds the height


def test_anti_windup_while_saturated() -> None:
    """Tethered with the output saturated: the integrator does not run away.

    a_xy_max = 0.2 m/s^2 makes 0.15 m of error (inside the integration zone,
    at rest) saturate the horizontal command.  A plain integrator would
    reach ki e t = 0.3 * 0.15 * 15 = 0.68 (then i_max = 0.5); conditional
    integration holds it at zero, so after the release the vehicle flies
    exactly as one that was never held (same state: at rest, zero integral).
    """
    cfg = default_config(a_xy_max=0.2)
    target = [0.15, 0.0, 1.0, 0.0]
    pid = PositionPid(cfg)
    quad = _quad([0.0, 0.0, 1.0])
    held = run_closed_loop(pid, quad, target, 15.0, frozen=True)
    assert all("xy_limited" in c.flags for c in held.commands)
    assert all("i_frozen" in c.flags for c in held.commands[1:])
    assert abs(pid.integrators[0]) < 1e-6
    released = run_closed_loop(pid, quad, target, 10.0)
    fresh = run_closed_loop(PositionPid(cfg), _quad([0.0, 0.0, 1.0]),
                            target, 10.0)
    assert np.abs(released.pos - fresh.pos).max() < 1e-4


def test_integrator_bounded_by_i_max() -> None:
    """Unsaturated but held away: the integral stops at i_max."""
    cfg = default_config(i_zone_xy=1.0)
    pid = PositionPid(cfg)
    quad = _quad([0.0, 0.0, 1.0])
    held = run_closed_loop(pid, quad, [0.15, 0.0, 1.0, 0.0], 30.0, frozen=True)
    assert pid.integrators[0] == pytest.approx(0.5, abs=1e-9)
    assert "i_clamped" in held.commands[-1].flags
    assert not any("xy_limited" in c.flags for c in held.commands)


def test_output_limits_hold_for_any_input() -> None:
    cfg = default_config()
    pid = PositionPid(cfg)
    tilt = cfg.tilt_max / 65536
    lo, hi = cfg.thrust_min / 65536, cfg.thrust_max / 65536
    rate = cfg.yaw_rate_max / 65536
    a_xy = cfg.a_xy_max / 65536
    rng = np.random.default_rng(9)
    for _ in range(2000):
        pose = rng.uniform(-1000, 1000, 4) * rng.choice([1e-3, 1.0, 30.0])
        target = rng.uniform(-1000, 1000, 4) * rng.choice([1e-3, 1.0, 30.0])
        cmd = pid.update(target, pose)
        assert abs(cmd.roll) <= tilt + 1e-9 and abs(cmd.pitch) <= tilt + 1e-9
        assert lo - 1e-9 <= cmd.thrust <= hi + 1e-9
        assert abs(cmd.yaw_rate) <= rate + 1e-9
        assert math.hypot(cmd.acc[0], cmd.acc[1]) <= a_xy + 2e-4
        assert -cfg.a_down_max / 65536 - 1e-9 <= cmd.acc[2] <= cfg.a_up_max / 65536 + 1e-9
        assert np.all(np.abs(pid.integrators[:2]) <= cfg.i_max_xy / 65536 + 1e-9)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("dt", 0.0),
        ("dt", 2.0),
        ("kp_xy", -1.0),
        ("a_down_max", 9.9),
        ("tilt_max", 1.5),
        ("thrust_max", 0.9),
        ("thrust_min", 1.0),
        ("vel_alpha", 0.0),
        ("i_zone_z", -0.1),
    ],
)
def test_config_rejects_bad_values(field: str, value: float) -> None:
    overrides: dict[str, float] = {field: value}
    with pytest.raises(PidError):
        default_config(None, **overrides)


def test_uninitialised_config_is_rejected() -> None:
    import ctypes

    from hil.bindings.pid_core import Config, Output, Pose, State

    lib = load_library()
    cfg = Config()
    st = State()
    assert lib.pid_state_init(ctypes.byref(st), ctypes.byref(cfg)) == 6
    good = default_config(lib)
    assert lib.pid_state_init(ctypes.byref(st), ctypes.byref(good)) == 0
    out = Output()
    p = Pose()
    assert lib.pid_update(ctypes.byref(cfg), ctypes.byref(st), ctypes.byref(p), ctypes.byref(p),
                          ctypes.byref(out)) == 6
