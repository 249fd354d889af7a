"""The console against a live HIL run (node processes, harness bridge) with
MAVProxy listening on a second endpoint: an operator types commands and
reads the answers on screen.  Checks: each robot's row and glyph, ACKs and
PARAM_VALUE echoes, a refused command's reason, kill/revive through the
harness (in the run record), a sensory change the run refuses (reason on
screen), an unsigned command dropped by the harness and counted, and
MAVProxy seeing every robot and the harness as its own system."""

from __future__ import annotations

import asyncio
import json
import os
import re
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Coroutine
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from textual.pilot import Pilot

from covwire import signing
from ground_station import mapview
from ground_station.__main__ import read_key
from ground_station.app import HB_STALE_S, RED, Console
from ground_station.link import Link
from ground_station.model import SwarmModel
from ground_station.widgets import RowsView
from tests.ground_station.conftest import (
    REPO,
    console_endpoint,
    free_udp_port,
    udp_bound,
    wait_until,
)

REPORT = REPO / "build" / "reports" / "gcs_hil.json"
N = 16
a1_want = [1.0, 1.0, 150.0, 1.0, 1.0, 1.0, 150.0, 1.0, 1.0]
square_want = [(-0.1, -0.1), (2.54, -0.1), (2.54, 2.54), (-0.1, 2.54)]
STEPS = 70  # 35 s of simulated time at --pace 1: room for the whole session
HIL_CMD = os.environ.get("GCS_TEST_HIL", "")  # a stand-in harness command, for development



def _mavproxy() -> str | None:
    exe = Path(sys.executable).parent / "mavproxy.py"
    return str(exe) if exe.is_file() else shutil.which("mavproxy.py")


