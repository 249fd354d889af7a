"""The IR ring (hil/sensors/sensor_ir.py): range and bearing against the
geometry, the noise it adds, the frames it loses, and who is in range."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil.sensors.sensor_ir import IrRing

# robot 0 at the origin facing north; 1 east of it, 2 north-west, 3 far away
POSES = np.array([[0.0, 0.0, math.pi / 2], [0.5, 0.0, 0.0], [-0.3, 0.4, 1.0],
                  [3.0, 3.0, 0.0]])
ALIVE = [True, True, True, True]


def _by_pair(ring: IrRing, poses: np.ndarray = POSES,
             alive: list[bool] = ALIVE) -> dict[tuple[int, int], tuple[float, float]]:
    return {(s.observer, s.sender): (s.range_m, s.bearing) for s in ring.observe(poses, alive)}


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def test_range_and_bearing_from_geometry() -> None:
    got = _by_pair(IrRing(range_m=1.0))
    assert set(got) == {(0, 1), (1, 0), (0, 2), (2, 0), (1, 2), (2, 1)}
    for (i, j), (r, b) in got.items():
        dx, dy = POSES[j, :2] - POSES[i, :2]
        assert r == pytest.approx(math.hypot(dx, dy), abs=1e-12)
        assert b == pytest.approx(_wrap(math.atan2(dy, dx) - POSES[i, 2]), abs=1e-12)
        assert -math.pi <= b < math.pi
    # counter-clockwise from the heading: robot 0 faces north, robot 1 is east
    assert got[(0, 1)][1] == pytest.approx(-math.pi / 2)
    assert got[(0, 2)][1] == pytest.approx(math.atan2(0.3, 0.4))


def test_in_range_filter() -> None:
    ring = IrRing(range_m=0.5)
    assert ring.in_range(POSES, 0, ALIVE) == [1, 2]  # both at exactly 0.5 m: in range
    assert ring.in_range(POSES, 0, [True, False, True, True]) == [2]  # the dead are not seen
    assert ring.in_range(POSES, 3, ALIVE) == []
    assert IrRing(range_m=0.49).in_range(POSES, 0, ALIVE) == []
    assert (0, 1) not in _by_pair(ring, alive=[False, True, True, True])
    assert all(i != 3 and j != 3 for i, j in _by_pair(IrRing(range_m=1.0)))


def test_noise_std() -> None:
    poses = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    ring = IrRing(range_noise=0.02, bearing_noise=0.05, seed=3)
    r, b = [], []
    for _ in range(3000):
        for s in ring.observe(poses, [True, True]):
            if s.observer == 0:
                r.append(s.range_m)
                b.append(s.bearing)
    r_a, b_a = np.array(r), np.array(b)
    assert r_a.mean() == pytest.approx(1.0, abs=3 * 0.02 / math.sqrt(len(r)) + 1e-4)
    assert r_a.std() == pytest.approx(0.02, rel=0.06)
    assert b_a.mean() == pytest.approx(0.0, abs=3 * 0.05 / math.sqrt(len(b)))
    assert b_a.std() == pytest.approx(0.05, rel=0.06)


def test_loss_rate_over_many_draws() -> None:
    poses = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    ring = IrRing(loss=0.3, seed=5)
    n = 5000
    seen = sum(len(ring.observe(poses, [True, True])) for _ in range(n))
    assert ring.sightings == seen and ring.sightings + ring.lost == 2 * n
    assert ring.lost / (2 * n) == pytest.approx(0.3, abs=0.02)
    relayed = [ring.relay_lost() for _ in range(n)]
    assert sum(relayed) == ring.relays_lost and ring.relayed == n - ring.relays_lost
    assert ring.relays_lost / n == pytest.approx(0.3, abs=0.02)
    assert not any(IrRing(loss=0.0).relay_lost() for _ in range(100))


def test_seeded_and_range_saturated() -> None:
    a = [IrRing(range_noise=0.1, seed=9).observe(POSES, ALIVE) for _ in range(2)]
    assert a[0] == a[1]
    assert IrRing(range_noise=0.1, seed=10).observe(POSES, ALIVE) != a[0]
    far = np.array([[0.0, 0.0, 0.0], [70.0, 0.0, 0.0]])
    sightings = IrRing().observe(far, [True, True])
    assert [s.range_m for s in sightings] == [65.535, 65.535]  # the frame's mm field
