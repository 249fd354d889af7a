"""MAVLink 2 signing of ground-station commands: unsigned, wrongly signed
and replayed commands are rejected and counted, signed ones accepted, and a
restarted node (same storage) rejects what it accepted before."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from covwire import mavlink_dialect, signing
from tests.node.harness import Node, build_node

KEY = bytes(range(32))


def arm(n: Node, mav: Any, value: int = 1) -> bytes:
    return n.send(n.mod.MAVLink_command_long_message(5, 1, 400, 0, value, 0, 0, 0, 0, 0, 0),
                  mav=mav)


def link_stats(n: Node, t_ms: int) -> Any:
    return n.tick(t_ms).of("COVCTL_LINK_STATS")[-1]


def test_signed_commands(tmp_path: Path) -> None:
    key_file = tmp_path / "gcs.key"
    signing.write_key_file(key_file, KEY)
    storage = tmp_path / "node5.nv"
    good = mavlink_dialect.mavlink(255, 190)
    signing.enable(good, KEY, timestamp=10**11)
    wrong = mavlink_dialect.mavlink(255, 190)
    signing.enable(wrong, bytes(32), timestamp=10**11)
    with Node(5, key_file=key_file, storage=storage) as n:
        assert "must be signed" in n.wait_for("STATUSTEXT").of("STATUSTEXT")[0].text
        arm(n, n.mav)  # unsigned
        arm(n, wrong)  # wrong key
        assert not n.collect(0.3).of("COMMAND_ACK")
        accepted = arm(n, good)
        ack = n.wait_for("COMMAND_ACK").of("COMMAND_ACK")[0]
        assert (ack.command, ack.result) == (400, 0)
        n.write_radio(accepted)  # replay
        assert not n.collect(0.3).of("COMMAND_ACK")
        ls = link_stats(n, 0)
        assert (ls.radio_unsigned, ls.radio_bad_sig, ls.radio_replay) == (1, 1, 1)
    # restart on the same storage: the old packet is still refused
    with Node(5, key_file=key_file, storage=storage) as n:
        n.wait_for("STATUSTEXT")
        n.write_radio(accepted)
        assert not n.collect(0.3).of("COMMAND_ACK")
        assert link_stats(n, 0).radio_replay == 1
        arm(n, good)  # a fresh timestamp is accepted
        assert n.wait_for("COMMAND_ACK").of("COMMAND_ACK")[0].result == 0


def test_no_key_refuses_commands_unless_insecure() -> None:
    with Node(5) as n:
        n.wait_for("STATUSTEXT")
        arm(n, n.mav)
        assert not n.collect(0.3).of("COMMAND_ACK")
        assert link_stats(n, 0).radio_unsigned == 1


def test_key_file_must_be_private(tmp_path: Path) -> None:
    import subprocess

    key_file = tmp_path / "open.key"
    signing.write_key_file(key_file, KEY)
    os.chmod(key_file, 0o644)
    proc = subprocess.run([str(build_node()), "--id", "1", "--radio", "/dev/null", "--can",
                           "/dev/null", "--key-file", str(key_file)], capture_output=True,
                          text=True, timeout=10, check=False)
    assert proc.returncode == 2 and "chmod 600" in proc.stderr
