"""The [hil] table's fault settings reach the sensors that apply them
(hil_run.swarmbot_sensors, hil_quad.vicon_of: the constructors the runs
use), each to its own quantity: distinct values for every field, then the
sensor's settings and, for the camera and Vicon, the measured noise of
each quantity (tests/hil/sensors/test_fault_statistics.py measures the
effects themselves)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from hil.hil_quad import vicon_of
from hil.hil_run import swarmbot_sensors
from hil.problem.coverage_params import CoverageParams
from hil.scenarios.scenario import HilConfig
from hil.scenarios.scenario_camera import QuadHilConfig
from hil.sensors.sensor_light import Light, TrueField
from tests.support.fault_stats import check_noise


def _field() -> TrueField:
    params = CoverageParams(env=np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float),
                            mu=np.zeros((1, 2)), sigma=np.ones(1), gamma=1.0, zeta=1.0,
                            a_min=0.1, pitch=0.02)
    return TrueField(params, lights=(Light(0.0, 0.0, 1.0, 1.0),))


def test_swarmbot_faults_reach_their_sensors() -> None:
    cfg = replace(HilConfig(), camera_noise=0.011, camera_heading_noise=0.022,
                  camera_latency_ms=33, camera_dropout=0.044, ir_range=5.5,
                  ir_range_noise=0.066, ir_bearing_noise=0.077, ir_loss=0.088,
                  light_noise=0.099)
    camera, ir, light = swarmbot_sensors(cfg, _field(), seed=3)
    assert (camera.noise, camera.heading_noise, camera.latency_ms, camera.dropout) == (
        0.011, 0.022, 33, 0.044)
    assert (ir.range_m, ir.range_noise, ir.bearing_noise, ir.loss) == (5.5, 0.066, 0.077, 0.088)
    assert light.noise == 0.099
    # measured: position noise is camera_noise, heading noise camera_heading_noise
    camera, _, _ = swarmbot_sensors(replace(cfg, camera_latency_ms=0, camera_dropout=0.0),
                                    _field(), seed=3)
    truth = np.array([[0.2, 0.3, 1.0]] * 20)
    e = np.array([(f.x - 0.2, f.heading - 1.0) for k in range(1000)
                  for f in camera.capture(20 * k, truth)])
    check_noise(e[:, 0], 0.011, "camera x")
    check_noise((e[:, 1] + math.pi) % (2 * math.pi) - math.pi, 0.022, "camera heading")


def test_quad_faults_reach_the_vicon() -> None:
    cfg = replace(QuadHilConfig(), vicon_noise=0.012, vicon_yaw_noise=0.034,
                  vicon_latency_ms=56, vicon_dropout=0.078)
    v = vicon_of(cfg, seed=4)
    assert (v.noise, v.yaw_noise, v.latency_ms, v.dropout) == (0.012, 0.034, 56, 0.078)
    v = vicon_of(replace(cfg, vicon_latency_ms=0, vicon_dropout=0.0), seed=4)
    truth = np.array([[0.0, 0.0, 1.0, 0.5]] * 20)
    e = np.array([(f.z - 1.0, f.yaw - 0.5) for k in range(1000)
                  for f in v.capture(20 * k, truth, [True] * 20)])
    check_noise(e[:, 0], 0.012, "Vicon z")
    check_noise(e[:, 1], 0.034, "Vicon yaw")
