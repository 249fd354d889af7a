"""hil/lockstep/gcs_bridge.py on a live SwarmBot HIL run (`python -m
hil.hil_run --gcs-key`, four node processes), over the real UDP socket with
pymavlink: a command signed with the ground-station key is forwarded and
acknowledged by its node; the same frame sent again (a replay), a command
signed with another key and an unsigned one are each dropped without an
answer and counted by the bridge (its COVCTL_LINK_STATS as system 250).
Every wait is on an observable message, with a timeout."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from covwire import mavlink_dialect, signing
from hil.lockstep.gcs_bridge import HARNESS_SYSID
from tests.node.harness import build_node

REPO = Path(__file__).resolve().parents[3]
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_RESULT_ACCEPTED = 0
STEPS = 30  # 15 s simulated at --pace 2: some 8 s of wall time once the nodes are up


class Station:
    """The test's ground station: a UDP socket bound to port 0 (the run's
    --udp endpoint, read back), the harness's address learnt from its
    datagrams, and every message received, in order."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port = int(self.sock.getsockname()[1])
        self.parser = mavlink_dialect.mavlink(254, 1)
        self.harness: tuple[str, int] | None = None
        self.received: list[Any] = []

    def pump(self) -> None:
        while True:
            try:
                data, addr = self.sock.recvfrom(65536)
            except TimeoutError:
                return
            self.harness = addr
            for m in self.parser.parse_buffer(data) or []:
                if m.get_type() != "BAD_DATA":
                    self.received.append(m)

    def wait(self, cond: Callable[[], bool], timeout: float, what: str,
             proc: subprocess.Popen[str]) -> None:
        deadline = time.monotonic() + timeout
        while not cond():
            if proc.poll() is not None:
                raise AssertionError(f"the run ended before: {what}")
            if time.monotonic() > deadline:
                raise AssertionError(f"not within {timeout} s: {what}")
            self.pump()

    def send(self, frame: bytes) -> None:
        assert self.harness is not None
        self.sock.sendto(frame, self.harness)

    def acks(self, robot: int) -> list[Any]:
        return [m for m in self.received if m.get_type() == "COMMAND_ACK"
                and m.get_srcSystem() == robot and m.command == MAV_CMD_COMPONENT_ARM_DISARM]

    def bridge_stats(self) -> Any | None:
        """The bridge's latest counters (COVCTL_LINK_STATS of system 250)."""
        own = [m for m in self.received if m.get_type() == "COVCTL_LINK_STATS"
               and m.get_srcSystem() == HARNESS_SYSID]
        return own[-1] if own else None


def _arm(key: bytes | None, robot: int, arm: bool) -> bytes:
    """A COMMAND_LONG ARM_DISARM for ``robot``, signed with ``key`` (None:
    unsigned), from system 255 component 190 as the console sends."""
    mav = mavlink_dialect.mavlink(255, 190)
    if key is not None:
        signing.enable(mav, key)
    msg = mav.command_long_encode(robot, 1, MAV_CMD_COMPONENT_ARM_DISARM, 0, float(arm),
                                  0, 0, 0, 0, 0, 0)
    return bytes(msg.pack(mav))


def test_wrong_key_replay_and_unsigned_dropped_and_counted_signed_acknowledged(
        tmp_path: Path) -> None:
    key_file = tmp_path / "gcs.key"
    key = signing.write_key_file(key_file)
    other = bytes(b ^ 0x5A for b in key)
    toml = (REPO / "hil" / "scenarios" / "swarmbot-sim16.toml").read_text()
    small = tmp_path / "sim4.toml"
    small.write_text(toml.replace('name = "swarmbot-sim16"', 'name = "sim4"')
                     .replace("count = 16", "count = 4"))
    build_node("node-host")
    gs = Station()
    proc = subprocess.Popen(
        [sys.executable, "-m", "hil.hil_run", "--scenario", str(small), "--steps", str(STEPS),
         "--out", str(tmp_path / "run"), "--udp", f"127.0.0.1:{gs.port}", "--pace", "2",
         "--gcs-key", str(key_file), "--no-progress"],
        cwd=REPO, env={**os.environ, "MAVLINK20": "1"}, stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True)
    try:
        gs.wait(lambda: gs.bridge_stats() is not None and len({
            m.get_srcSystem() for m in gs.received if m.get_type() == "HEARTBEAT"}) >= 5,
            60.0, "heartbeats of the 4 robots and the harness", proc)
        # (0) signed with the ground-station key: forwarded, robot 2 answers
        good = _arm(key, 2, False)
        gs.send(good)
        gs.wait(lambda: len(gs.acks(2)) == 1, 10.0, "robot 2's COMMAND_ACK", proc)
        assert gs.acks(2)[0].result == MAV_RESULT_ACCEPTED
        before = gs.bridge_stats()
        # (1) another key, (2) the accepted frame again, (3) no signature
        gs.send(_arm(other, 3, False))
        gs.send(good)
        gs.send(_arm(None, 4, False))
        gs.wait(lambda: (s := gs.bridge_stats()) is not None
                and s.time_usec > before.time_usec
                and s.radio_bad_sig >= 1 and s.radio_replay >= 1 and s.radio_unsigned >= 1,
                10.0, "the bridge counting the three", proc)
        out = proc.communicate(timeout=120)[0]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=30)
        gs.pump()
        gs.sock.close()
    assert proc.returncode == 0, out
    last = gs.bridge_stats()
    assert last is not None
    # each counted once, and only those
    assert (last.radio_bad_sig, last.radio_replay, last.radio_unsigned) == (1, 1, 1), last
    assert (before.radio_bad_sig, before.radio_replay, before.radio_unsigned) == (0, 0, 0)
    # none of the three reached a node: no second answer from robot 2, none from 3 or 4
    assert len(gs.acks(2)) == 1 and gs.acks(3) == [] and gs.acks(4) == []
    # and the nodes themselves saw no bad signature (the bridge dropped them)
    nodes = [m for m in gs.received if m.get_type() == "COVCTL_LINK_STATS"
             and 1 <= m.get_srcSystem() <= 4]
    assert nodes and all(m.radio_bad_sig == 0 and m.radio_replay == 0 for m in nodes)
