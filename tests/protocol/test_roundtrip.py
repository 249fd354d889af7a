"""Every message and frame the SwarmBot node handles, between the node
process (generated C + its codec) and pymavlink / cantools."""

from __future__ import annotations

import math
import struct
from collections.abc import Iterator

import pytest

from covwire import can_db, mavlink_dialect, ned
from hil.problem.qformat import FX_ONE
from tests.node.harness import Node


def f32(x: float) -> float:
    return float(struct.unpack("<f", struct.pack("<f", x))[0])


@pytest.fixture()
def node() -> Iterator[Node]:
    n = Node(7, insecure=True)
    n.wait_for("STATUSTEXT")
    yield n
    n.close()


def feed(n: Node, x: float = 1.1, y: float = 0.7, h: float = 0.9) -> None:
    n.pose(x, y, h)
    n.phi(2.5)
    n.neighbour(9, 0.42, -0.7)
    n.neighbour_ahat(9, 5, [FX_ONE * (k + 1) for k in range(9)])
    n.can("MOTOR_ODOM", left_speed=0.1, right_speed=0.2, seq=1, fault=0)


def test_pose_phi_ir_odom_in_and_telemetry_out(node: Node) -> None:
    feed(node)
    t = node.tick(0)
    st = t.of("COVCTL_STEP")[0]
    # ATT_POS_MOCAP (NED float) -> East-North Q16.16, exactly as Python rounds it
    assert st.pos_x == round(f32(1.1) * FX_ONE) and st.pos_y == round(f32(0.7) * FX_ONE)
    assert st.heading / FX_ONE == pytest.approx(0.9, abs=2e-5)
    assert st.phi == round(2.5 * FX_ONE)  # LIGHT_PHI
    nb = t.of("COVCTL_STEP_NB")[0]
    assert (nb.id[0], nb.range_mm[0]) == (9, 420)  # IR_RANGE_BEARING
    assert nb.bearing[0] == round(-0.7 / (2 * math.pi / 65536))
    ah = t.of("COVCTL_NB_AHAT")[0]  # IR_AHAT_RX
    assert (ah.id, ah.epoch, ah.mask, list(ah.a_hat[:9])) == (
        9, 5, 511, [FX_ONE * (k + 1) for k in range(9)])
    lp = t.of("LOCAL_POSITION_NED")[0]
    # NED: x north, y east; the Q16.16 position the node holds, as a float
    assert (lp.x, lp.y) == (f32(st.pos_y / FX_ONE), f32(st.pos_x / FX_ONE))
    # MOTOR_ODOM: 0.15 m/s along heading 0.9 (East-North) -> NED velocity
    ve, vn = 0.15 * math.cos(0.9), 0.15 * math.sin(0.9)
    assert (lp.vx, lp.vy) == pytest.approx((vn, ve), abs=1e-4)
    tgt = t.of("POSITION_TARGET_LOCAL_NED")[0]
    assert (tgt.y, tgt.x) == pytest.approx((st.waypoint_x / FX_ONE, st.waypoint_y / FX_ONE),
                                           abs=1e-6)
    own = t.of("COVCTL_AHAT")[0]
    assert own.step == 1 and own.m == 9
    # IR_AHAT_TX and MOTOR_CMD decoded by cantools
    db = can_db.swarmbot()
    tx = [can_db.decode(db, f.arbitration_id, f.data, scaling=False) for f in t.frames
          if f.arbitration_id == 0x220]
    assert [d["value"] for d in sorted(tx, key=lambda d: d["index"])] == list(own.a_hat[:9])
    assert all(d["sender"] == 7 and d["epoch"] == 1 and d["m_minus_1"] == 8 for d in tx)
    cmds = [can_db.decode(db, f.arbitration_id, f.data) for f in t.frames
            if f.arbitration_id == 0x100]
    assert cmds and cmds[-1]["enable"] == 1
    assert t.of("HEARTBEAT")[0].type == 10 and t.of("COVCTL_LINK_STATS")[0].can_rx >= 12


