"""The quad-rotor node process in lockstep over a pty and a CAN socket: fed
Vicon poses (ATT_POS_MOCAP, 50 Hz) and relayed neighbour poses
(COVCTL_NB_POSE), its 33 Hz FC_ATT_CMD frames are checked against the PID
(hil/bindings/pid_core.py, PositionPid) fed the same inputs, and every COVCTL_CAM_STEP
against the float reference (hil/reference/camera.py) on exactly the inputs
the node reported.  Bad frames are counted and never acted on."""

from __future__ import annotations

import itertools
import json
import math
import re
import subprocess
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from covwire import can_db, can_stream, mavlink_dialect, ned, signing
from hil.bindings.camera_core import CameraProblem, quantise_problem
from hil.bindings.pid_core import PositionPid
from hil.problem.qformat import FX_ONE
from hil.reference.camera import Discretisation, StepRule, gradient
from hil.reference.camera_model import Environment, Importance
from hil.reference.camera_scenarios import QUAD3_POLYGON, thesis_camera
from tests.firmware.build_helpers import REPO, describe, make, require_tool
from tests.node.harness import Node

QUAD_SAN = REPO / "build" / "node" / "host-san" / "quad"
FC_ATT_CMD = can_db.frame_id("FC_ATT_CMD", "quadrotor_fc")
FC_STATE_ATT = can_db.frame_id("FC_STATE_ATT", "quadrotor_fc")
SYSID = 2
NEIGHBOURS = {1: (-0.9, -0.75, 0.5), 3: (0.1, -0.55, 0.5)}
START = (-0.4, -0.65, 0.5)
YAW = 0.3
Q32 = float(1 << 32)

_built: list[Path] = []


def build_quad() -> Path:
    if not _built:
        for target in ("protocol", "quad-san"):
            proc = make(target)
            if proc.returncode != 0:
                raise RuntimeError(describe(proc))
        _built.append(QUAD_SAN)
    return _built[0]


def fxq(v: float) -> float:
    """v rounded to Q16.16 (exact in binary32 for |v| < 256)."""
    return round(v * FX_ONE) / FX_ONE


def problem() -> CameraProblem:
    """The node's compiled-in Sec. 6.4 problem with the default step rule."""
    env = Environment([list(map(list, QUAD3_POLYGON))])
    return quantise_problem(env, thesis_camera(), Importance(constant=1.0), Discretisation(),
                            StepRule())


class QuadNode(Node):
    def __init__(self, sysid: int = SYSID, **kw: Any) -> None:
        super().__init__(sysid, binary=build_quad(), **kw)
        self.db = can_db.load("quadrotor_fc")

    def __enter__(self) -> QuadNode:
        return self

    def vicon(self, x: float, y: float, z: float, yaw: float, t_us: int = 0) -> None:
        n, e = ned.en_to_ned(x, y)
        q = ned.quat_from_heading(yaw)
        self.send(self.mod.MAVLink_att_pos_mocap_message(t_us, q, n, e, -z))

    def nb_pose(self, rid: int, x: float, y: float, z: float, psi: float, t_us: int = 0) -> None:
        self.send(self.mod.MAVLink_covctl_nb_pose_message(
            time_usec=t_us, x=round(x * FX_ONE), y=round(y * FX_ONE), z=round(z * FX_ONE),
            psi=round(psi * FX_ONE), id=rid))

    def fc_state(self, status: int = 0) -> None:
        self.can("FC_STATE_ATT", roll=0.0, pitch=0.0, yaw=0.0, seq=0, status=status)


def parse_log(log: bytes | bytearray) -> list[Any]:
    """Every message in recorded radio bytes."""
    p = mavlink_dialect.mavlink()
    out = []
    for b in bytes(log):
        m = p.parse_char(bytes([b]))
        if m is not None:
            out.append(m)
    return out


def att_cmd(node: QuadNode, frames: Sequence[can_stream.Frame]) -> list[dict[str, Any]]:
    return [can_db.decode(node.db, f.arbitration_id, bytes(f.data), scaling=False)
            for f in frames if f.arbitration_id == FC_ATT_CMD]


