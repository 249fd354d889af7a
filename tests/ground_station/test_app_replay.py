"""The console as an operator uses it on a recorded HIL run (tlog replay):
rows per robot, the map with each robot's glyph where the run record says
the robot ended, values against the run record, and commands refused with
a reason; plus the command line's bad-input errors."""

from __future__ import annotations

import asyncio
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from ground_station import connection, mapview
from ground_station.app import Console
from ground_station.link import Link
from ground_station.model import SwarmModel
from ground_station.widgets import RowsView
from tests.ground_station.conftest import REPO


def _console(run: Path, speed: float = 0.0) -> Console:
    model = SwarmModel()
    model.load_run_dir(run)
    conn = connection.open_endpoint(connection.check_tlog(run / "mavlink.tlog"))
    return Console(model, Link(conn, model, replay_speed=speed), title="replay")


def test_replay_screen_matches_run_record(recorded_run: Path, tmp_path: Path) -> None:
    summary = json.loads((recorded_run / "summary.json").read_text())
    app = _console(recorded_run)
    seen: dict[str, str] = {}

    async def drive() -> None:
        async with app.run_test(size=(180, 50)) as pilot:
            for _ in range(100):
                await pilot.pause(0.1)
                if app.link is not None and app.link.finished:
                    break
            app.redraw(force=True)
            await pilot.pause(0.2)
            seen["map"] = app.query_one("#map", RowsView).plain
            seen["table"] = app.query_one("#table", RowsView).plain
            await pilot.press("colon")
            await pilot.press(*"arm 3")
            await pilot.press("enter")
            await pilot.press("colon", *"dance 2")
            await pilot.press("enter")
            await pilot.press("colon", *f"save {tmp_path / 'figs'}")
            await pilot.press("enter")
            await pilot.pause(0.3)
            seen["log"] = str(app.query_one("#log").render())

    asyncio.run(drive())
    assert app.link is not None and app.link.finished
    rows = seen["table"].splitlines()
    assert rows[0].startswith("robot")
    assert len(rows) == 1 + len(summary["robots"])
    a_true = np.array(summary["sensory"]["a"])
    for rec, row in zip(summary["robots"], rows[1:], strict=True):
        rid = rec["id"]
        assert row.split()[:2] == [mapview.glyph(rid), str(rid)]
        # the parameter error column against the run record's final a-hat
        want = float(np.linalg.norm(np.array(rec["final_a_hat"]) - a_true))
        assert f"{want:.1f}" in row.split()
    # each glyph is where the run record's final pose puts it (within one
    # character: the last step's pose is at most 0.5 s older)
    lay = app.map_layout
    assert lay is not None
    grid = seen["map"].splitlines()
    for rec in summary["robots"]:
        x, y = rec["final_pose"]
        r, c = lay.cell_of(x, y)
        window = [grid[rr][cc] for rr in range(max(0, r - 1), min(lay.rows, r + 2))
                  for cc in range(max(0, c - 1), min(lay.cols, c + 2))]
        assert mapview.glyph(rec["id"]) in window, (rec["id"], r, c)
    env = np.array(summary["environment"]["polygons"][0])
    assert math.isclose(lay.x0, env[:, 0].min()) and math.isclose(lay.y1, env[:, 1].max())
    assert "arm robot 3: not sent (a replay cannot send commands)" in seen["log"]
    assert "'dance 2': 'dance': unknown command" in seen["log"]
    assert (tmp_path / "figs" / "map.png").stat().st_size > 10_000
    assert (tmp_path / "figs" / "cost.png").stat().st_size > 5_000


def test_replay_cost_matches_run_record(recorded_run: Path) -> None:
    """The console's coverage cost H (true phi from the run record, a 48 x 48
    grid, the positions the nodes reported) against the harness's H of the
    same run (true positions): first and last control step."""
    app = _console(recorded_run)

    async def drive() -> None:
        async with app.run_test(size=(160, 48)) as pilot:
            for _ in range(100):
                await pilot.pause(0.1)
                if app.link is not None and app.link.finished:
                    break

    asyncio.run(drive())
    cost = dict(app.model.cost)
    assert sorted(cost) == list(range(1, 21))  # one sample per control step
    # the run record's row k is the swarm at the k-th step's time (t = (k + 1)
    # 0.5 s), the node's step k + 1
    rows = np.genfromtxt(recorded_run / "timeseries.csv", delimiter=",", names=True)
    dev = [abs(cost[int(k) + 1] / h - 1) for k, h in zip(rows["step"], rows["cost_H"],
                                                          strict=True)]
    print("console H vs run record, relative:", dev)
    assert len(dev) >= 4 and max(dev) < 0.005
    assert cost[20] < 0.6 * cost[1]


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "ground_station", *args], cwd=REPO,
                          capture_output=True, text=True, timeout=60, check=False,
                          env={**os.environ, "MAVLINK20": "1"})


def test_cli_bad_input_exit_2_without_traceback(tmp_path: Path) -> None:
    notlog = tmp_path / "notes.tlog"
    notlog.write_text("hello\n" * 10)
    loose = tmp_path / "loose.key"
    loose.write_text("00" * 32 + "\n")
    loose.chmod(0o644)
    cases = [
        (["bogus:1:2"], "not a connection string"),
        (["udpin:0.0.0.0:70000"], "port '70000' is not 1..65535"),
        (["--key", str(tmp_path / "none.key")], "none.key: no such file"),
        (["--key", str(loose)], "mode 0644"),
        (["--replay", str(notlog)], "not a tlog"),
        (["--run-dir", str(tmp_path)], "summary.json: no such file"),
        (["tcp:127.0.0.1:1"], "tcp:127.0.0.1:1: cannot open (Connection refused)"),
    ]
    for args, says in cases:
        p = _cli(*args)
        assert p.returncode == 2, (args, p.stderr)
        assert says in p.stderr and p.stderr.startswith("error: "), (args, p.stderr)
        assert "Traceback" not in p.stderr
