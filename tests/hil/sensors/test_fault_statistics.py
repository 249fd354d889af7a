"""The injected sensor faults of the HIL scenarios, measured where they are
applied (seeded): the SwarmBot overhead camera (camera_noise,
camera_heading_noise, camera_latency_ms, camera_dropout), IR ring
(ir_range_noise, ir_bearing_noise, ir_loss), light sensor (light_noise)
and the quad-rotors' Vicon (vicon_noise, vicon_yaw_noise,
vicon_latency_ms, vicon_dropout).

Noise: the sample standard deviation of 20000 errors against the truth is
within the chi-square bounds of the configured value (two-sided, 1e-6:
+-2.5 % at n = 20000), the mean within its normal bound, and a fault
leaves the other quantities exact.  Latency: the fix delivered at t is the
truth at t - latency.  Loss: the count lost is within the binomial bounds
(1e-6) of the configured rate, and sent + lost is everything offered.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pytest

from hil.problem.coverage_params import CoverageParams
from hil.sensors.sensor_camera import OverheadCamera
from hil.sensors.sensor_ir import IrRing
from hil.sensors.sensor_light import Light, LightSensor, TrueField
from hil.sensors.sensor_vicon import Vicon
from tests.support.fault_stats import check_noise, check_rate

FArray = npt.NDArray[np.float64]
N = 20000


def _wrap(a: FArray) -> FArray:
    return (a + math.pi) % (2 * math.pi) - math.pi


# ------------------------------------------------------------ camera
CAM_POSES = np.array([[0.3, 0.4, 0.2], [-1.0, 2.0, -2.5], [1.5, -0.5, 3.1], [0.0, 0.0, -3.1]])


def _camera_errors(cam: OverheadCamera, ticks: int) -> FArray:
    """(fixes, 3): x, y and heading errors of every fix against the truth."""
    err = []
    for k in range(ticks):
        for f in cam.capture(20 * k, CAM_POSES):
            x, y, h = CAM_POSES[f.robot]
            err.append((f.x - x, f.y - y, f.heading - h))
    e = np.array(err)
    e[:, 2] = _wrap(e[:, 2])
    return e


@pytest.mark.parametrize("sigma", [0.005, 0.05])
def test_camera_noise_has_the_configured_std(sigma: float) -> None:
    e = _camera_errors(OverheadCamera(noise=sigma, seed=3), N // 4)
    assert e.shape[0] == N
    check_noise(e[:, 0], sigma, "x")
    check_noise(e[:, 1], sigma, "y")
    assert abs(np.corrcoef(e[:, 0], e[:, 1])[0, 1]) < 0.04  # independent axes (5.6 sigma)
    assert np.abs(e[:, 2]).max() < 1e-12  # the heading untouched (the wrap aside)


@pytest.mark.parametrize("sigma", [0.01, 0.2])
def test_camera_heading_noise_has_the_configured_std(sigma: float) -> None:
    e = _camera_errors(OverheadCamera(heading_noise=sigma, seed=4), N // 4)
    check_noise(e[:, 2], sigma, "heading")
    assert np.abs(e[:, :2]).max() < 1e-12


@pytest.mark.parametrize("dropout", [0.05, 0.3])
def test_camera_dropout_at_the_configured_rate(dropout: float) -> None:
    cam = OverheadCamera(dropout=dropout, seed=5)
    ticks = N // 4
    got = sum(len(cam.capture(20 * k, CAM_POSES)) for k in range(ticks))
    assert got == cam.sent and got + cam.dropped == N
    check_rate(cam.dropped, N, dropout, "camera dropout")


@pytest.mark.parametrize(("latency_ms", "tick_ms"), [(0, 20), (60, 20), (100, 20), (50, 20)])
def test_camera_latency_delays_the_truth(latency_ms: int, tick_ms: int) -> None:
    """Robots moving at 1 m/s East and 2 m/s South: the fix delivered at t
    is the truth captured at t - latency (the latency rounded up to a
    whole tick, the camera running once per tick)."""
    cam = OverheadCamera(latency_ms=latency_ms, seed=6)
    delay = math.ceil(latency_ms / tick_ms) * tick_ms
    delivered = 0
    for k in range(200):
        t = tick_ms * k
        truth = CAM_POSES + np.array([t / 1000.0, -2 * t / 1000.0, 0.0])
        fixes = cam.capture(t, truth)
        if t < delay:
            assert fixes == []
            continue
        assert sorted(f.robot for f in fixes) == [0, 1, 2, 3]
        then = CAM_POSES + np.array([(t - delay) / 1000.0, -2 * (t - delay) / 1000.0, 0.0])
        for f in fixes:
            assert f.t_us == (t - delay) * 1000
            assert (f.x, f.y) == pytest.approx(tuple(then[f.robot, :2]), abs=1e-12)
            delivered += 1
    assert delivered == 4 * (200 - delay // tick_ms)


# ------------------------------------------------------------ IR ring
# six robots on a hexagon of side 1 m (30 sightings a call), headings mixed
IR_POSES = np.array([[math.cos(k * math.pi / 3), math.sin(k * math.pi / 3), 1.1 * k - 2.5]
                     for k in range(6)])
IR_ALIVE = [True] * 6
IR_PAIRS = 30


def _ir_errors(ring: IrRing, calls: int) -> FArray:
    err = []
    for _ in range(calls):
        for s in ring.observe(IR_POSES, IR_ALIVE):
            d = IR_POSES[s.sender, :2] - IR_POSES[s.observer, :2]
            err.append((s.range_m - math.hypot(*d),
                        s.bearing - (math.atan2(d[1], d[0]) - IR_POSES[s.observer, 2])))
    e = np.array(err)
    e[:, 1] = _wrap(e[:, 1])
    return e


@pytest.mark.parametrize("sigma", [0.01, 0.1])
def test_ir_range_noise_has_the_configured_std(sigma: float) -> None:
    e = _ir_errors(IrRing(range_noise=sigma, seed=7), N // IR_PAIRS + 1)
    assert e.shape[0] >= N
    check_noise(e[:, 0], sigma, "range")  # 1 m and more: 10 sigma from the clip at 0
    assert np.abs(e[:, 1]).max() < 1e-12


@pytest.mark.parametrize("sigma", [0.02, 0.3])
def test_ir_bearing_noise_has_the_configured_std(sigma: float) -> None:
    e = _ir_errors(IrRing(bearing_noise=sigma, seed=8), N // IR_PAIRS + 1)
    check_noise(e[:, 1], sigma, "bearing")
    assert np.abs(e[:, 0]).max() < 1e-12


@pytest.mark.parametrize("loss", [0.02, 0.4])
def test_ir_loss_at_the_configured_rate(loss: float) -> None:
    ring = IrRing(loss=loss, seed=9)
    calls = N // IR_PAIRS + 1
    seen = sum(len(ring.observe(IR_POSES, IR_ALIVE)) for _ in range(calls))
    assert seen == ring.sightings and seen + ring.lost == IR_PAIRS * calls
    check_rate(ring.lost, IR_PAIRS * calls, loss, "IR sightings")
    relayed = sum(not ring.relay_lost() for _ in range(N))
    assert relayed == ring.relayed and ring.relays_lost == N - relayed
    check_rate(ring.relays_lost, N, loss, "IR a-hat relay")


# ------------------------------------------------------------ light
@pytest.mark.parametrize("sigma", [0.002, 0.05])
def test_light_noise_has_the_configured_std(sigma: float) -> None:
    """phi = 1 at the sensor (a lamp 1 m above it, intensity 1): 20 sigma
    and more from the clip at zero."""
    params = CoverageParams(env=np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float),
                            mu=np.zeros((1, 2)), sigma=np.ones(1), gamma=1.0, zeta=1.0,
                            a_min=0.1, pitch=0.02)
    truth = TrueField(params, lights=(Light(0.2, 0.3, 1.0, 1.0),))
    sensor = LightSensor(truth, noise=sigma, seed=10)
    e = np.array([sensor.read([0.2, 0.3]) - 1.0 for _ in range(N)])
    assert sensor.readings == N
    check_noise(e, sigma, "light")
    exact = LightSensor(truth, seed=10)
    assert exact.read([0.2, 0.3]) == 1.0


# ------------------------------------------------------------ Vicon
VICON_POSES = np.array([[0.5, -1.0, 1.2, 0.4], [2.0, 1.0, 0.8, -3.0]])


def _vicon_errors(v: Vicon, captures: int) -> FArray:
    err = []
    for k in range(captures):
        for f in v.capture(20 * k, VICON_POSES, [True, True]):
            x, y, z, yaw = VICON_POSES[f.robot]
            err.append((f.x - x, f.y - y, f.z - z, f.yaw - yaw))
    e = np.array(err)
    e[:, 3] = _wrap(e[:, 3])
    return e


@pytest.mark.parametrize("sigma", [0.001, 0.02])
def test_vicon_noise_has_the_configured_std(sigma: float) -> None:
    e = _vicon_errors(Vicon(noise=sigma, seed=11), N // 2)
    assert e.shape[0] == N
    for axis, name in enumerate("xyz"):
        check_noise(e[:, axis], sigma, name)
    assert np.abs(e[:, 3]).max() < 1e-12


@pytest.mark.parametrize("sigma", [0.005, 0.1])
def test_vicon_yaw_noise_has_the_configured_std(sigma: float) -> None:
    e = _vicon_errors(Vicon(yaw_noise=sigma, seed=12), N // 2)
    check_noise(e[:, 3], sigma, "yaw")
    assert np.abs(e[:, :3]).max() < 1e-12


@pytest.mark.parametrize("dropout", [0.01, 0.25])
def test_vicon_dropout_at_the_configured_rate(dropout: float) -> None:
    v = Vicon(dropout=dropout, seed=13)
    got = sum(len(v.capture(20 * k, VICON_POSES, [True, True])) for k in range(N // 2))
    assert got == v.sent and got + v.dropped == N
    check_rate(v.dropped, N, dropout, "Vicon dropout")
    # an absent robot is neither delivered nor counted as a dropout
    absent = Vicon(dropout=dropout, seed=13)
    got1 = [f.robot for k in range(100) for f in absent.capture(20 * k, VICON_POSES,
                                                                  [False, True])]
    assert set(got1) == {1} and absent.sent + absent.dropped == 100


@pytest.mark.parametrize("latency_ms", [0, 20, 35, 100])
def test_vicon_latency_delays_the_truth(latency_ms: int) -> None:
    """A quad climbing at 0.5 m/s and turning at 1 rad/s, captured every
    20 ms: the fix delivered at t is the truth at t - latency (rounded up
    to a capture)."""
    v = Vicon(latency_ms=latency_ms, seed=14)
    delay = math.ceil(latency_ms / 20) * 20

    def truth(t_ms: int) -> FArray:
        s = t_ms / 1000.0
        return VICON_POSES + np.array([0.0, 0.0, 0.5 * s, s])

    delivered = 0
    for k in range(150):
        t = 20 * k
        fixes = v.capture(t, truth(t), [True, True])
        if t < delay:
            assert fixes == []
            continue
        then = truth(t - delay)
        assert sorted(f.robot for f in fixes) == [0, 1]
        for f in fixes:
            assert f.t_us == (t - delay) * 1000
            assert f.z == pytest.approx(then[f.robot, 2], abs=1e-12)
            assert math.remainder(f.yaw - then[f.robot, 3], 2 * math.pi) == pytest.approx(
                0.0, abs=1e-12)
            delivered += 1
    assert delivered == 2 * (150 - delay // 20)


def test_the_bounds_reject_a_five_percent_error() -> None:
    """The acceptance bounds used above fail a noise 5 % off and a rate 20 %
    off (the same n)."""
    rng = np.random.default_rng(15)
    x = rng.standard_normal(N)
    check_noise(x, 1.0)
    for wrong in (0.95, 1.05):
        with pytest.raises(AssertionError):
            check_noise(x, wrong)
    k = int((rng.random(N) < 0.1).sum())
    check_rate(k, N, 0.1)
    for wrong in (0.08, 0.12):
        with pytest.raises(AssertionError):
            check_rate(k, N, wrong)
