"""A node session recorded as a .tlog is readable by pymavlink's mavlogdump,
with the covctl dialect and (standard messages only) without it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pymavlink

from tests.node.harness import Node

MAVLOGDUMP = Path(pymavlink.__file__).parent / "tools" / "mavlogdump.py"
RUN_WITH_DIALECT = (
    "import sys, runpy; from covwire import mavlink_dialect as d; d.load(); "
    "sys.argv = ['mavlogdump.py'] + sys.argv[1:]; "
    f"runpy.run_path({str(MAVLOGDUMP)!r}, run_name='__main__')"
)


def test_tlog_readable_by_mavlogdump(tmp_path: Path) -> None:
    with Node(2) as n:
        n.wait_for("STATUSTEXT")
        n.pose(1.0, 1.0, 0.0)
        n.phi(1.0)
        n.tick(0)
        n.tick(500)
        tlog = tmp_path / "node2.tlog"
        n.write_tlog(tlog)
    env = {"MAVLINK20": "1", "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    out = subprocess.run([sys.executable, "-c", RUN_WITH_DIALECT, "--dialect", "covctl",
                          str(tlog)], capture_output=True, text=True, timeout=60, env=env,
                         check=False)
    assert out.returncode == 0, out.stderr
    for name in ("ATT_POS_MOCAP", "SYSTEM_TIME", "COVCTL_STEP", "COVCTL_AHAT", "HEARTBEAT"):
        assert name in out.stdout, name
    plain = subprocess.run([sys.executable, str(MAVLOGDUMP), "--types", "HEARTBEAT,ATT_POS_MOCAP",
                            str(tlog)], capture_output=True, text=True, timeout=60,
                           env=env, check=False)
    assert plain.returncode == 0 and "ATT_POS_MOCAP" in plain.stdout, plain.stderr
