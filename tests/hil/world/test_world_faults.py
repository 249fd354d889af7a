"""actuator_noise, measured where it is applied (hil/world/world_unicycle.py,
seeded): each wheel's achieved speed is the commanded one times
(1 + actuator_noise n), n standard normal, one draw per wheel per tick, so
achieved / commanded - 1 has standard deviation actuator_noise (chi-square
bounds, two-sided 1e-6, over 20000 ticks), and the body moves by the
achieved speeds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil.world.world_unicycle import UnicycleWorld
from tests.support.fault_stats import check_noise

N = 20000
ENV = np.array([[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]])
DT = 0.02


@pytest.mark.parametrize("sigma", [0.01, 0.1])
def test_actuator_noise_has_the_configured_relative_std(sigma: float) -> None:
    w = UnicycleWorld(env=ENV, poses=np.zeros((1, 3)), actuator_noise=sigma, seed=31)
    left, right = 0.1, -0.15
    rel = np.empty((N, 2))
    for k in range(N):
        w.poses[0] = (0.0, 0.0, 0.0)
        t = k * DT
        w.command(0, left, right, True, t)
        w.step(DT, t)
        b = w.boards[0]
        rel[k] = (b.measured_left / left - 1.0, b.measured_right / right - 1.0)
        # the body moved by the achieved speeds: forward (l + r) / 2, turn (r - l) / base
        om = (b.measured_right - b.measured_left) / w.base
        assert w.poses[0, 2] == pytest.approx(om * DT, abs=1e-12)
    check_noise(rel[:, 0], sigma, "left wheel")
    check_noise(rel[:, 1], sigma, "right wheel")
    assert abs(np.corrcoef(rel[:, 0], rel[:, 1])[0, 1]) < 0.04  # independent wheels


def test_no_noise_on_stopped_wheels_or_without_it() -> None:
    """A stopped (timed-out) board's wheels stay at 0; actuator_noise 0
    achieves exactly the command."""
    w = UnicycleWorld(env=ENV, poses=np.zeros((1, 3)), actuator_noise=0.1, seed=32)
    w.command(0, 0.1, 0.1, True, 0.0)
    w.step(DT, 10.0)  # 10 s after the command: timed out
    assert (w.boards[0].measured_left, w.boards[0].measured_right) == (0.0, 0.0)
    exact = UnicycleWorld(env=ENV, poses=np.zeros((1, 3)), seed=32)
    exact.command(0, 0.1, 0.12, True, 0.0)
    exact.step(DT, 0.0)
    assert (exact.boards[0].measured_left, exact.boards[0].measured_right) == (0.1, 0.12)
    assert math.isclose(exact.poses[0, 2], 0.02 / exact.base * DT, abs_tol=1e-15)