def test_dead_zone_stops_the_wheels(node: Node) -> None:
    feed(node)
    wp = node.tick(0).of("COVCTL_STEP")[0]
    x, y = wp.waypoint_x / FX_ONE + 0.03, wp.waypoint_y / FX_ONE  # 3 cm off: inside 5 cm
    node.pose(x, y, 0.0)
    t = node.tick(100)
    db = can_db.swarmbot()
    cmd = [can_db.decode(db, f.arbitration_id, f.data) for f in t.frames
           if f.arbitration_id == 0x100][-1]
    assert cmd["enable"] == 1 and cmd["left_speed"] == 0 and cmd["right_speed"] == 0
    node.pose(x + 0.5, y, 0.0)
    t = node.tick(200)
    cmd = [can_db.decode(db, f.arbitration_id, f.data) for f in t.frames
           if f.arbitration_id == 0x100][-1]
    # waypoint behind (west): turn in place, counter-clockwise or clockwise
    assert cmd["left_speed"] == pytest.approx(-cmd["right_speed"], abs=2e-3)
    assert abs(cmd["left_speed"]) > 0.01


def test_params_commands_target_timesync(node: Node) -> None:
    mod = node.mod
    node.send(mod.MAVLink_param_request_list_message(7, 1))
    t = node.collect(0.5)
    pv = t.of("PARAM_VALUE")
    assert len(pv) == pv[0].param_count and {"COV_GAMMA", "ENV_X3", "BAS_S8"} <= {
        p.param_id for p in pv}
    node.send(mod.MAVLink_param_set_message(7, 1, b"COV_ZETA", 0.25, 9))
    node.send(mod.MAVLink_param_request_read_message(7, 1, b"CTL_DEADZONE", -1))
    t = node.collect(0.3)
    got = {p.param_id: p.param_value for p in t.of("PARAM_VALUE")}
    assert got["COV_ZETA"] == pytest.approx(round(0.25 * FX_ONE) / FX_ONE)
    assert got["CTL_DEADZONE"] == pytest.approx(0.05, abs=1e-4)
    node.send(mod.MAVLink_command_long_message(7, 1, 400, 0, 0, 0, 0, 0, 0, 0, 0))
    ack = node.wait_for("COMMAND_ACK").of("COMMAND_ACK")[0]
    assert (ack.command, ack.result, ack.target_system) == (400, 0, 255)
    node.send(mod.MAVLink_command_long_message(7, 1, 31337, 0, 0, 0, 0, 0, 0, 0, 0))
    assert node.wait_for("COMMAND_ACK").of("COMMAND_ACK")[0].result == 3  # unsupported
    node.send(mod.MAVLink_command_long_message(7, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    node.wait_for("COMMAND_ACK")
    n, e = ned.en_to_ned(2.0, 0.5)
    node.send(mod.MAVLink_set_position_target_local_ned_message(
        0, 7, 1, 1, 0xDF8, n, e, 0, 0, 0, 0, 0, 0, 0, 0, 0))
    feed(node)
    t = node.tick(0)
    tgt = t.of("POSITION_TARGET_LOCAL_NED")[0]
    assert (tgt.x, tgt.y) == (f32(round(f32(0.5) * FX_ONE) / FX_ONE),
                              f32(round(f32(2.0) * FX_ONE) / FX_ONE))
    assert t.of("COVCTL_STEP")[0].node_flags & 64  # override
    node.send(mod.MAVLink_timesync_message(0, 424242))
    ts = node.wait_for("TIMESYNC").of("TIMESYNC")[0]
    assert ts.ts1 == 424242 and ts.tc1 == 0  # node time 0 ms in lockstep
    node.send(mod.MAVLink_covctl_ahat_message(4, 4, 9, [3 * FX_ONE] * 16),
              mav=mavlink_dialect.mavlink(11, 1))
    node.neighbour(11, 0.3, 1.0)
    t = node.tick(500)
    assert any(a.id == 11 and list(a.a_hat[:9]) == [3 * FX_ONE] * 9 for a in
               t.of("COVCTL_NB_AHAT"))


@pytest.mark.parametrize("db_name", ["swarmbot_motor", "swarmbot_ir", "swarmbot_light",
                                     "quadrotor_fc"])
def test_generated_c_can_roundtrip(db_name: str) -> None:
    """Every frame of every database: cantools encodes, the generated C
    unpacks and re-packs, cantools decodes the same values."""
    from tests.protocol.can_c import roundtrip_frames

    roundtrip_frames(db_name)