def _rnd(v: int, d: int) -> int:
    """round(v / d), halves away from zero (quad.c div_round)."""
    return (v + d // 2) // d if v >= 0 else -((-v + d // 2) // d)


def expected_cmd(pid: PositionPid, target: Sequence[float], pose: Sequence[float],
                 hover_fx: int = 32768) -> dict[str, int]:
    """FC_ATT_CMD raw signals from the firmware PID fed the same inputs
    (the encoding documented in quad.h)."""
    c = pid.update(target, pose)
    roll, pitch, yr, thr = (round(v * FX_ONE) for v in (c.roll, c.pitch, c.yaw_rate, c.thrust))
    return {
        "roll": max(-15708, min(15708, _rnd(roll * 10000, 65536))),
        "pitch": max(-15708, min(15708, _rnd(pitch * 10000, 65536))),
        "yaw_rate": max(-32768, min(32767, _rnd(yr * 1000, 65536))),
        "thrust": max(0, min(4000, _rnd(thr * hover_fx * 4000, 1 << 32))),
        "arm": 1,
    }


@dataclass
class Run:
    steps: list[Any] = field(default_factory=list)
    cmds: list[tuple[int, dict[str, Any], dict[str, int] | None]] = field(default_factory=list)
    stats: list[Any] = field(default_factory=list)
    raw: list[bytes] = field(default_factory=list)
    bad_at_ms: int = -1
    last_good_pose: tuple[float, float, float] | None = None


def inject_bad(node: QuadNode) -> None:
    """Frames that must be rejected and counted, all carrying a wild pose."""
    good = bytearray(node.mod.MAVLink_att_pos_mocap_message(
        0, ned.quat_from_heading(YAW), 3.0, 3.0, -2.0).pack(node.mav))
    good[-1] ^= 0x5A  # bad CRC
    node.write_radio(bytes(good))
    node.write_radio(b"\xfd\x00\xff garbage \xfd\x09")
    node.send(node.mod.MAVLink_att_pos_mocap_message(0, ned.quat_from_heading(YAW),
                                                     float("nan"), 0.0, -1.0))
    node.send(node.mod.MAVLink_att_pos_mocap_message(0, [0.0, 0.0, 0.0, 0.0], 1.0, 1.0, -1.0))
    node.send(node.mod.MAVLink_covctl_nb_pose_message(
        time_usec=0, x=0, y=0, z=FX_ONE, psi=0, id=SYSID))  # own id
    node.send(node.mod.MAVLink_covctl_nb_pose_message(
        time_usec=0, x=0, y=0, z=FX_ONE, psi=4 * FX_ONE, id=9))  # yaw out of range
    node.can_raw(can_stream.encode(FC_STATE_ATT, bytes(7)))  # wrong length
    bad = bytearray(can_stream.encode(FC_STATE_ATT, bytes(8)))
    bad[-1] ^= 0xFF  # transport CRC
    node.can_raw(bytes(bad))
    node.can_raw(can_stream.encode(0x123, bytes(8)))  # an id in no DBC file
    roll_too_big = bytes([0xFF, 0x7F] + [0] * 6)
    node.can_raw(can_stream.encode(FC_STATE_ATT, roll_too_big))


def run(seconds: float, *, bad_at_ms: int = -1) -> Run:
    """Ticks every 10 ms; Vicon every 20 ms; neighbours every 100 ms.  The
    quad flies a first-order approach to its waypoint (as the world would)."""
    out = Run(bad_at_ms=bad_at_ms)
    pid = PositionPid()
    x, y, z = START
    waypoint: list[float] | None = None
    pose: list[float] | None = None
    yaw_fx: float | None = None
    with QuadNode() as node:
        node.wait_for("STATUSTEXT")
        for t_ms in range(0, int(seconds * 1000) + 1, 10):
            if t_ms % 20 == 0:
                x, y, z = fxq(x), fxq(y), fxq(z)
                node.vicon(x, y, z, YAW, t_ms * 1000)
                pose = [x, y, z]
                out.last_good_pose = (x, y, z)
            if t_ms % 100 == 0:
                for rid, (nx, ny, nz) in NEIGHBOURS.items():
                    node.nb_pose(rid, nx, ny, nz + 0.0001 * t_ms / 10, 0.0, t_ms * 1000)
            node.fc_state(0)
            if t_ms == bad_at_ms:
                inject_bad(node)
            tick = node.tick(t_ms)
            out.raw.append(b"".join(m.get_msgbuf() for m in tick.msgs))
            out.stats += tick.of("COVCTL_LINK_STATS")
            for st in tick.of("COVCTL_CAM_STEP"):
                out.steps.append(st)
                waypoint = [v / FX_ONE for v in st.waypoint]
                yaw_fx = st.pose[3] / FX_ONE
            for cmd in att_cmd(node, tick.frames):
                exp = None
                if waypoint is not None and pose is not None and yaw_fx is not None:
                    exp = expected_cmd(pid, waypoint, [*pose, yaw_fx])
                out.cmds.append((t_ms, cmd, exp))
            if waypoint is not None:
                k = 0.05 if t_ms % 20 == 0 else 0.0
                x, y, z = x + k * (waypoint[0] - x), y + k * (waypoint[1] - y), \
                    z + k * (waypoint[2] - z)
        out.stats.append(node.tick(int(seconds * 1000) + 1000).of("COVCTL_LINK_STATS")[-1])
    return out


@pytest.fixture(scope="module")
def quad_run() -> Iterator[Run]:
    yield run(3.0, bad_at_ms=1500)


def test_pid_commands_match_position_pid(quad_run: Run) -> None:
    cmds = quad_run.cmds
    # 33 Hz: 100 updates in 3 s (plus the one at t = 0)
    assert 99 <= len(cmds) <= 101, len(cmds)
    times = [t for t, _, _ in cmds]
    gaps = np.diff(times)
    assert set(gaps.tolist()) <= {30, 40}, set(gaps.tolist())
    for t, cmd, exp in cmds:
        assert exp is not None, t
        got = {k: cmd[k] for k in exp}
        assert got == exp, (t, got, exp)
    # the quad is asked to move: not a trivial hover
    assert any(abs(c["roll"]) + abs(c["pitch"]) > 50 for _, c, _ in cmds)
    assert [c["seq"] for _, c, _ in cmds[:9]] == [0, 1, 2, 3, 4, 5, 6, 7, 0]


def test_cam_steps_match_reference(quad_run: Run) -> None:
    p = problem()
    steps = quad_run.steps
    assert [s.step for s in steps] == [1, 2, 3, 4]
    assert [s.time_usec for s in steps] == [0, 1_000_000, 2_000_000, 3_000_000]
    for s in steps:
        assert s.rc == 0 and s.n_nb == len(NEIGHBOURS)
        own = np.array(s.pose[:3], dtype=np.float64) / FX_ONE
        others = np.array([[s.nb_x[i], s.nb_y[i], s.nb_z[i]] for i in range(s.n_nb)],
                          dtype=np.float64) / FX_ONE
        ids = list(s.nb_id[: s.n_nb])
        assert sorted(ids) == sorted(NEIGHBOURS)
        g_ref = gradient(own, others, p.env, p.camera, p.phi, p.disc)
        g = np.array(s.grad[:3], dtype=np.float64) / Q32
        cos = float(g @ g_ref / (np.linalg.norm(g) * np.linalg.norm(g_ref)))
        assert cos >= 0.999, (s.step, g, g_ref)
        assert np.linalg.norm(g) == pytest.approx(np.linalg.norm(g_ref), rel=0.01)
        wp_ref = p.rule.step(own, g_ref, gain=s.gain_used / FX_ONE)
        wp = np.array(s.waypoint[:3], dtype=np.float64) / FX_ONE
        assert float(np.linalg.norm(wp - wp_ref)) < 1e-3, (s.step, wp, wp_ref)
        assert abs(s.waypoint[3] - s.pose[3]) <= 1  # circle: yaw kept


def test_neighbour_pose_round_trip(quad_run: Run) -> None:
    """COVCTL_NB_POSE in (pymavlink) -> the node's decoded inputs out
    (COVCTL_CAM_STEP, C): exactly the integers sent."""
    for s in quad_run.steps:
        t10 = s.time_usec // 10_000
        t_nb = (t10 // 10) * 10  # the neighbour poses of the latest 100 ms tick
        for i in range(s.n_nb):
            nx, ny, nz = NEIGHBOURS[s.nb_id[i]]
            assert (s.nb_x[i], s.nb_y[i]) == (round(nx * FX_ONE), round(ny * FX_ONE))
            assert s.nb_z[i] == round((nz + 0.0001 * t_nb) * FX_ONE)
            assert s.nb_psi[i] == 0


def test_own_pose_decoded_from_vicon(quad_run: Run) -> None:
    """ATT_POS_MOCAP (NED) -> the East-North-Up pose the step used."""
    s = quad_run.steps[0]
    assert [v / FX_ONE for v in s.pose[:3]] == [fxq(v) for v in START]
    assert s.pose[3] / FX_ONE == pytest.approx(YAW, abs=2e-5)


def test_bad_frames_counted_and_not_acted_on(quad_run: Run) -> None:
    before = [s for s in quad_run.stats if s.time_usec < 1_500_000][-1]
    after = quad_run.stats[-1]
    assert after.radio_bad_crc - before.radio_bad_crc >= 1
    assert after.radio_bad_field - before.radio_bad_field >= 4
    assert after.can_bad_field - before.can_bad_field >= 2
    assert after.can_bad_frame - before.can_bad_frame >= 1
    assert after.can_unknown - before.can_unknown >= 1
    s2 = quad_run.steps[2]  # the step after the bad frames
    assert s2.bad_radio > quad_run.steps[1].bad_radio
    assert s2.bad_can > quad_run.steps[1].bad_can
    assert max(abs(v) for v in s2.pose[:2]) < FX_ONE  # never the wild (3, 3) pose
    assert sorted(s2.nb_id[: s2.n_nb]) == [1, 3]
    # and the PID commands after them still matched the mirror fed only the good poses
    assert all(exp is not None and {k: c[k] for k in exp} == exp
               for t, c, exp in quad_run.cmds if t >= 1500)


def test_cam_step_message_round_trip(quad_run: Run) -> None:
    """COVCTL_CAM_STEP encoded by the C node, decoded by pymavlink, re-encoded
    by pymavlink: the same bytes."""
    mod = mavlink_dialect.load()
    for s in quad_run.steps:
        mav = mavlink_dialect.mavlink(s.get_srcSystem(), s.get_srcComponent())
        mav.seq = s.get_seq()
        fields = {n: getattr(s, n) for n in s.get_fieldnames()}
        again = mod.MAVLink_covctl_cam_step_message(**fields).pack(mav)
        assert bytes(again) == bytes(s.get_msgbuf())


def test_lockstep_is_deterministic() -> None:
    a = run(1.2)
    b = run(1.2)
    assert a.raw == b.raw
    assert [c for _, c, _ in a.cmds] == [c for _, c, _ in b.cmds]


def test_disarmed_or_stale_pose_sends_disarmed_commands() -> None:
    with QuadNode(armed=False) as node:
        node.wait_for("STATUSTEXT")
        node.vicon(*START, YAW)
        t = node.tick(0)
        assert not t.of("COVCTL_CAM_STEP")
        cmds = att_cmd(node, t.frames)
        assert cmds and cmds[0]["arm"] == 0 and cmds[0]["thrust"] == 0
        hb = t.of("HEARTBEAT")[0]
        assert hb.type == 2 and hb.custom_mode & 1 == 0
    with QuadNode() as node:  # armed, no Vicon: POSE_STALE, no step, motors off
        node.wait_for("STATUSTEXT")
        t = node.tick(0)
        assert not t.of("COVCTL_CAM_STEP")
        assert att_cmd(node, t.frames)[0]["arm"] == 0
        assert t.of("HEARTBEAT")[0].custom_mode & 4


def test_fc_state_round_trip_and_fault_flag() -> None:
    """FC_STATE_ATT encoded by cantools, decoded by the node, reported in
    COVCTL_CAM_STEP.fc_status; FC_ATT_CMD from the node decodes in cantools."""
    with QuadNode() as node:
        node.wait_for("STATUSTEXT")
        node.vicon(*START, YAW)
        node.fc_state(status=5)
        t = node.tick(0)
        s = t.of("COVCTL_CAM_STEP")[0]
        assert s.fc_status == 5 and s.node_flags & 128
        frames = [f for f in t.frames if f.arbitration_id == FC_ATT_CMD]
        phys = can_db.decode(node.db, FC_ATT_CMD, bytes(frames[0].data))
        assert phys["arm"] == 1 and 0.0 < phys["thrust"] <= 1.0
        assert abs(phys["roll"]) <= 0.36 and abs(phys["pitch"]) <= 0.36
        node.tick(990)  # inputs are stamped with the node time they arrive at
        node.vicon(*START, YAW)
        node.fc_state(status=0)
        s = node.tick(1000).of("COVCTL_CAM_STEP")[0]
        assert s.fc_status == 0 and not s.node_flags & 128


def test_params_round_trip_and_gain_change() -> None:
    with QuadNode(insecure=True) as node:
        node.wait_for("STATUSTEXT")
        node.send(node.mod.MAVLink_param_request_list_message(SYSID, 1))
        values = node.wait_for("PARAM_VALUE").add(node.collect(0.3)).of("PARAM_VALUE")
        # the lockstep core's parser (covwire.mav_fast) loses none of the
        # burst: the recorded bytes parsed one by one give the same
        assert [m.get_msgbuf() for m in values] == [
            m.get_msgbuf() for m in parse_log(node.radio_log) if m.get_type() == "PARAM_VALUE"]
        names = {m.param_id: m.param_value for m in values}
        assert names["PID_KP_XY"] == pytest.approx(2.5, abs=1e-4)
        assert names["CAM_GAIN"] == pytest.approx(0.2, abs=1e-4)
        assert len(names) == len(values) == values[0].param_count
        assert [m.param_index for m in values] == list(range(len(values)))
        node.send(node.mod.MAVLink_param_set_message(SYSID, 1, b"PID_KP_XY", 3.0, 9))
        v = node.wait_for("PARAM_VALUE").of("PARAM_VALUE")[-1]
        assert v.param_id == "PID_KP_XY" and v.param_value == pytest.approx(3.0, abs=1e-4)
        # an invalid value (negative gain) is refused: the old one stays
        node.send(node.mod.MAVLink_param_set_message(SYSID, 1, b"PID_KP_XY", -1.0, 9))
        v = node.wait_for("PARAM_VALUE").of("PARAM_VALUE")[-1]
        assert v.param_value == pytest.approx(3.0, abs=1e-4)
        # z_min above z_max: both cores' checks apply, refused
        node.send(node.mod.MAVLink_param_set_message(SYSID, 1, b"CAM_Z_MIN", 50.0, 9))
        v = node.wait_for("PARAM_VALUE").of("PARAM_VALUE")[-1]
        assert v.param_value == pytest.approx(0.3, abs=1e-4)
        # the new gain is in force: the PID mirror with kp 3 matches
        from hil.bindings.pid_core import default_config

        pid = PositionPid(default_config(kp_xy=3.0))
        node.vicon(*START, YAW)
        t = node.tick(0)
        s = t.of("COVCTL_CAM_STEP")[0]
        wp = [w / FX_ONE for w in s.waypoint]
        exp = expected_cmd(pid, wp, [*(fxq(v) for v in START), s.pose[3] / FX_ONE])
        got = att_cmd(node, t.frames)[0]
        assert {k: got[k] for k in exp} == exp


def test_signed_commands_only(tmp_path: Path) -> None:
    key = bytes(range(32))
    key_file = tmp_path / "quad.key"
    signing.write_key_file(key_file, key)
    good = mavlink_dialect.mavlink(255, 190)
    signing.enable(good, key, timestamp=10**11)
    with QuadNode(key_file=key_file, armed=False) as node:
        assert "must be signed" in node.wait_for("STATUSTEXT").of("STATUSTEXT")[0].text
        arm = node.mod.MAVLink_command_long_message(SYSID, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        node.send(arm)  # unsigned
        assert not node.collect(0.3).of("COMMAND_ACK")
        node.send(arm, mav=good)
        ack = node.wait_for("COMMAND_ACK").of("COMMAND_ACK")[0]
        assert (ack.command, ack.result) == (400, 0)
        node.vicon(*START, YAW)
        t = node.tick(0)
        assert t.of("COVCTL_CAM_STEP") and t.of("COVCTL_LINK_STATS")[0].radio_unsigned == 1
        assert math.isfinite(t.of("COVCTL_CAM_STEP")[0].grad[0])


def test_fuzz_quad_short(tmp_path: Path) -> None:
    """libFuzzer over the quad node's radio and CAN inputs (tests/node/fuzz_quad.c)
    from a seed corpus of valid traffic; the executions go to
    build/reports/fuzz_quad.json."""
    require_tool("clang")
    proc = make("quad-fuzz")
    assert proc.returncode == 0, describe(proc)
    mod = mavlink_dialect.load()
    mav = mavlink_dialect.mavlink(255, 190)
    seeds = tmp_path / "seeds"
    seeds.mkdir()
    radio = b"".join(bytes(m.pack(mav)) for m in [
        mod.MAVLink_att_pos_mocap_message(0, ned.quat_from_heading(YAW), -0.65, -0.4, -0.5),
        mod.MAVLink_covctl_nb_pose_message(time_usec=0, x=-58982, y=-49152, z=32768, psi=0,
                                           id=1),
        mod.MAVLink_system_time_message(0, 0),
        mod.MAVLink_att_pos_mocap_message(0, ned.quat_from_heading(YAW), -0.6, -0.4, -0.6),
        mod.MAVLink_system_time_message(0, 31),
        mod.MAVLink_param_set_message(SYSID, 1, b"CAM_GAIN", 0.3, 9),
        mod.MAVLink_command_long_message(SYSID, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0),
        mod.MAVLink_system_time_message(0, 1000),
    ])
    (seeds / "radio").write_bytes(b"\x00" + radio)
    db = can_db.load("quadrotor_fc")
    can = b"\x01"
    for name, sig in (("FC_STATE_ATT", {"roll": 0.1, "pitch": -0.1, "yaw": 1.0, "seq": 1,
                                        "status": 0}),
                      ("FC_STATE_RATE", {"p": 0.0, "q": 0.1, "r": -0.1, "battery": 11.1})):
        m = db.get_message_by_name(name)
        can += bytes([m.frame_id & 0xFF, m.frame_id >> 8, 8]) + bytes(m.encode(sig))
    (seeds / "can").write_bytes(can)
    corpus = tmp_path / "corpus"
    corpus.mkdir()
    exe = REPO / "build" / "fuzz" / "fuzz_quad"
    out = subprocess.run(
        [str(exe), "-max_total_time=10", "-print_final_stats=1", "-timeout=10",
         "-rss_limit_mb=1024", f"-artifact_prefix={REPO / 'build' / 'fuzz'}/crash_quad_",
         str(corpus), str(seeds)],
        capture_output=True, text=True, timeout=120, check=False)
    log = out.stdout + out.stderr
    assert out.returncode == 0, f"fuzz_quad found a problem:\n{log[-4000:]}"
    found = re.search(r"stat::number_of_executed_units:\s*(\d+)", log)
    assert found, log[-2000:]
    runs = int(found.group(1))
    assert runs > 1000, runs
    report = REPO / "build" / "reports" / "fuzz_quad.json"
    report.parent.mkdir(parents=True, exist_ok=True)
    report.write_text(json.dumps({"10s": {"quad": runs}}, indent=2))


def test_free_running_rates() -> None:
    """Without --lockstep: node time is the monotonic clock; Algorithm 2 runs
    on the whole seconds of node time and the PID at most 33 times a second
    (fewer if the process is starved: a free-running node skips a missed
    period, it does not catch up).  Synchronised on what the node says (its
    third step), not on a wall-clock window."""
    import time

    with QuadNode(lockstep=False) as node:
        node.wait_for("STATUSTEXT")
        frames: list[can_stream.Frame] = []
        t0 = time.monotonic()
        steps: list[Any] = []
        while len(steps) < 3 and time.monotonic() - t0 < 30.0:
            node.vicon(*START, YAW)
            frames += node.collect(0.02).frames
            steps = [m for m in parse_log(node.radio_log) if m.get_type() == "COVCTL_CAM_STEP"]
        wall = time.monotonic() - t0
        cmds = att_cmd(node, frames)
        armed = [c for c in cmds if c["arm"] == 1]
    assert len(steps) >= 3, f"{len(steps)} steps in {wall:.1f} s"
    t_us = [s.time_usec for s in steps]
    # a step is due at each whole second of node time and runs at the first
    # turn after it: one step per second, never two
    secs = [t // 1_000_000 for t in t_us]
    assert secs[0] >= 1 and all(b > a for a, b in itertools.pairwise(secs)), t_us
    assert all(s.node_flags & 2 == 0 for s in steps)  # not lockstep
    # the PID ran and armed; never faster than 33 Hz over the wall time observed
    # (node time is that clock), +2 for the periods at both ends
    assert armed and len(cmds) <= 33 * wall + 2, (len(cmds), wall)