@pytest.mark.slow
def test_console_commands_a_live_hil_run(tmp_path: Path) -> None:
    mavproxy = _mavproxy()
    if mavproxy is None:
        pytest.fail("mavproxy.py is not installed (pyproject.toml dev dependency MAVProxy)")
    key_file = tmp_path / "gcs.key"
    signing.write_key_file(key_file)
    conn, p_console = console_endpoint()
    p_mavproxy = free_udp_port()
    env = {**os.environ, "MAVLINK20": "1"}
    mp_out = (tmp_path / "mavproxy.txt").open("w")
    mp = subprocess.Popen([mavproxy, "--master", f"udpin:127.0.0.1:{p_mavproxy}",
                           "--non-interactive", "--state-basedir", str(tmp_path),
                           # the link module only (vehicle detection, forwarding): the
                           # parameter and FTP fetches of the other modules slow MAVProxy's
                           # loop until its UDP buffer overflows on the 1 Hz bursts
                           "--default-modules", "link",
                           "--logfile", str(tmp_path / "mavproxy.tlog")],
                          cwd=tmp_path, stdout=mp_out, stderr=subprocess.STDOUT, env=env,
                          stdin=subprocess.DEVNULL)
    run_dir = tmp_path / "run"
    hil = [*(HIL_CMD.split() if HIL_CMD else [sys.executable, "-m", "hil.hil_run"]),
           "--steps", str(STEPS), "--seed", "2", "--out", str(run_dir),
           "--udp", f"127.0.0.1:{p_console}", "--udp", f"127.0.0.1:{p_mavproxy}",
           "--pace", "1", "--gcs-key", str(key_file), "--no-progress"]
    wait_until(lambda: udp_bound(p_mavproxy), 20.0, f"MAVProxy bound to udp port {p_mavproxy}")
    model = SwarmModel()
    app = Console(model, Link(conn, model, key=read_key(key_file)), ack_timeout_s=1.0,
                  retries=2)
    seen: dict[str, object] = {}
    hil_proc = subprocess.Popen(hil, cwd=REPO, env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)

    answers: list[list[str]] = []

    async def until(pilot: Pilot[None], cond: Callable[[], bool], timeout: float,
                    what: str) -> None:
        t0 = time.monotonic()
        while not cond():
            if time.monotonic() - t0 > timeout:
                raise AssertionError(f"not achieved within {timeout} s: {what}")
            await pilot.pause(0.05)

    async def command(pilot: Pilot[None], text: str, typed: bool = True) -> str:
        n0 = len(app.commands.log)
        if typed:
            await pilot.press("colon", *text, "enter")
        else:
            app.run_command(text)
        await until(pilot, lambda: not app.commands.pending, 8.0, f"answer to {text!r}")
        app.redraw(force=True)
        await pilot.pause(0.1)
        log = str(app.query_one("#log").render())
        answers.append([o.text for o in app.commands.log[n0:] if o.ok is not None])
        return log

    async def drive() -> None:
        async with app.run_test(size=(180, 50)) as pilot:
            await until(pilot, lambda: len(model.robots) >= N and model.env is not None
                        and model.a_true is not None, 40.0,
                        "16 robots, the environment (ENV_*) and the truth (HIL_A*) known")
            assert model.env_source.startswith("robot ")
            assert model.truth_source == "harness HIL_A*"
            log = await command(pilot, "disarm 2")
            assert "disarm robot 2: COMMAND_ACK ACCEPTED" in log
            await until(pilot, lambda: not model.robots[2].armed, 3.0, "robot 2 disarmed")
            log = await command(pilot, "arm 2")
            assert "arm robot 2: COMMAND_ACK ACCEPTED" in log
            # a gain of the motion controller (the shadow check of cov_step is
            # not affected), then one outside its range: the node keeps its value
            log = await command(pilot, "set 3 CTL_KV 1.5")
            assert "set robot 3 CTL_KV = 1.5: PARAM_VALUE CTL_KV = 1.5" in log
            log = await command(pilot, "set 3 CTL_VMAX 5")
            assert re.search(r"set robot 3 CTL_VMAX = 5: PARAM_VALUE CTL_VMAX = [0-9.]+ "
                             r"\(refused: the value in force is [0-9.]+, not 5\)", log), log
            log = await command(pilot, "land 4")
            assert "land robot 4: COMMAND_ACK UNSUPPORTED (refused: not supported by the " \
                   "receiver)" in log
            log = await command(pilot, "kill 5")
            assert "kill robot 5: COMMAND_ACK ACCEPTED" in log
            await until(pilot, lambda: model.clock - (model.robots[5].last_heartbeat or 0) > 3.5,
                        6.0, "robot 5 silent after the kill")
            app.redraw(force=True)
            await pilot.pause(0.1)
            table = app.query_one("#table", RowsView)
            seen["row5_dead"] = table.plain.splitlines()[5]
            seen["row5_style"] = table.rows[5][0][1]
            log = await command(pilot, "revive 5")
            assert "revive robot 5: COMMAND_ACK ACCEPTED" in log
            # the harness configures the revived node (PARAM_SETs in lockstep) first
            await until(pilot, lambda: model.clock - (model.robots[5].last_heartbeat or 0) < 1.5,
                        10.0, "robot 5 back (heartbeat)")
            assert model.a_true is not None
            a0 = model.a_true.copy()
            log = await command(pilot, "sensory 0.5 1 1 1 1 1 1 1 1", typed=False)
            assert "apply sensory a: COMMAND_ACK DENIED (refused: denied by the receiver)" in log
            await until(pilot, lambda: any("a_min" in e.text for e in model.events), 2.0,
                        "the harness's reason (STATUSTEXT)")
            # the truth shown is still the one in force
            await until(pilot, lambda: not model.truth_staging and model.a_true is not None
                        and model.a_true.tolist() == a0.tolist(), 5.0, "truth back to a0")
            a1 = a1_want
            log = await command(pilot, "sensory " + " ".join(f"{v:g}" for v in a1),
                                typed=False)
            assert "apply sensory a: COMMAND_ACK ACCEPTED" in log
            assert model.a_true is not None and model.a_true.tolist() == a1
            square = square_want
            log = await command(pilot, "env " + " ".join(f"{x:g},{y:g}" for x, y in square),
                                typed=False)
            assert "apply environment: COMMAND_ACK ACCEPTED" in log, answers[-1]
            # the nodes are reconfigured; their ENV_* echoes redraw the map
            await until(pilot, lambda: model.env is not None and np.allclose(
                model.env.bounds, (-0.1, -0.1, 2.54, 2.54), atol=1e-4), 5.0,
                "the new environment from the nodes' ENV_* parameters")
            # an unsigned command: the harness drops it without an ACK and counts it
            unsigned0 = (model.harness.link.get("radio_unsigned", 0)
                         if model.harness is not None else 0)
            conn.mav.signing.sign_outgoing = False
            log = await command(pilot, "arm 1")
            conn.mav.signing.sign_outgoing = True
            assert "arm robot 1: no answer after 3 tries of 1 s" in log
            await until(pilot, lambda: model.harness is not None
                        and model.harness.link.get("radio_unsigned", 0) >= unsigned0 + 3, 3.0,
                        "the harness counting the three unsigned tries")
            app.redraw(force=True)
            await pilot.pause(0.1)
            seen["status"] = str(app.query_one("#status").render())
            await until(pilot, lambda: hil_proc.poll() is not None, 60.0, "the HIL run ending")
            app.redraw(force=True)
            await pilot.pause(0.2)
            seen["map"] = app.query_one("#map", RowsView).plain
            seen["table"] = app.query_one("#table", RowsView).plain
            seen["layout"] = app.map_layout

    try:
        asyncio.run(drive())
    finally:
        if hil_proc.poll() is None:
            hil_proc.kill()
        hil_out = hil_proc.communicate(timeout=30)[0]
        mp.terminate()
        try:
            mp.wait(timeout=10)
        except subprocess.TimeoutExpired:
            mp.kill()
        mp_out.close()
    assert hil_proc.returncode == 0, hil_out
    summary = json.loads((run_dir / "summary.json").read_text())
    events = [(e.get("event"), e.get("robot")) for e in summary["nodes"]["events"]]
    assert ("request_kill", 5) in events and ("request_revive", 5) in events
    evs = summary["nodes"]["events"]
    assert [e["a"] for e in evs if e.get("event") == "request_sensory"] == [a1_want]
    (poly,) = [e["polygon"] for e in evs if e.get("event") == "request_environment"]
    assert np.allclose(poly, square_want, atol=1e-6)  # REAL32 on the wire
    # the screen: one row per robot, a dead robot drawn red-flagged by its age
    rows = str(seen["table"]).splitlines()
    assert len(rows) == 1 + N
    assert float(str(seen["row5_dead"]).split()[-2]) > HB_STALE_S, seen["row5_dead"]
    assert seen["row5_style"] == RED
    lay = seen["layout"]
    assert isinstance(lay, mapview.Layout)
    grid = str(seen["map"]).splitlines()
    for rec in summary["robots"]:
        r, c = lay.cell_of(*rec["final_pose"])
        window = [grid[rr][cc] for rr in range(max(0, r - 1), min(lay.rows, r + 2))
                  for cc in range(max(0, c - 1), min(lay.cols, c + 2))]
        assert mapview.glyph(rec["id"]) in window, (rec["id"], r, c)
    assert "refused unsigned" in str(seen["status"])
    # MAVProxy saw every robot and the harness as systems of their own
    mp_text = (tmp_path / "mavproxy.txt").read_text()
    detected = {int(x) for x in re.findall(r"Detected vehicle (\d+):\d+", mp_text)}
    assert detected == set(range(1, N + 1)) | {250}, mp_text[-2000:]
    rtt = sorted(app.commands.round_trips)
    rec = {"ack_round_trip_ms_median": 1e3 * rtt[len(rtt) // 2],
           "ack_round_trip_ms_max": 1e3 * rtt[-1], "answers": len(rtt),
           "mavproxy_systems": sorted(detected),
           "console_messages": model.messages,
           "frame_ms_median": 1e3 * sorted(app.stats.frame_s)[len(app.stats.frame_s) // 2]}
    REPORT.parent.mkdir(parents=True, exist_ok=True)
    REPORT.write_text(json.dumps(rec, indent=2) + "\n")
    print(json.dumps(rec))


def test_console_short_live_session(tmp_path: Path) -> None:
    """The quick version for every CI run: a signed ARM_DISARM answered
    ACCEPTED, a kill through the harness in the run record, and an unsigned
    command dropped by the harness (no ACK, counted) with the reason on screen."""
    key_file = tmp_path / "gcs.key"
    signing.write_key_file(key_file)
    conn, port = console_endpoint()
    run_dir = tmp_path / "run"
    hil = [*(HIL_CMD.split() if HIL_CMD else [sys.executable, "-m", "hil.hil_run"]),
           "--steps", "56", "--seed", "4", "--out", str(run_dir), "--udp", f"127.0.0.1:{port}",
           "--pace", "2", "--gcs-key", str(key_file), "--no-progress"]
    model = SwarmModel()
    app = Console(model, Link(conn, model, key=read_key(key_file)), ack_timeout_s=0.5,
                  retries=1)
    proc = subprocess.Popen(hil, cwd=REPO, env={**os.environ, "MAVLINK20": "1"},
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    logs: dict[str, str] = {}

    async def wait(pilot: Pilot[None], cond: Callable[[], bool], timeout: float,
                   what: str) -> None:
        t0 = time.monotonic()
        while not cond():
            if time.monotonic() - t0 > timeout:
                raise AssertionError(f"not achieved within {timeout} s: {what}")
            await pilot.pause(0.05)

    async def drive() -> None:
        async with app.run_test(size=(160, 48)) as pilot:
            await wait(pilot, lambda: len(model.robots) >= N and model.harness is not None,
                       30.0, "16 robots and the harness seen")
            for text in ("disarm 2", "kill 5"):
                await pilot.press("colon", *text, "enter")
                await wait(pilot, lambda: not app.commands.pending, 5.0, f"answer to {text}")
            conn.mav.signing.sign_outgoing = False
            await pilot.press("a")  # arm all, unsigned
            await wait(pilot, lambda: not app.commands.pending, 5.0, "arm all given up")
            conn.mav.signing.sign_outgoing = True
            await wait(pilot, lambda: model.harness is not None
                       and model.harness.link.get("radio_unsigned", 0) >= 2 * N, 3.0,
                       "the harness counting 2 x 16 unsigned commands")
            app.redraw(force=True)
            await pilot.pause(0.1)
            logs["log"] = "\n".join(o.text for o in app.commands.log)
            await wait(pilot, lambda: proc.poll() is not None, 30.0, "the run ending")

    try:
        asyncio.run(drive())
    finally:
        if proc.poll() is None:
            proc.kill()
        out = proc.communicate(timeout=30)[0]
    assert proc.returncode == 0, out
    log = logs["log"]
    assert "disarm robot 2: COMMAND_ACK ACCEPTED" in log
    assert "kill robot 5: COMMAND_ACK ACCEPTED" in log
    for rid in range(1, N + 1):
        assert f"arm robot {rid}: no answer after 2 tries of 0.5 s (refused or not received: " \
               "an unsigned or wrongly signed command is dropped without an ACK)" in log
    summary = json.loads((run_dir / "summary.json").read_text())
    assert ("request_kill", 5) in [(e.get("event"), e.get("robot"))
                                   for e in summary["nodes"]["events"]]
    assert [r["alive"] for r in summary["robots"]].count(False) == 1


def beside(proc: subprocess.Popen[str], drive: Callable[[], Coroutine[Any, Any, None]]) -> None:
    """Runs the console session ``drive`` while the harness ``proc`` runs,
    then stops the harness."""
    try:
        asyncio.run(drive())
    finally:
        proc.kill()
        proc.communicate(timeout=30)


def test_console_with_the_quad_hil(tmp_path: Path) -> None:
    """The quad-rotor HIL (hil/hil_quad.py, same bridge): three cameras with
    their fields of view on the map, a signed ARM_DISARM answered, a kill
    through the harness (system 250) accepted, a second one refused with the
    reason, and what that harness does not offer (a sensory change: the
    quad-rotors' phi is compiled in) refused with the reason on screen."""
    key_file = tmp_path / "gcs.key"
    signing.write_key_file(key_file)
    conn, port = console_endpoint()
    run_dir = tmp_path / "quad"
    hil = [sys.executable, "-m", "hil.hil_quad", "--steps", "150", "--out", str(run_dir),
           "--udp", f"127.0.0.1:{port}", "--gcs-key", str(key_file), "--no-progress"]
    model = SwarmModel()
    app = Console(model, Link(conn, model, key=read_key(key_file)), ack_timeout_s=0.5,
                  retries=1)
    proc = subprocess.Popen(hil, cwd=REPO, env={**os.environ, "MAVLINK20": "1"},
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    seen: dict[str, str] = {}

    async def wait(pilot: Pilot[None], cond: Callable[[], bool], timeout: float,
                   what: str) -> None:
        t0 = time.monotonic()
        while not cond():
            if time.monotonic() - t0 > timeout:
                raise AssertionError(f"not achieved within {timeout} s: {what}")
            await pilot.pause(0.05)

    async def drive() -> None:
        async with app.run_test(size=(160, 48)) as pilot:
            await wait(pilot, lambda: len(model.robots) >= 3 and model.env is not None
                       and all(r.is_quad and r.z is not None for r in model.robots.values()),
                       30.0, "3 quad-rotors with their height, and the environment")
            # the run goes at ~15x real time: the pilot's key presses wait for
            # the process to go idle, which the reader thread never lets it,
            # so the commands go in through the command line's handler
            for text in ("disarm 2", "kill 3", "kill 3", "sensory 1 1 1"):
                app.run_command(text)
                await wait(pilot, lambda: not app.commands.pending, 5.0, f"answer to {text}")
            app.redraw(force=True)
            await pilot.pause(0.1)
            seen["log"] = "\n".join(o.text for o in app.commands.log)
            seen["map"] = app.query_one("#map", RowsView).plain
            seen["table"] = app.query_one("#table", RowsView).plain

    beside(proc, drive)
    assert "disarm robot 2: COMMAND_ACK ACCEPTED" in seen["log"]
    log = seen["log"].splitlines()
    kills = [x for x in log if x.startswith("kill robot 3: COMMAND_ACK")]
    assert kills[0] == "kill robot 3: COMMAND_ACK ACCEPTED"
    assert kills[1].startswith("kill robot 3: COMMAND_ACK DENIED")  # it is down already
    assert "apply sensory a: COMMAND_ACK UNSUPPORTED (refused: not supported by the receiver)" \
        in log
    assert mapview.FOV in seen["map"]
    assert all(g in seen["map"] for g in "123")
    rows = seen["table"].splitlines()
    assert len(rows) == 4 and all(", z " in r for r in rows[1:])


def test_console_draws_the_quad_hils_rectangles(tmp_path: Path) -> None:
    """quad3-rect in the quad-rotor HIL: the console learns each node's
    rectangular field of view from its CAM_FOV / CAM_THETA1 / CAM_THETA2
    and draws it on the map turned by the robot's yaw."""
    conn, port = console_endpoint()
    hil = [sys.executable, "-m", "hil.hil_quad", "--scenario", "quad3-rect", "--steps", "60",
           "--out", str(tmp_path / "rect"), "--udp", f"127.0.0.1:{port}", "--no-progress"]
    model = SwarmModel()
    app = Console(model, Link(conn, model), ack_timeout_s=0.5, retries=1)
    proc = subprocess.Popen(hil, cwd=REPO, env={**os.environ, "MAVLINK20": "1"},
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    seen: dict[str, Any] = {}

    def drawn() -> bool:
        robots = list(model.robots.values())
        return len(robots) >= 3 and model.env is not None and all(
            r.is_quad and r.z is not None and r.heading is not None
            and model.fov_of(r).rect for r in robots)

    async def drive() -> None:
        async with app.run_test(size=(160, 48)) as pilot:
            t0 = time.monotonic()
            while not drawn():
                assert time.monotonic() - t0 < 30.0, "3 quad-rotors with their rectangles"
                await pilot.pause(0.05)
            app.redraw(force=True)
            await pilot.pause(0.1)
            with model.lock:
                seen["fov"] = [model.fov_of(r) for r in model.robots.values()]
            seen["map"] = app.query_one("#map", RowsView).plain

    beside(proc, drive)
    for fov in seen["fov"]:
        assert (fov.theta1, fov.theta2) == pytest.approx(
            (np.radians(35.0), np.radians(27.7065)), rel=1e-5)
    assert mapview.FOV in seen["map"] and all(g in seen["map"] for g in "123")
