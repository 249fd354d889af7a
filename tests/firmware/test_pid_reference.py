"""The firmware position PID (covctl/pid.h) against an independent float64
reference (tests/support/pid_reference.py, written from pid.h's equations
and formats.md, not from the binding) and on an independent plant (a
point mass under the documented attitude conventions, not the harness's
hil/world/world_quad.py).

* step by step: the same pose and target sequences (closed loops of the
  reference on its plant, with winds, thrust errors, Vicon-like noise,
  target jumps and randomised tunings) go to both; every output, the
  velocity estimate and the integrators agree within stated tolerances,
  and the limit flags agree wherever the deciding quantity is not within
  rounding of its threshold;
* the comparison fails for a reference with one sign flipped or one gain
  scaled by 1.01;
* the firmware flies the independent plant: hover, step responses, and the
  signs pid.h documents (positive pitch accelerates backwards, positive
  roll to the right of the heading).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt
import pytest

from hil.bindings.pid_core import Command, PositionPid, default_config, load_library
from hil.world.world_quad import thrust_acceleration
from tests.support.pid_reference import (
    DOCUMENTED,
    PidParams,
    PointMassQuad,
    RefCommand,
    ReferencePid,
    RefState,
    Rounding,
    body_to_world,
    q16,
)

FArray = npt.NDArray[np.float64]

#: Tolerances of the step-by-step comparison, each under 10x the worst
#: deviation measured over the N_CASES cases (|firmware - reference|):
TOL = {
    "roll": 1e-4,  # measured 1.41e-5 rad
    "pitch": 1e-4,  # 1.39e-5 rad
    "yaw_rate": 1e-4,  # 1.29e-5 rad/s
    "thrust": 1e-4,  # 1.53e-5 (of m g)
    "acc": 5e-4,  # 8.95e-5 m/s^2 (the velocity's rounding times kd up to 5)
    "vel": 2e-4,  # 2.83e-5 m/s
    "integ": 1e-7,  # 1.38e-8 m/s^2
}
N_CASES = 160
N_STEPS = 120
LIMIT_FLAGS = ("xy_limited", "z_limited", "tilt_limited", "thrust_limited", "yaw_limited")


@dataclass(frozen=True)
class Case:
    params: PidParams
    targets: FArray  # (S, 4)
    poses: FArray  # (S, 4), on the Q16.16 grid


def _random_params(rng: np.random.Generator) -> PidParams:
    u = rng.uniform
    return PidParams(
        kp_xy=u(1, 5), ki_xy=u(0, 1), kd_xy=u(1, 4), kp_z=u(2, 8), ki_z=u(0, 2), kd_z=u(1, 5),
        i_max_xy=u(0.1, 1), i_max_z=u(0.5, 3), i_zone_xy=u(0.05, 0.5), i_zone_z=u(0.05, 0.5),
        i_vel_zone=u(0.005, 0.1), a_xy_max=u(0.5, 6), a_up_max=u(1, 6), a_down_max=u(1, 9),
        tilt_max=u(0.1, 0.6), thrust_min=u(0, 0.95), thrust_max=u(1.05, 2), k_yaw=u(0.5, 4),
        yaw_rate_max=u(0.2, 2), vel_alpha=u(0.2, 1),
    ).quantised()


def _grid(x: FArray) -> FArray:
    return np.round(x * 65536.0) / 65536.0


def make_case(seed: int) -> Case:
    """A closed loop of the reference on its plant: even seeds the
    documented tuning, odd ones a random one; a wind, a thrust error, a
    start 5 cm to 4 m off, Vicon noise, perhaps a target jump.  One seed in
    four holds the vehicle still (tethered) near its target, so that the
    integrators run into their bounds."""
    rng = np.random.default_rng([seed, 0x51D])
    params = DOCUMENTED.quantised() if seed % 2 == 0 else _random_params(rng)
    tethered = seed % 4 == 3
    target = np.array([*rng.uniform(-3, 3, 2), rng.uniform(0.5, 3), rng.uniform(-math.pi, math.pi)])
    off = rng.normal(size=3)
    off *= rng.choice([0.05, 0.15, 1.0, 4.0]) / np.linalg.norm(off)
    if tethered:  # each axis inside its integration zone
        zone = np.array([params.i_zone_xy, params.i_zone_xy, params.i_zone_z])
        off = rng.uniform(-0.95, 0.95, 3) * zone
    plant = PointMassQuad(
        pos=target[:3] + off, yaw=float(rng.uniform(-math.pi, math.pi)),
        vel=rng.normal(scale=0.2, size=3) * rng.integers(0, 2),
        bias=np.array([*rng.uniform(-0.4, 0.4, 2), rng.uniform(-0.5, 0.5)]),
        thrust_gain=float(rng.uniform(0.95, 1.05)),
    )
    noise = float(rng.choice([0.0, 1e-5] if tethered else [0.0, 1e-4, 1e-3]))
    jump = int(rng.integers(N_STEPS // 3, N_STEPS)) if rng.random() < 0.5 else N_STEPS
    if tethered:
        plant.vel[:] = 0.0
        jump = N_STEPS
    ref = ReferencePid(params)
    targets, poses = [], []
    for k in range(N_STEPS):
        if k == jump:
            target = target + np.array([*rng.normal(scale=1.0, size=3), rng.normal()])
            target[2] = max(target[2], 0.3)
        pose = _grid(plant.pose + np.append(rng.normal(scale=noise, size=3), 0.0))
        pose[3] = q16(math.remainder(pose[3], 2 * math.pi))
        t = _grid(target)
        targets.append(t)
        poses.append(pose)
        c = ref.update(t, pose)
        if not tethered:
            plant.step(c.roll, c.pitch, c.yaw_rate, c.thrust, params.dt)
        if not np.all(np.abs(plant.pos) < 200.0):
            break
    return Case(params, np.array(targets), np.array(poses))


@dataclass
class Comparison:
    cases: int = 0
    steps: int = 0
    worst: dict[str, float] = field(default_factory=lambda: dict.fromkeys(TOL, 0.0))
    failures: int = 0  # steps no reference outcome matched within TOL
    first_failure: str = ""
    flags: Counter[str] = field(default_factory=Counter)  # firmware flags, compared steps
    limited_steps: int = 0  # steps with any command limit
    limited_cases: int = 0  # cases with a limited step
    integrating_steps: int = 0  # steps where some integrator moved
    branched_steps: int = 0  # steps with two outcomes (a decision within rounding)
    saturated: int = 0


def _deviation(fw: Command, fw_integ: FArray, ref: RefCommand) -> dict[str, float]:
    return {
        "roll": abs(fw.roll - ref.roll),
        "pitch": abs(fw.pitch - ref.pitch),
        "yaw_rate": abs(fw.yaw_rate - ref.yaw_rate),
        "thrust": abs(fw.thrust - ref.thrust),
        "acc": float(np.abs(fw.acc - ref.acc).max()),
        "vel": float(np.abs(fw.vel - ref.vel).max()),
        "integ": float(np.abs(fw_integ - ref.integ).max()),
    }


def _flags_agree(fw: Command, ref: RefCommand) -> bool:
    known = {"first", *LIMIT_FLAGS, "i_frozen", "i_clamped"} - ref.unsure
    return (fw.flags & known) == (ref.flags & known)


def compare(
    cases: list[Case], make_ref: Callable[[PidParams], ReferencePid], *, stop: bool = False
) -> Comparison:
    """Both controllers over every case; the reference keeps every outcome
    its rounding allows that still matches the firmware.  ``stop``: return
    at the first step where none does."""
    lib = load_library()
    res = Comparison()
    for case in cases:
        pid = PositionPid(default_config(lib, **case.params.as_dict()), lib)
        ref = make_ref(case.params)
        states = [RefState()]
        res.cases += 1
        prev_integ = np.zeros(3)
        limited = 0
        for k, (t, p) in enumerate(zip(case.targets, case.poses, strict=True)):
            fw = pid.update(t, p)
            fw_integ = pid.integrators
            res.steps += 1
            res.flags.update(fw.flags)
            limited += bool(fw.flags & set(LIMIT_FLAGS))
            res.integrating_steps += bool(np.any(fw_integ != prev_integ))
            res.saturated += fw.sat_step != 0
            prev_integ = fw_integ
            best: tuple[float, dict[str, float], RefState] | None = None
            keep: list[RefState] = []
            outcomes = [o for s in states for o in ref.step(s, t, p)]
            res.branched_steps += len(outcomes) > len(states)
            for cmd, nxt in outcomes:
                dev = _deviation(fw, fw_integ, cmd)
                score = max(dev[q] / TOL[q] for q in TOL)
                if not _flags_agree(fw, cmd):
                    score = max(score, 1e9)
                if score <= 1.0:
                    keep.append(nxt)
                if best is None or score < best[0]:
                    best = (score, dev, nxt)
            assert best is not None
            for q, d in best[1].items():
                res.worst[q] = max(res.worst[q], d)
            if not keep:
                res.failures += 1
                if not res.first_failure:
                    res.first_failure = f"case {res.cases - 1} step {k}: {best[1]} {fw.flags}"
                keep = [best[2]]
                if stop:
                    return res
            states = keep[:8]
        res.limited_steps += limited
        res.limited_cases += limited > 0
    return res


@pytest.fixture(scope="module")
def cases() -> list[Case]:
    return [make_case(s) for s in range(N_CASES)]


def test_firmware_defaults_are_the_documented_tuning() -> None:
    """pid_config_defaults holds pid.h's tuning, each value rounded down to
    Q16.16 (FX_RATIO truncates): the period 1/33 s is 1985 LSB (0.0302887 s,
    4.7e-4 below 1/33), g 642688, ki_xy 19660, tilt_max 22937 ..."""
    cfg = default_config()
    for name, value in DOCUMENTED.as_dict().items():
        assert getattr(cfg, name) == math.floor(value * 65536), name


def test_firmware_matches_the_reference_step_by_step(cases: list[Case]) -> None:
    res = compare(cases, lambda p: ReferencePid(p, Rounding()))
    print(res)
    assert res.cases == N_CASES
    assert res.steps >= 0.95 * N_CASES * N_STEPS
    assert res.failures == 0, res.first_failure
    assert res.saturated == 0
    # what the comparison went through
    assert res.limited_steps >= 2000, res.limited_steps
    for flag in LIMIT_FLAGS:
        assert res.flags[flag] >= 200, (flag, res.flags[flag])
    assert res.flags["i_clamped"] >= 100
    assert res.integrating_steps >= 2000
    for q, d in res.worst.items():
        assert d <= TOL[q]
    assert res.limited_cases >= N_CASES // 2, res.limited_cases
    # decisions within rounding of their threshold (either outcome accepted)
    assert res.branched_steps <= 0.01 * res.steps, res.branched_steps


# ------------------------------------------------- the check can fail
class _Flip(ReferencePid):
    """A reference with one sign wrong."""

    which = ""

    def attitude(self, u: tuple[float, float, float], yaw: float) -> tuple[float, float, float]:
        if self.which == "heading":  # the heading rotation the wrong way round
            yaw = -yaw
        roll, pitch, thrust = super().attitude(u, yaw)
        if self.which == "roll":
            roll = -roll
        if self.which == "pitch":
            pitch = -pitch
        return roll, pitch, thrust

    def demand(self, e: float, i: float, v: float, axis: int) -> float:
        if self.which == "kd_sign":
            v = -v
        return super().demand(e, i, v, axis)

    def yaw_rate(self, yaw_target: float, yaw: float) -> float:
        r = super().yaw_rate(yaw_target, yaw)
        return -r if self.which == "yaw_rate" else r


def _flipped(which: str) -> Callable[[PidParams], ReferencePid]:
    def make(p: PidParams) -> ReferencePid:
        ref = _Flip(p, Rounding())
        ref.which = which
        return ref
    return make


def _scaled(name: str) -> Callable[[PidParams], ReferencePid]:
    def make(p: PidParams) -> ReferencePid:
        return ReferencePid(replace(p, **{name: getattr(p, name) * 1.01}), Rounding())
    return make


MUTANTS = {
    **{f"{n}*1.01": _scaled(n) for n in
       ("kp_xy", "ki_xy", "kd_xy", "kp_z", "ki_z", "kd_z", "vel_alpha", "k_yaw", "a_xy_max",
        "tilt_max")},
    **{f"{w} sign": _flipped(w) for w in ("roll", "pitch", "heading", "kd_sign", "yaw_rate")},
}


@pytest.mark.parametrize("name", list(MUTANTS))
def test_comparison_fails_for_a_wrong_reference(cases: list[Case], name: str) -> None:
    """The same comparison against a reference with one error: some step
    matches no outcome of it (the first 40 cases, stopping there)."""
    res = compare(cases[:40], MUTANTS[name], stop=True)
    assert res.failures >= 1, name


# ------------------------------------------- the independent plant
def test_plant_follows_the_documented_attitude_signs() -> None:
    """pid.h: positive roll lowers the right side and accelerates to the
    right of the heading, positive pitch raises the nose and accelerates
    backwards; thrust 1 = m g balances gravity."""
    plant = PointMassQuad(pos=np.zeros(3), drag=0.3)

    def acc(roll: float, pitch: float, yaw: float) -> FArray:
        return plant.acceleration(roll, pitch, 1.0, yaw, np.zeros(3))

    s = 9.80665 * math.sin(0.1)
    assert np.allclose(acc(0.0, 0.0, 0.7), 0.0, atol=1e-12)
    # heading East (yaw 0): backwards is West, right is South
    assert np.allclose(acc(0.0, 0.1, 0.0)[:2], [-s, 0.0], atol=1e-12)
    assert np.allclose(acc(0.1, 0.0, 0.0)[:2], [0.0, -s], atol=1e-12)
    # heading North (yaw pi/2): backwards is South, right is East
    assert np.allclose(acc(0.0, 0.1, math.pi / 2)[:2], [0.0, -s], atol=1e-12)
    assert np.allclose(acc(0.1, 0.0, math.pi / 2)[:2], [s, 0.0], atol=1e-12)
    # the body's z axis, roll about the body's forward axis
    fwd = body_to_world(0.3, 0.0, 0.0) @ [1.0, 0.0, 0.0]
    assert np.allclose(fwd, [1.0, 0.0, 0.0])


def test_harness_plant_agrees_with_the_independent_one() -> None:
    """hil/world/world_quad.py's thrust vector is the independent plant's."""
    rng = np.random.default_rng(11)
    plant = PointMassQuad(pos=np.zeros(3))
    worst = 0.0
    for _ in range(500):
        roll, pitch = rng.uniform(-1.2, 1.2, 2)
        yaw, thrust = rng.uniform(-4, 4), rng.uniform(0, 2)
        a = plant.acceleration(roll, pitch, thrust, yaw, np.zeros(3))
        worst = max(worst, float(np.abs(thrust_acceleration(roll, pitch, thrust, yaw) - a).max()))
    assert worst < 1e-12, worst  # measured 3.6e-15 m/s^2


def fly(
    pid: PositionPid | ReferencePid, plant: PointMassQuad, target: list[float], duration: float
) -> tuple[FArray, FArray, list[float]]:
    """The loop at 33 Hz on ``plant``: (times, poses (T, 4), the first
    command's roll, pitch, yaw rate and thrust)."""
    dt = 1.0 / 33.0
    ts, poses, first = [0.0], [plant.pose], []
    for k in range(round(duration / dt)):
        c = pid.update(target, plant.pose)
        if k == 0:
            first = [c.roll, c.pitch, c.yaw_rate, c.thrust]
        plant.step(c.roll, c.pitch, c.yaw_rate, c.thrust, dt)
        ts.append((k + 1) * dt)
        poses.append(plant.pose)
    return np.array(ts), np.array(poses), first


def _settle(t: FArray, x: FArray, start: float, end: float) -> tuple[float, float]:
    """(overshoot as a fraction of the step, time from which |x - end| <= 2 cm)."""
    over = max(0.0, float(((x - start) / (end - start)).max()) - 1.0)
    bad = np.flatnonzero(np.abs(x - end) > 0.02)
    assert bad.size and bad[-1] + 1 < len(t), "never left or never settled"
    return over, float(t[bad[-1] + 1])


def test_firmware_hovers_on_the_independent_plant() -> None:
    """At the waypoint at rest: thrust 1 (m g) and level, so it stays; with
    thesis Sec. 6.5's velocity noise (covariance 1e-4 I_3 m^2/s^2) it stays
    within 1 cm (20 s)."""
    target = [1.0, -2.0, 1.5, 0.7]
    plant = PointMassQuad(pos=np.array(target[:3]), yaw=0.7)
    _, poses, first = fly(PositionPid(), plant, target, 10.0)
    assert abs(first[3] - 1.0) < 1e-4 and abs(first[0]) < 1e-4 and abs(first[1]) < 1e-4
    assert np.abs(poses[:, :3] - target[:3]).max() < 1e-4  # measured 0: thrust exactly 1
    plant = PointMassQuad(pos=np.array(target[:3]), yaw=0.7, velocity_noise_std=0.01)
    _, poses, _ = fly(PositionPid(), plant, target, 20.0)
    assert np.abs(poses[:, :3] - target[:3]).max() < 1e-2  # measured 2.4e-3 m


def test_firmware_holds_against_wind_and_thrust_deficit() -> None:
    """0.3 m/s^2 of wind, 4 % less thrust than commanded: the integrators
    take the position back to within 5 mm (30 s)."""
    plant = PointMassQuad(pos=np.array([0.0, 0.0, 1.0]), bias=np.array([0.3, -0.2, 0.0]),
                          thrust_gain=0.96)
    pid = PositionPid()
    _, poses, _ = fly(pid, plant, [0.0, 0.0, 1.0, 0.0], 30.0)
    err = float(np.linalg.norm(poses[-1, :3] - [0.0, 0.0, 1.0]))
    assert err < 5e-3, err  # measured 3.6e-3 m (the integrators converge slowly)
    # the integrators hold the wind and the deficit: I = -bias, g (1/0.96 - 1)
    held = [-0.3, 0.2, 9.80665 * (1 / 0.96 - 1)]
    assert np.allclose(pid.integrators, held, atol=0.02)  # measured 6e-3


# (axis, yaw, step): what the first command must be, in pid.h's signs
SIGN_CASES = [
    (0, 0.0, 1.0, "pitch", -1),  # East while facing East: nose down
    (0, 0.0, -1.0, "pitch", 1),  # West while facing East: nose up
    (1, 0.0, 1.0, "roll", -1),  # North while facing East: to the left, left side down
    (0, math.pi / 2, 1.0, "roll", 1),  # East while facing North: to the right
    (1, math.pi / 2, 1.0, "pitch", -1),  # North while facing North: nose down
    (1, 2.3, -1.0, "", 0),  # a heading between the axes: only the response
    (2, 0.4, 1.0, "thrust", 1),  # up: more than the hover thrust
    (2, -1.0, -1.0, "thrust", -1),
]


@pytest.mark.parametrize(("axis", "yaw", "step", "signal", "sign"), SIGN_CASES)
@pytest.mark.parametrize("controller", ["firmware", "reference"])
def test_step_response_on_the_independent_plant(
    controller: str, axis: int, yaw: float, step: float, signal: str, sign: int
) -> None:
    """A 1 m step from rest: the first command has pid.h's sign, the
    vehicle moves the right way, settles within 2 cm in under 3.5 s
    (horizontal) or 3.0 s (vertical) with under 5 % overshoot (pid.h's
    bounds), and does not move on the other axes."""
    start = np.array([0.5, -0.5, 1.5])
    target = [*start, yaw]
    target[axis] += step
    plant = PointMassQuad(pos=start, yaw=yaw)
    pid = PositionPid() if controller == "firmware" else ReferencePid()
    t, poses, first = fly(pid, plant, target, 8.0)
    value = dict(zip(("roll", "pitch", "yaw_rate", "thrust"), first, strict=True))
    if signal == "thrust":
        assert np.sign(value["thrust"] - 1.0) == sign
    elif signal:
        assert np.sign(value[signal]) == sign, value
    assert np.sign(poses[5, axis] - start[axis]) == np.sign(step)
    over, settle = _settle(t, poses[:, axis], start[axis], target[axis])
    assert over < 0.05, over  # measured 0.09 % (x, y), 0.05 % (z)
    # measured: firmware 2.85 s (x, y), 2.46 s (z); reference 2.82 s, 2.46 s
    assert settle < (3.0 if axis == 2 else 3.5), settle
    others = [a for a in range(3) if a != axis]
    assert np.abs(poses[:, others] - start[others]).max() < 1e-4  # measured 8.0e-6 m
    assert abs(math.remainder(float(poses[-1, 3]) - yaw, 2 * math.pi)) < 1e-3


def test_yaw_rate_is_counter_clockwise() -> None:
    """A target yaw 0.5 rad counter-clockwise of the heading: positive yaw
    rate, and the yaw reaches it; across -pi/pi the short way."""
    for yaw0, yaw1 in ((0.0, 0.5), (3.0, -3.0)):
        plant = PointMassQuad(pos=np.array([0.0, 0.0, 1.0]), yaw=yaw0)
        _, poses, first = fly(PositionPid(), plant, [0.0, 0.0, 1.0, yaw1], 6.0)
        assert first[2] > 0.0
        assert abs(math.remainder(float(poses[-1, 3]) - yaw1, 2 * math.pi)) < 1e-3
