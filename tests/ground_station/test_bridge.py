"""hil/lockstep/gcs_bridge.py against a stand-in run: signatures checked and counted,
harness commands calling the run's request_* methods with their ACKs,
messages for robots handed to the radio, over a real UDP socket pair."""

from __future__ import annotations

import dataclasses
import select
import socket
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from covwire import mavlink_dialect, signing
from hil.lockstep.gcs_bridge import HARNESS_SYSID, GcsBridge

MOD = mavlink_dialect.load()
KEY = bytes(range(32))


@dataclass
class FakeRobot:
    rid: int
    alive: bool = True
    radio: object = True


@dataclass
class FakeField:
    a: Any


@dataclass
class FakeParams:
    env: Any


@dataclass
class FakeRun:
    robots: list[FakeRobot]
    field: FakeField = dataclasses.field(default_factory=lambda: FakeField(np.array([1.0, 200.0])))
    params: FakeParams = dataclasses.field(default_factory=lambda: FakeParams(
        np.array([[0, 0], [2.44, 0], [2.44, 2.44], [0, 2.44]])))
    t_ms: int = 0
    sent: list[tuple[int, str, bool]] = dataclasses.field(default_factory=list)
    calls: list[tuple[str, Any]] = dataclasses.field(default_factory=list)

    def _send(self, r: FakeRobot, msg: Any, control: bool = False, signed: bool = False) -> None:
        self.sent.append((r.rid, msg.get_type(), signed))

    def request_kill(self, robot: int) -> None:
        self.calls.append(("kill", robot))

    def request_revive(self, robot: int) -> None:
        self.calls.append(("revive", robot))

    def request_sensory(self, a: list[float]) -> None:
        if min(a) < 1.0:
            raise ValueError("sensory a: each >= a_min = 1")
        self.calls.append(("sensory", a))


@pytest.fixture
def link() -> Any:
    harness = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    harness.bind(("127.0.0.1", 0))
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    gcs.settimeout(1.0)
    yield harness, gcs
    harness.close()
    gcs.close()


def _wait_readable(sock: socket.socket, timeout: float = 5.0) -> None:
    """Until a datagram sent to sock is queued on it (loopback delivers at
    sendto; this is the observable condition, not a guess at a delay)."""
    ready, _, _ = select.select([sock], [], [], timeout)
    assert ready, f"nothing arrived on {sock.getsockname()} in {timeout} s"


def _exchange(bridge: GcsBridge, run: FakeRun, gcs: socket.socket, harness: socket.socket,
              msgs: list[Any], mav: Any) -> list[Any]:
    for m in msgs:
        gcs.sendto(bytes(m.pack(mav)), harness.getsockname())
    if msgs:
        _wait_readable(harness)
    bridge.poll(run)
    out: list[Any] = []
    parser = mavlink_dialect.mavlink(255, 190)
    gcs.settimeout(0.2)
    while True:
        try:
            data, _ = gcs.recvfrom(65536)
        except TimeoutError:
            break
        out += parser.parse_buffer(data) or []
    return out


def test_unsigned_and_badly_signed_commands_refused_and_counted(link: Any) -> None:
    harness, gcs = link
    run = FakeRun([FakeRobot(1), FakeRobot(2)])
    bridge = GcsBridge(harness, [gcs.getsockname()], key=KEY)
    arm = MOD.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    kill = MOD.MAVLink_command_long_message(HARNESS_SYSID, 1, 31010, 0, 2, 0, 0, 0, 0, 0, 0)
    plain = mavlink_dialect.mavlink(255, 190)
    wrong = mavlink_dialect.mavlink(255, 190)
    signing.enable(wrong, bytes(32), timestamp=10**12)
    got = _exchange(bridge, run, gcs, harness, [arm, kill], plain)
    got += _exchange(bridge, run, gcs, harness, [arm, kill], wrong)
    c = bridge.counters
    assert (c.unsigned, c.bad_sig, c.commands_accepted) == (2, 2, 0)
    assert run.sent == [] and run.calls == []
    assert not [m for m in got if m.get_type() == "COMMAND_ACK"]  # dropped, no ACK
    # the harness's own link stats report them
    bridge.next_heartbeat_ms = 0
    got = _exchange(bridge, run, gcs, harness, [], plain)
    stats = [m for m in got if m.get_type() == "COVCTL_LINK_STATS"]
    assert stats and (stats[0].radio_unsigned, stats[0].radio_bad_sig) == (2, 2)
    assert stats[0].get_srcSystem() == HARNESS_SYSID
    assert [m.get_srcSystem() for m in got if m.get_type() == "HEARTBEAT"] == [HARNESS_SYSID]


