"""The SwarmBot bodies (hil/world/world_unicycle.py) against the closed
form: a straight line, a turn in place and an arc; the wheel-speed limit,
the motor board's timeout and enable, and the environment's boundary."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil.world.world_unicycle import UnicycleWorld

ENV = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]])


def world(x: float = 1.0, y: float = 1.0, h: float = 0.0, **kw: float) -> UnicycleWorld:
    return UnicycleWorld(env=ENV, poses=np.array([[x, y, h]]), **kw)


def run(w: UnicycleWorld, left: float, right: float, seconds: float, dt: float = 0.01) -> None:
    t = 0.0
    for _ in range(round(seconds / dt)):
        w.command(0, left, right, True, t)  # a fresh command every tick
        w.step(dt, t)
        t += dt


def test_straight_line() -> None:
    h = math.radians(30)
    w = world(h=h)
    run(w, 0.1, 0.1, 2.0)
    x, y, hh = w.poses[0]
    assert (x, y) == pytest.approx((1.0 + 0.2 * math.cos(h), 1.0 + 0.2 * math.sin(h)), abs=1e-9)
    assert hh == pytest.approx(h, abs=1e-12)
    b = w.boards[0]
    assert (b.measured_left, b.measured_right) == (0.1, 0.1)


def test_turn_in_place() -> None:
    w = world()
    run(w, -0.06, 0.06, 1.0)  # omega = 0.12 / 0.12 = 1 rad/s, v = 0
    x, y, h = w.poses[0]
    assert (x, y) == pytest.approx((1.0, 1.0), abs=1e-12)
    assert h == pytest.approx(1.0, abs=1e-9)
    run(w, 0.06, -0.06, 1.0)
    assert w.poses[0, 2] == pytest.approx(0.0, abs=1e-9)


def test_arc_and_heading_wraps() -> None:
    w = world(x=2.0, y=1.0, h=0.0)
    v, omega = 0.1, 0.5
    lw, rw = v - omega * 0.12 / 2, v + omega * 0.12 / 2
    t = 190 * 0.05  # 9.5 s: about three quarters of a circle
    run(w, lw, rw, t, dt=0.05)
    r = v / omega
    ex, ey = 2.0 + r * math.sin(omega * t), 1.0 + r * (1.0 - math.cos(omega * t))
    x, y, h = w.poses[0]
    assert (x, y) == pytest.approx((ex, ey), abs=1e-9)  # exact per tick: an arc
    assert h == pytest.approx(omega * t - 2.0 * math.pi, abs=1e-9)  # wrapped into [-pi, pi)


def test_wheel_limit() -> None:
    w = world(wheel_max=0.2)
    run(w, 0.5, 0.5, 1.0)
    assert w.poses[0, 0] == pytest.approx(1.2, abs=1e-9)  # at 0.2 m/s, not 0.5
    assert w.saturated == 100
    assert (w.boards[0].measured_left, w.boards[0].measured_right) == (0.2, 0.2)
    run(w, -0.5, 0.1, 0.1)
    assert w.boards[0].measured_left == -0.2 and w.boards[0].measured_right == 0.1


def test_timeout_and_enable_stop_the_wheels() -> None:
    w = world(cmd_timeout_s=0.5)
    w.command(0, 0.1, 0.1, True, 0.0)
    for k in range(8):  # 1 s with only the command at t = 0
        w.step(0.125, k * 0.125)
    # moved in the ticks at t = 0 .. 0.5 s (the command still fresh), then stopped
    assert w.poses[0, 0] == pytest.approx(1.0 + 0.1 * 0.125 * 5, abs=1e-12)
    assert w.boards[0].measured_left == 0.0
    w2 = world()
    w2.command(0, 0.1, 0.1, False, 0.0)
    w2.step(0.1, 0.0)
    assert w2.poses[0, 0] == 1.0
    w3 = world()
    w3.command(0, 0.1, 0.1, True, 0.0)
    w3.step(0.1, 0.0, moving=[False])
    assert w3.poses[0, 0] == 1.0


def test_boundary_cuts_the_move() -> None:
    w = world(x=3.95, y=2.0, wheel_max=1.0)
    run(w, 0.5, 0.5, 0.2)
    assert w.poses[0, 0] == pytest.approx(4.0) and w.poses[0, 1] == pytest.approx(2.0)
    assert w.boundary_hits > 0


def test_actuator_noise_is_seeded_and_relative() -> None:
    a, b = world(actuator_noise=0.1, seed=4), world(actuator_noise=0.1, seed=4)
    run(a, 0.1, 0.1, 0.5)
    run(b, 0.1, 0.1, 0.5)
    assert np.array_equal(a.poses, b.poses)
    assert a.boards[0].measured_left != 0.1
    assert abs(a.boards[0].measured_left - 0.1) < 0.1 * 0.1 * 5
