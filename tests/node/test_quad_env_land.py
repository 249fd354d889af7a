"""The quad node's environment parameters and its landing, over a pty and a
CAN socket in lockstep (the sanitizer build):

* CAM_FOV / CAM_THETA1 / CAM_THETA2: the rectangle with yaw (Theorem 6.3)
  matching the float reference, refusals with the value in force;
* ENV_NP / ENV_NV<p> / ENV_X<k> / ENV_Y<k>: vertex edits are staged, the
  counts commit; the steps after a commit match the float reference on the
  new environment; a polygon that is not simple is refused with the value in
  force and a STATUSTEXT, and nothing changes; the environment persists
  through MAV_CMD_PREFLIGHT_STORAGE and a restart;
* MAV_CMD_NAV_LAND flown closed-loop with hil/world/world_quad.py and the
  flight-controller board of hil/boards/fc_board.py: bounded descent, x and y
  held, disarmed on touchdown, ACCEPTED; refused (DENIED, TEMPORARILY_REJECTED)
  with a reason when disarmed or without a pose.  The SwarmBot node answers
  NAV_LAND UNSUPPORTED.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import can
import numpy as np
import pytest

from hil.bindings.camera_core import CameraProblem, quantise_problem
from hil.boards.fc_board import FlightController
from hil.problem.qformat import FX_ONE
from hil.reference.camera import Discretisation, StepRule, gradient
from hil.reference.camera_model import Environment, Importance
from hil.reference.camera_scenarios import QUAD3_POLYGON, QUAD10_POLYGON, thesis_camera
from hil.world.world_quad import AttitudeCommand, QuadWorld
from tests.node.harness import Node
from tests.node.test_quad_node import FC_STATE_ATT, SYSID, QuadNode, fxq

MAV_CMD_NAV_LAND = 21
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_PREFLIGHT_STORAGE = 245
Q32 = float(1 << 32)
START = (-0.4, -0.65, 0.5)


def problem(poly: Any) -> CameraProblem:
    return quantise_problem(Environment([[list(map(float, v)) for v in poly]]), thesis_camera(),
                            Importance(constant=1.0), Discretisation(), StepRule())


def params(node: QuadNode) -> dict[str, float]:
    """Every parameter by PARAM_REQUEST_LIST (recorded bytes parsed one by one)."""
    from tests.node.test_quad_node import parse_log

    node.radio_log.clear()
    node.send(node.mod.MAVLink_param_request_list_message(SYSID, 1))
    node.wait_for("PARAM_VALUE")
    node.collect(0.4)
    return {m.param_id: float(m.param_value) for m in parse_log(node.radio_log)
            if m.get_type() == "PARAM_VALUE"}


def set_param(node: QuadNode, name: str, value: float) -> Any:
    node.send(node.mod.MAVLink_param_set_message(SYSID, 1, name.encode(), value, 9))
    t = node.wait_for("PARAM_VALUE")
    return [m for m in t.of("PARAM_VALUE") if m.param_id == name][-1], t


def stage(node: QuadNode, poly: Any) -> None:
    for k, (x, y) in enumerate(poly):
        for axis, v in (("X", x), ("Y", y)):
            echo, _ = set_param(node, f"ENV_{axis}{k}", v)
            assert echo.param_value == pytest.approx(fxq(v), abs=1e-6)  # the staged value


def step_matches(node: QuadNode, t_ms: int, p: CameraProblem) -> float:
    """Ticks to t_ms with a Vicon pose; returns the cosine of the node's
    gradient with the reference's on problem p.  (Inputs are stamped with
    the node time they arrive at: the pose goes in after a tick just before.)"""
    if t_ms > 0:
        node.tick(t_ms - 10)
    node.vicon(*START, 0.0)
    st = node.tick(t_ms).of("COVCTL_CAM_STEP")[0]
    own = np.array(st.pose[:3], dtype=np.float64) / FX_ONE
    g_ref = gradient(own, np.zeros((0, 3)), p.env, p.camera, p.phi, p.disc)
    g = np.array(st.grad[:3], dtype=np.float64) / Q32
    return float(g @ g_ref / (np.linalg.norm(g) * np.linalg.norm(g_ref)))


def test_environment_parameters_stage_commit_refuse_persist(tmp_path: Path) -> None:
    store = tmp_path / "quad.nv"
    u_shape = [(x, y) for x, y in QUAD10_POLYGON]
    with QuadNode(insecure=True, storage=store) as node:
        node.wait_for("STATUSTEXT")
        p0 = params(node)
        assert (p0["ENV_NP"], p0["ENV_NV0"]) == (1.0, 4.0)
        assert [(p0[f"ENV_X{k}"], p0[f"ENV_Y{k}"]) for k in range(4)] == \
            [(fxq(x), fxq(y)) for x, y in QUAD3_POLYGON]
        # settings (3 of the field of view), ENV_NP, ENV_NV0, 16 x ENV_X, 16 x ENV_Y
        assert len(p0) == 37 + 2 + 32
        q3, q10 = problem(QUAD3_POLYGON), problem(u_shape)
        # the camera over (-0.4, -0.65) differs in the two environments: the
        # U's bottom arm covers more of the field of view than the rectangle's corner
        assert step_matches(node, 0, q3) > 0.999
        stage(node, u_shape)
        assert step_matches(node, 1000, q3) > 0.999  # staged only: nothing changed
        echo, _ = set_param(node, "ENV_NV0", 8)
        assert echo.param_value == 8.0
        assert step_matches(node, 2000, q10) > 0.999
        assert step_matches(node, 3000, q3) < 0.99  # it is a different problem
        # a bow-tie in slots 0..3: refused when ENV_NV0 = 4 tries to commit it
        stage(node, [(-1.0, -1.0), (1.0, 1.0), (1.0, -1.0), (-1.0, 1.0)])
        echo, t = set_param(node, "ENV_NV0", 4)
        assert echo.param_value == 8.0  # the value in force
        assert any("env rejected" in m.text for m in t.of("STATUSTEXT"))
        assert step_matches(node, 4000, q10) > 0.999  # the U still in force
        # a count out of range: refused with the value in force
        echo, _ = set_param(node, "ENV_NP", 2)
        assert echo.param_value == 1.0
        # the staged bow-tie is still staged but not in force; put the U back, save
        stage(node, u_shape)
        set_param(node, "ENV_NV0", 8)
        node.send(node.mod.MAVLink_command_long_message(
            SYSID, 1, MAV_CMD_PREFLIGHT_STORAGE, 0, 1, 0, 0, 0, 0, 0, 0))
        ack = node.wait_for("COMMAND_ACK").of("COMMAND_ACK")[-1]
        assert (ack.command, ack.result) == (MAV_CMD_PREFLIGHT_STORAGE, 0)
    with QuadNode(insecure=True, storage=store) as node:
        node.wait_for("STATUSTEXT")
        p1 = params(node)
        assert p1["ENV_NV0"] == 8.0
        assert [(p1[f"ENV_X{k}"], p1[f"ENV_Y{k}"]) for k in range(8)] == \
            [(fxq(x), fxq(y)) for x, y in u_shape]
        assert step_matches(node, 0, q10) > 0.999


def test_field_of_view_parameters_rectangle_with_yaw_and_refusals() -> None:
    """CAM_FOV / CAM_THETA1 / CAM_THETA2: the default is the 35 deg circle;
    with CAM_FOV = 1 the steps are Theorem 6.3's (the reference's gradient
    in x, y, z and psi, a yaw waypoint that turns); a shape out of range,
    and a rectangle too wide for the core at z_max (80 deg: 2269 squares a
    row, CAM_MAX_LINE_CELLS 1024), are refused with the value in force."""
    import math

    from hil.reference.camera_model import Camera, RectangularFov

    yaw = 0.3
    rect = Camera(a=1e-6, b=1e-2, w=1e-6, fov=RectangularFov(math.radians(35.0), 0.5))
    p_rect = quantise_problem(Environment([list(map(list, QUAD3_POLYGON))]), rect,
                              Importance(constant=1.0), Discretisation(), StepRule())
    with QuadNode(insecure=True) as node:
        node.wait_for("STATUSTEXT")
        p0 = params(node)
        assert (p0["CAM_FOV"], p0["CAM_THETA1"]) == (0.0, fxq(math.radians(35.0)))
        assert step_matches(node, 0, problem(QUAD3_POLYGON)) > 0.999
        assert set_param(node, "CAM_THETA2", 0.5)[0].param_value == fxq(0.5)
        assert set_param(node, "CAM_FOV", 1)[0].param_value == 1.0
        node.tick(990)
        node.vicon(*START, yaw)
        st = node.tick(1000).of("COVCTL_CAM_STEP")[0]
        own = np.array(st.pose, dtype=np.float64) / FX_ONE
        assert own[3] == pytest.approx(yaw, abs=1e-3)
        g_ref = gradient(own, np.zeros((0, 4)), p_rect.env, p_rect.camera, p_rect.phi,
                         p_rect.disc)
        g = np.array(st.grad, dtype=np.float64) / Q32
        assert float(g @ g_ref / (np.linalg.norm(g) * np.linalg.norm(g_ref))) > 0.999
        assert abs(g_ref[3]) > 1e-3  # the yaw matters here
        assert abs(st.waypoint[3] - st.pose[3]) / FX_ONE > 1e-3  # and the waypoint turns
        echo, _ = set_param(node, "CAM_FOV", 2)
        assert echo.param_value == 1.0
        echo, t = set_param(node, "CAM_THETA2", 1.39626)  # in range: the core refuses it
        assert echo.param_value == fxq(0.5)
        assert any("param rejected" in m.text for m in t.of("STATUSTEXT"))


# ---------------------------------------------------------------- landing


class Flight:
    """One quad node flown closed-loop: world, flight controller, 10 ms ticks,
    Vicon every 20 ms."""

    def __init__(self, node: QuadNode) -> None:
        self.node = node
        self.world = QuadWorld(pos=np.array([START]), yaw=np.zeros(1))
        self.world.command(0, AttitudeCommand(thrust=0.5, armed=True, t_s=0.0))
        self.fc = FlightController(SYSID)
        self.t_ms = 0
        self.z: list[tuple[float, float]] = []
        self.xy: list[tuple[float, float]] = []
        self.arm: list[int] = []
        self.msgs: list[Any] = []

    def fly(self, seconds: float) -> None:
        for _ in range(round(seconds * 100)):
            t_s = self.t_ms / 1000.0
            if self.t_ms % 20 == 0:
                x, y, z = self.world.pos[0]
                self.node.vicon(float(x), float(y), float(z), float(self.world.yaw[0]),
                                self.t_ms * 1000)
            tick = self.node.tick(self.t_ms)
            self.msgs += tick.msgs
            for f in tick.frames:
                cmd = self.fc.command(can.Message(arbitration_id=f.arbitration_id,
                                                  data=bytes(f.data), is_extended_id=False), t_s)
                if cmd is not None:
                    self.world.command(0, cmd)
                    self.arm.append(int(cmd.armed))
                    for m in self.fc.state(cmd, float(self.world.yaw[0])):
                        self.node.can("FC_STATE_ATT" if m.arbitration_id == FC_STATE_ATT
                                      else "FC_STATE_RATE",
                                      **self.fc.db.decode_message(m.arbitration_id, m.data))
            self.world.step(0.01, t_s)
            self.z.append((t_s, float(self.world.pos[0, 2])))
            self.xy.append((float(self.world.pos[0, 0]), float(self.world.pos[0, 1])))
            self.t_ms += 10

    def command(self, cmd: int, p1: float = 0.0) -> Any:
        self.node.send(self.node.mod.MAVLink_command_long_message(SYSID, 1, cmd, 0, p1, 0, 0, 0,
                                                                  0, 0, 0))
        t = self.node.wait_for("COMMAND_ACK")
        self.msgs += t.msgs
        return t.of("COMMAND_ACK")[-1]


def test_nav_land_descends_holds_xy_and_disarms() -> None:
    with QuadNode(insecure=True) as node:
        node.wait_for("STATUSTEXT")
        f = Flight(node)
        f.fly(4.0)  # Algorithm 2 climbs and moves the camera
        z0 = f.z[-1][1]
        xy0 = np.array(f.xy[-1])
        assert z0 > 0.5
        ack = f.command(MAV_CMD_NAV_LAND)
        assert (ack.command, ack.result) == (MAV_CMD_NAV_LAND, 0)  # ACCEPTED
        n0 = len(f.z)
        steps_before = sum(1 for m in f.msgs if m.get_type() == "COVCTL_CAM_STEP")
        f.fly(z0 / 0.25 + 3.0)
        z = np.array(f.z[n0:])
        assert any("landed, disarmed" in m.text for m in f.msgs if m.get_type() == "STATUSTEXT")
        assert f.arm[-1] == 0 and f.world.pos[0, 2] < 0.06
        # bounded descent: never faster than the 0.25 m/s ramp plus the loop's lag
        rate = -np.diff(z[:, 1]) / 0.01
        window = np.convolve(rate, np.ones(50) / 50, mode="valid")  # 0.5 s means
        assert window.max() < 0.3, window.max()
        assert window.max() > 0.15  # and it does descend at about that rate
        drift = np.linalg.norm(np.array(f.xy[n0:]) - xy0, axis=1)
        assert drift.max() < 0.05, drift.max()
        # no coverage steps while landing
        assert sum(1 for m in f.msgs if m.get_type() == "COVCTL_CAM_STEP") <= steps_before + 1
        hb = [m for m in f.msgs if m.get_type() == "HEARTBEAT"][-1]
        assert hb.base_mode & 128 == 0  # MAV_MODE_FLAG_SAFETY_ARMED off
        # disarmed now: a second NAV_LAND is refused, saying why
        ack = f.command(MAV_CMD_NAV_LAND)
        assert ack.result == 2  # MAV_RESULT_DENIED
        assert any("not armed" in m.text for m in f.msgs if m.get_type() == "STATUSTEXT")


def test_nav_land_without_a_pose_is_temporarily_rejected() -> None:
    with QuadNode(insecure=True) as node:
        node.wait_for("STATUSTEXT")
        node.tick(0)
        node.send(node.mod.MAVLink_command_long_message(SYSID, 1, MAV_CMD_NAV_LAND, 0, 0, 0, 0,
                                                        0, 0, 0, 0))
        t = node.wait_for("COMMAND_ACK")
        assert t.of("COMMAND_ACK")[-1].result == 1  # MAV_RESULT_TEMPORARILY_REJECTED
        t.msgs += node.collect(0.2).msgs
        assert any("no fresh Vicon pose" in m.text for m in t.of("STATUSTEXT"))


def test_swarmbot_answers_nav_land_unsupported() -> None:
    with Node(insecure=True) as node:
        node.wait_for("STATUSTEXT")
        node.send(node.mod.MAVLink_command_long_message(1, 1, MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0,
                                                        0, 0, 0))
        ack = node.wait_for("COMMAND_ACK").of("COMMAND_ACK")[-1]
        assert (ack.command, ack.result) == (MAV_CMD_NAV_LAND, 3)  # MAV_RESULT_UNSUPPORTED