def test_no_key_refuses_every_command(link: Any) -> None:
    harness, gcs = link
    run = FakeRun([FakeRobot(1)])
    bridge = GcsBridge(harness, [gcs.getsockname()], key=None)
    good = mavlink_dialect.mavlink(255, 190)
    signing.enable(good, KEY, timestamp=10**12)
    _exchange(bridge, run, gcs, harness,
              [MOD.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)], good)
    assert bridge.counters.no_key == 1 and run.sent == []


def test_signed_commands_act_and_replays_are_refused(link: Any) -> None:
    harness, gcs = link
    run = FakeRun([FakeRobot(1), FakeRobot(2, alive=False)])
    bridge = GcsBridge(harness, [gcs.getsockname()], key=KEY)
    good = mavlink_dialect.mavlink(255, 190)
    signing.enable(good, KEY, timestamp=10**12)
    arm1 = MOD.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    arm2 = MOD.MAVLink_command_long_message(2, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    kill = MOD.MAVLink_command_long_message(HARNESS_SYSID, 1, 31010, 0, 1, 0, 0, 0, 0, 0, 0)
    revive = MOD.MAVLink_command_long_message(HARNESS_SYSID, 1, 31010, 0, 2, 1, 0, 0, 0, 0, 0)
    bad_robot = MOD.MAVLink_command_long_message(HARNESS_SYSID, 1, 31010, 0, 9, 0, 0, 0, 0, 0,
                                                 0)
    envcmd = MOD.MAVLink_command_long_message(HARNESS_SYSID, 1, 31012, 0, 0, 0, 0, 0, 0, 0, 0)
    plist = MOD.MAVLink_param_request_list_message(1, 1)
    got = _exchange(bridge, run, gcs, harness,
                    [arm1, arm2, kill, revive, bad_robot, envcmd, plist], good)
    assert run.sent == [(1, "COMMAND_LONG", True), (1, "PARAM_REQUEST_LIST", False)]
    assert bridge.counters.to_dead_robot == 1
    assert run.calls == [("kill", 1), ("revive", 2)]
    acks = [(m.command, m.result) for m in got if m.get_type() == "COMMAND_ACK"]
    assert acks == [(31010, 0), (31010, 0), (31010, 2), (31012, 3)]  # DENIED, UNSUPPORTED
    texts = [m.text for m in got if m.get_type() == "STATUSTEXT"]
    assert any("robot 1..2" in t for t in texts)
    assert any("no request_environment" in t for t in texts)
    # the same frame again: a replay
    frame = bytes(arm1.pack(good))
    gcs.sendto(frame, harness.getsockname())
    gcs.sendto(frame, harness.getsockname())
    _wait_readable(harness)
    bridge.poll(run)
    assert bridge.counters.replay == 1
    assert run.sent[-1] == (1, "COMMAND_LONG", True) and len(run.sent) == 3


def test_sensory_staged_echoed_applied(link: Any) -> None:
    harness, gcs = link
    run = FakeRun([FakeRobot(1)])
    bridge = GcsBridge(harness, [gcs.getsockname()], key=KEY)
    good = mavlink_dialect.mavlink(255, 190)
    signing.enable(good, KEY, timestamp=10**12)
    got = _exchange(bridge, run, gcs, harness,
                    [MOD.MAVLink_param_request_list_message(HARNESS_SYSID, 1)], good)
    vals = {m.param_id: m.param_value for m in got if m.get_type() == "PARAM_VALUE"}
    assert (vals["HIL_A_N"], vals["HIL_A0"], vals["HIL_A1"]) == (2.0, 1.0, 200.0)
    assert (vals["HIL_ENV_N"], vals["HIL_ENV_X1"]) == (4.0, pytest.approx(2.44))
    sets = [MOD.MAVLink_param_set_message(HARNESS_SYSID, 1, b"HIL_A0", 50.0, 9),
            MOD.MAVLink_param_set_message(HARNESS_SYSID, 1, b"HIL_A1", 0.5, 9),
            MOD.MAVLink_command_long_message(HARNESS_SYSID, 1, 31011, 0, 0, 0, 0, 0, 0, 0, 0)]
    got = _exchange(bridge, run, gcs, harness, sets, good)
    assert [(m.param_id, m.param_value) for m in got if m.get_type() == "PARAM_VALUE"] == \
        [("HIL_A0", 50.0), ("HIL_A1", 0.5)]
    (ack,) = [m for m in got if m.get_type() == "COMMAND_ACK"]
    assert (ack.command, ack.result) == (31011, 2)  # the run refused a = (50, 0.5)
    assert any("a_min" in m.text for m in got if m.get_type() == "STATUSTEXT")
    assert bridge.params["HIL_A1"] == 200.0  # not put in force
    got = _exchange(bridge, run, gcs, harness, [
        MOD.MAVLink_param_set_message(HARNESS_SYSID, 1, b"HIL_A1", 3.0, 9),
        MOD.MAVLink_command_long_message(HARNESS_SYSID, 1, 31011, 0, 0, 0, 0, 0, 0, 0, 0)], good)
    assert run.calls == [("sensory", [50.0, 3.0])]
    assert bridge.params["HIL_A1"] == 3.0


def test_garbage_counted(link: Any) -> None:
    harness, gcs = link
    run = FakeRun([FakeRobot(1)])
    bridge = GcsBridge(harness, [gcs.getsockname()], key=KEY)
    gcs.sendto(b"\xfd\x09hello, not mavlink at all", harness.getsockname())
    _wait_readable(harness)
    bridge.poll(run)
    assert bridge.counters.datagrams == 1 and bridge.counters.messages == 0
    assert bridge.counters.bad_frames >= 1


def test_retransmitted_command_answered_not_repeated(link: Any) -> None:
    """A retry (confirmation > 0) of the command just carried out gets its ACK
    again and is not carried out twice; a fresh command (confirmation 0) is."""
    harness, gcs = link
    run = FakeRun([FakeRobot(1), FakeRobot(2)])
    bridge = GcsBridge(harness, [gcs.getsockname()], key=KEY)
    good = mavlink_dialect.mavlink(255, 190)
    signing.enable(good, KEY, timestamp=10**12)
    kill = MOD.MAVLink_command_long_message(HARNESS_SYSID, 1, 31010, 0, 2, 0, 0, 0, 0, 0, 0)
    retry = MOD.MAVLink_command_long_message(HARNESS_SYSID, 1, 31010, 1, 2, 0, 0, 0, 0, 0, 0)
    again = MOD.MAVLink_command_long_message(HARNESS_SYSID, 1, 31010, 0, 2, 0, 0, 0, 0, 0, 0)
    got = _exchange(bridge, run, gcs, harness, [kill, retry, again], good)
    assert [(m.command, m.result) for m in got if m.get_type() == "COMMAND_ACK"] == \
        [(31010, 0)] * 3
    assert run.calls == [("kill", 2), ("kill", 2)]
