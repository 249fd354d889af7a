"""A node session recorded as a .tlog is readable by pymavlink's own
mavlogdump.py (the venv's script, nothing of the repository on its path),
with the covctl dialect installed into pymavlink and (standard messages
only) without it."""

from __future__ import annotations

from pathlib import Path

from tests.node.harness import Node
from tests.support.mavlogdump import check_installed, mavlogdump


def test_tlog_readable_by_mavlogdump(tmp_path: Path) -> None:
    with Node(2) as n:
        n.wait_for("STATUSTEXT")
        n.pose(1.0, 1.0, 0.0)
        n.phi(1.0)
        n.tick(0)
        n.tick(500)
        tlog = tmp_path / "node2.tlog"
        n.write_tlog(tlog)
    check_installed()
    out = mavlogdump("--dialect", "covctl", str(tlog), timeout=60)
    assert out.returncode == 0, out.stderr
    for name in ("ATT_POS_MOCAP", "SYSTEM_TIME", "COVCTL_STEP", "COVCTL_AHAT", "HEARTBEAT"):
        assert name in out.stdout, name
    plain = mavlogdump("--types", "HEARTBEAT,ATT_POS_MOCAP", str(tlog), timeout=60)
    assert plain.returncode == 0 and "ATT_POS_MOCAP" in plain.stdout, plain.stderr
