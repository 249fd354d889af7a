"""The HIL with the boards' own images: ``--target cortex-m3`` runs every node
as its Cortex-M3 image under ``qemu-system-arm -M mps2-an385 -icount
shift=0`` (hil/lockstep/qemu_node.py) on the radio ptys and CAN streams the
host node processes get.

* Bit-exact: the same scenario and seed on host and on cortex-m3 give the
  same node outputs, message by message and field by field (every
  COVCTL_STEP and COVCTL_AHAT among them), the same final poses, and so the
  same run record (tlog, CAN log, time series).  No message names the
  target, so nothing is left out of the comparison.
* The same for the quad-rotor node's image (quad3-failures, short).
* Faults (kill and revive, a signal that kills, a node that hangs) are
  reported as for host nodes, and the run is the same as on the host.
* Instructions per control step (QEMU's instruction counter) in
  summary.json.
* What the target cannot do is an error naming the scenario and what is
  missing, never a run on the host instead.

A missing qemu-system-arm fails these tests (tools/install-deps.sh installs
it), or skips them with COVCTL_ALLOW_MISSING_TOOLS=1 (tests/firmware/
build_helpers.py).
"""

from __future__ import annotations

import json
import signal
import struct
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil

from hil.hil_run import HilResult, HilRun
from hil.hil_run import main as hil_main
from hil.lockstep import lockstep as lockstep_mod
from hil.lockstep import qemu_node
from hil.lockstep.qemu_node import CM3_IMAGES, TargetError
from hil.lockstep.supervisor import Supervisor
from hil.scenarios import scenario as scen
from tests.firmware.build_helpers import REPO, describe, make, require_tool, run
from tests.node import test_cm3_node as cm3_node_tests
from tests.node import test_node_stack as node_stack
from tests.node.harness import build_node
from tests.support.tally import check_shadow_counts

STEPS = 6  # sim16 as it is (16 robots, seed 1), 3 s simulated


def _cm3_image() -> Path:
    require_tool(qemu_node.QEMU)
    proc = make("node-cm3")
    assert proc.returncode == 0, describe(proc)
    return CM3_IMAGES["swarmbot"]


def _run(target: str, out: Path, steps: int, sc: scen.CoverageScenario | None = None,
         **kw: Any) -> HilResult:
    binary = build_node("node-host") if target == "host" else _cm3_image()
    return HilRun(sc or scen.load_coverage("swarmbot-sim16"), out, seed=1, steps=steps,
                  binary=binary, progress=False, udp=None, target=target, **kw).run()


def tlog_messages(path: Path) -> list[tuple[int, int, str, dict[str, Any]]]:
    """Every message of a tlog: (time stamp, sender's system id, type, fields)."""
    mlog = mavutil.mavlink_connection(str(path), dialect="covctl")
    out: list[tuple[int, int, str, dict[str, Any]]] = []
    while True:
        m = mlog.recv_msg()
        if m is None:
            break
        if m.get_type() == "BAD_DATA":
            raise AssertionError(f"{path}: undecodable bytes at {len(out)}")
        out.append((round(m._timestamp * 1e6), m.get_srcSystem(), m.get_type(), m.to_dict()))
    return out


@pytest.fixture(scope="module")
def pair(tmp_path_factory: pytest.TempPathFactory) -> dict[str, HilResult]:
    base = tmp_path_factory.mktemp("cm3")
    return {t: _run(t, base / t, STEPS) for t in ("host", "cortex-m3")}


def test_host_and_cortex_m3_nodes_give_the_same_outputs(pair: dict[str, HilResult]) -> None:
    host, cm3 = pair["host"], pair["cortex-m3"]
    assert host.exit_code == 0 and cm3.exit_code == 0
    assert cm3.summary["reference_check"]["passed"]
    check_shadow_counts(cm3.summary, 16 * STEPS)
    assert (host.summary["target"], cm3.summary["target"]) == ("host", "cortex-m3")
    a, b = tlog_messages(host.out / "mavlink.tlog"), tlog_messages(cm3.out / "mavlink.tlog")
    by_type = {k: sum(1 for x in a if x[2] == k) for k in ("COVCTL_STEP", "COVCTL_AHAT")}
    assert by_type["COVCTL_STEP"] == 16 * STEPS and by_type["COVCTL_AHAT"] >= 16 * STEPS
    assert len(a) == len(b)
    for k, (x, y) in enumerate(zip(a, b, strict=True)):
        assert x == y, f"message {k}: host {x}\n  cortex-m3 {y}"
    assert [r["final_pose"] for r in host.summary["robots"]] == \
        [r["final_pose"] for r in cm3.summary["robots"]]
    assert [r["final_a_hat"] for r in host.summary["robots"]] == \
        [r["final_a_hat"] for r in cm3.summary["robots"]]
    # and so the whole record: traffic both ways, the CAN log, the time series
    assert (host.out / "mavlink.tlog").read_bytes() == (cm3.out / "mavlink.tlog").read_bytes()
    asc = [(r.out / "can.asc").read_text().splitlines()[1:] for r in (host, cm3)]
    assert asc[0] == asc[1]
    assert (host.out / "timeseries.csv").read_bytes() == \
        (cm3.out / "timeseries.csv").read_bytes()


def test_cortex_m3_instructions_per_step_in_the_summary(pair: dict[str, HilResult]) -> None:
    assert pair["host"].summary["nodes"]["instructions_per_step"] is None
    data = json.loads((pair["cortex-m3"].out / "summary.json").read_text())
    ins = data["nodes"]["instructions_per_step"]
    assert data["nodes"]["target"] == "cortex-m3"
    assert ins["board_hz"] == 40_000_000 and ins["cpi_assumed"] == 1 and ins["period_ms"] == 500
    assert [p["robot"] for p in ins["per_node"]] == list(range(1, 17))
    assert all(p["steps"] == STEPS for p in ins["per_node"])
    for p in ins["per_node"]:
        assert 10_000 < p["min"] <= p["median"] <= p["max"] < 20_000_000, p
        assert p["period_share"] == pytest.approx(p["median"] / 20e6)
    assert ins["min"] == min(p["min"] for p in ins["per_node"])
    assert ins["max"] == max(p["max"] for p in ins["per_node"])
    assert ins["period_share_max"] == pytest.approx(ins["max"] / 20e6)
    assert 100 < ins["idle_wakeup_instructions"] < 1000
    rows = (pair["cortex-m3"].out / "instructions.csv").read_text().splitlines()
    assert rows[0] == "robot,t_s,instructions,icount_delta,systick_wakes,idle_cost"
    assert len(rows) == 1 + 16 * STEPS
    for row in rows[1:]:
        _robot, _t, n, delta, wakes, cost = row.split(",")
        # the idle turns out (the cost is written to 0.1 instruction)
        assert abs(int(n) - (int(delta) - int(wakes) * float(cost))) <= int(wakes) * 0.05 + 1
    assert not (pair["host"].out / "instructions.csv").exists()


def test_cortex_m3_stack_high_water_painted_and_within_the_call_graph(
        pair: dict[str, HilResult], tmp_path: Path) -> None:
    """The stack painted at reset and read back at each node's end: every
    node's mark is more than the control step alone needs (a few hundred
    bytes: it ran) and no more than the call graph's deepest path from the
    reset handler (its frame, the painting's, main's path) plus the interrupt
    reserve."""
    assert pair["host"].summary["nodes"]["stack"] is None
    st = pair["cortex-m3"].summary["nodes"]["stack"]
    depth, path = node_stack.deepest_stack("swarmbot", tmp_path, root="cm3_reset")
    bound = depth + node_stack.RESERVE
    assert st["region_bytes"] == node_stack.STACK_REGION
    assert [p["robot"] for p in st["per_node"]] == list(range(1, 17))
    for p in st["per_node"]:
        assert 256 < p["high_water_bytes"] <= bound, (p, depth, path)
        assert p["margin_bytes"] == st["region_bytes"] - p["high_water_bytes"]
    assert st["margin_bytes_min"] == min(p["margin_bytes"] for p in st["per_node"])
    assert pair["cortex-m3"].summary["nodes"]["instructions_per_step"]["overruns"] == []


def test_stack_high_water_of_a_painted_region() -> None:
    paint = 0xA5A5A5A5
    region = struct.pack("<I", paint) * 100
    assert qemu_node.stack_high_water(region, paint) == 0
    used = region[:4 * 37] + struct.pack("<I", 0) + region[4 * 38:]
    assert qemu_node.stack_high_water(used, paint) == 400 - 4 * 37
    assert qemu_node.stack_high_water(b"\0" * 400, paint) == 400  # to the bottom
    with pytest.raises(ValueError, match="whole words"):
        qemu_node.stack_high_water(region[:-1], paint)


def test_a_step_longer_than_its_period_fails_the_run(
        pair: dict[str, HilResult], monkeypatch: pytest.MonkeyPatch) -> None:
    """A board 1,000 times slower: every counted step overruns its period,
    each is listed, and the run fails."""
    ins = pair["cortex-m3"].summary["nodes"]["instructions_per_step"]
    slow = {**ins, "board_hz": ins["board_hz"] // 1000}
    cycles = slow["board_hz"] * slow["period_ms"] / 1000.0
    assert ins["min"] > cycles  # so every step overruns on the slow board
    summary = {"nodes": {"instructions_per_step": {**slow, "overruns": [
        {"robot": 1, "t_s": 0.5, "instructions": ins["min"]}]}}}
    assert lockstep_mod.overruns(summary) == summary["nodes"]["instructions_per_step"]["overruns"]
    monkeypatch.setitem(qemu_node.BOARD_HZ, "swarmbot", ins["board_hz"] // 1000)
    sc = replace(scen.load_coverage("swarmbot-sim16"), n_robots=2)
    res = _run("cortex-m3", pair["cortex-m3"].out.parent / "slow-board", 2, sc)
    over = res.summary["nodes"]["instructions_per_step"]["overruns"]
    assert res.exit_code == 1 and res.summary["reference_check"]["passed"]
    assert len(over) == 2 * 2 and {o["robot"] for o in over} == {1, 2}


def test_faults_on_cortex_m3_as_on_the_host(tmp_path: Path) -> None:
    """Kill and revive (the revived image boots with the storage saved at the
    kill), SIGTERM (QEMU ends cleanly on it: reported as the signal, as a
    host node is killed by it) and SIGSEGV: the same reports, the same run."""
    sc = replace(scen.load_coverage("swarmbot-sim16"), n_robots=4)
    faults = (scen.Fault(2, "kill", 1.0), scen.Fault(2, "revive", 2.0),
              scen.Fault(3, "signal", 1.5, "SIGTERM"), scen.Fault(4, "signal", 2.0, "SIGSEGV"))
    res = {t: _run(t, tmp_path / t, 6, sc, faults=faults) for t in ("host", "cortex-m3")}
    host, cm3 = res["host"].summary, res["cortex-m3"].summary
    assert cm3["nodes"]["events"] == host["nodes"]["events"]
    crashes = [(c["robot"], c["signal"], c["returncode"]) for c in cm3["nodes"]["crashes"]]
    assert crashes == [(3, "SIGTERM", -signal.SIGTERM), (4, "SIGSEGV", -signal.SIGSEGV)]
    assert crashes == [(c["robot"], c["signal"], c["returncode"])
                       for c in host["nodes"]["crashes"]]
    assert [(c["robot"], c["signal"]) for c in cm3["nodes"]["stopped"]] == [(2, "SIGKILL")]
    assert [(r["id"], r["starts"], r["steps"]) for r in cm3["robots"]] == \
        [(r["id"], r["starts"], r["steps"]) for r in host["robots"]]
    assert (res["host"].out / "mavlink.tlog").read_bytes() == \
        (res["cortex-m3"].out / "mavlink.tlog").read_bytes()
    # the storage saved at the kill: the newest signing timestamp, no key
    nv = (res["cortex-m3"].out / "nodes" / "robot2.nv").read_bytes()
    assert len(nv) == 1024 and struct.unpack_from("<I", nv)[0] == 0x4E474953  # "SIGN"
    assert nv[qemu_node.KEY_OFF:] == bytes(1024 - qemu_node.KEY_OFF)


def test_hung_cortex_m3_node_killed_and_reported(tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(lockstep_mod, "ACK_TIMEOUT_S", 2.0)
    sc = replace(scen.load_coverage("swarmbot-sim16"), n_robots=3)
    res = _run("cortex-m3", tmp_path / "hung", 3, sc,
               faults=(scen.Fault(2, "signal", 0.5, "SIGSTOP"),))
    crashes = res.summary["nodes"]["crashes"]
    assert [(c["robot"], c["signal"]) for c in crashes] == [(2, "SIGKILL")]
    assert "not answered" in crashes[0]["output"]
    steps = [r["steps"] for r in res.summary["robots"]]
    assert steps[0] == steps[2] == 3 and steps[1] < 3


def test_cortex_m3_from_the_command_line(tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    _cm3_image()
    toml = (REPO / "hil" / "scenarios" / "swarmbot-sim16.toml").read_text()
    small = tmp_path / "sim4.toml"
    small.write_text(toml.replace('name = "swarmbot-sim16"', 'name = "sim4"')
                     .replace("count = 16", "count = 4"))
    out = tmp_path / "cli"
    assert hil_main(["--scenario", str(small), "--steps", "2", "--target", "cortex-m3",
                     "--out", str(out), "--udp", "", "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "target cortex-m3" in text and "instructions / step" in text
    s = json.loads((out / "summary.json").read_text())
    assert s["target"] == "cortex-m3" and s["nodes"]["binary"] == str(CM3_IMAGES["swarmbot"])
    assert s["reference_check"]["passed"] and len(s["robots"]) == 4
    check_shadow_counts(s, 4 * 2)


def test_make_hil_passes_the_target() -> None:
    def commands(*args: str) -> list[str]:
        proc = run(["make", "-n", "-C", str(REPO), "hil", "STEPS=2", *args])
        assert proc.returncode == 0, describe(proc)
        lines = [x for x in proc.stdout.splitlines() if "-m hil.hil_" in x]
        assert len(lines) == 4  # echo and run, SwarmBot and quad-rotor
        return lines

    assert not any("--target" in x for x in commands())
    assert all("--target cortex-m3" in x for x in commands("TARGET=cortex-m3"))
    assert all("--target arm7tdmi" in x for x in commands("TARGET=arm7tdmi"))
    proc = run(["make", "-C", str(REPO), "hil", "TARGET=avr"])
    assert proc.returncode == 2
    assert "TARGET=avr: expected one of host cortex-m3 arm7tdmi" in proc.stderr


def test_what_the_target_cannot_run_is_an_error(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str],
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    """No image, no QEMU, host-only node options: an error naming the
    scenario and what is missing, and no node started on the host."""
    _cm3_image()
    args = ["--scenario", "swarmbot-sim16", "--steps", "1", "--target", "cortex-m3",
            "--udp", "", "--no-progress"]
    assert hil_main([*args, "--out", str(tmp_path / "a"),
                     "--binary", str(tmp_path / "no.elf")]) == 2
    err = capsys.readouterr().err
    assert "swarmbot-sim16 on target cortex-m3" in err and "no cortex-m3 node image" in err
    assert not (tmp_path / "a" / "mavlink.tlog").exists()

    monkeypatch.setattr(qemu_node.shutil, "which", lambda name: None)
    assert hil_main([*args, "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert "swarmbot-sim16 on target cortex-m3" in err and "qemu-system-arm not found" in err
    monkeypatch.undo()

    with pytest.raises(TargetError, match="no command-line options"):
        Supervisor(tmp_path / "c", binary=CM3_IMAGES["swarmbot"], target="cortex-m3",
                   extra_args={1: ["--insecure"]})
    with pytest.raises(TargetError, match="no target 'avr'"):
        Supervisor(tmp_path / "d", binary=CM3_IMAGES["swarmbot"], target="avr")


def test_nvram_image_carries_boot_record_key_and_storage() -> None:
    stored = bytes(range(256)) * 4  # a storage file (records below 0x300)
    key = bytes(range(32))
    img = qemu_node.nvram_image(stored, 7, lockstep=True, armed=False, insecure=True, key=key)
    assert len(img) == qemu_node.NVRAM_SIZE and img[:qemu_node.KEY_OFF] == stored[:0x300]
    boot = slice(qemu_node.BOOT_OFF, qemu_node.BOOT_OFF + 12)
    assert img[boot] == cm3_node_tests.nvram_image(7, lockstep=True, armed=False,
                                                   insecure=True)[boot]
    magic, length = struct.unpack_from("<IH", img, qemu_node.KEY_OFF)
    assert (magic, length) == (qemu_node.KEY_MAGIC, 32)
    assert img[qemu_node.KEY_OFF + 8:qemu_node.KEY_OFF + 40] == key
    assert qemu_node.storage_of(img) == stored[:0x300] + bytes(0x100)
    assert qemu_node.terminated_by("qemu-system-arm: terminating on signal 15 from pid 9") == 15
    assert qemu_node.terminated_by("anything else") is None
    with pytest.raises(ValueError, match=r"1\.\.250"):
        qemu_node.nvram_image(b"", 251, lockstep=True, armed=True, insecure=False, key=None)


def test_counter_reading_pieces() -> None:
    """The HAL's tick count found in the image's symbol table (as binutils'
    nm has it), and a count less its idle wake-ups."""
    image = _cm3_image()
    nm = run([require_tool("arm-none-eabi-nm"), str(image)])
    want = next(int(x.split()[0], 16) for x in nm.stdout.splitlines()
                if x.split()[-1] == qemu_node.TICKS_SYMBOL)
    assert qemu_node.elf_symbol(image, qemu_node.TICKS_SYMBOL) == want
    with pytest.raises(KeyError, match="no symbol"):
        qemu_node.elf_symbol(image, "no_such_symbol")
    assert qemu_node.step_count((1_000, 7), (251_000, 17), 290.0) == 250_000 - 2_900


@pytest.mark.parametrize("name", ["quad3-failures", "quad3-rect"])
def test_quad3_on_cortex_m3_as_on_the_host(tmp_path: Path, name: str) -> None:
    """The quad-rotor node's image: quad3-failures (and quad3-rect, the
    rectangle with yaw) with its two removals brought forward (3 s stages),
    the same run as on the host."""
    from hil.hil_quad import QUAD_BINARY, QuadHilRun
    from tests.hil.test_hil_quad import short_quad3

    assert make("quad-host", "quad-cm3").returncode == 0
    require_tool(qemu_node.QEMU)
    sc = short_quad3(tmp_path, stage_s=3, name=name)
    res = {t: QuadHilRun(sc, tmp_path / t, sc.seed, sc.steps, progress=False, udp=None,
                         binary=QUAD_BINARY if t == "host" else CM3_IMAGES["quad"],
                         target=t).run() for t in ("host", "cortex-m3")}
    host, cm3 = res["host"], res["cortex-m3"]
    assert cm3.exit_code == host.exit_code == 0
    assert cm3.summary["removals"] == host.summary["removals"]
    assert len(host.summary["removals"]) == 2
    a, b = tlog_messages(host.out / "mavlink.tlog"), tlog_messages(cm3.out / "mavlink.tlog")
    assert sum(1 for x in a if x[2] == "COVCTL_CAM_STEP") > 0
    assert a == b
    assert [r["final_pose"] for r in host.summary["robots"]] == \
        [r["final_pose"] for r in cm3.summary["robots"]]
    ins = cm3.summary["nodes"]["instructions_per_step"]
    assert ins["period_ms"] == 1000 and ins["min"] > 10_000
    assert ins["board_hz"] == 60_000_000 and ins["overruns"] == []  # the ARM module
    st = cm3.summary["nodes"]["stack"]
    assert [p["robot"] for p in st["per_node"]] == [1, 2, 3]
    assert all(256 < p["high_water_bytes"] < st["region_bytes"] for p in st["per_node"])
    assert host.summary["nodes"]["instructions_per_step"] is None


@pytest.mark.slow
def test_sim16_full_run_on_cortex_m3_as_on_the_host(tmp_path: Path) -> None:
    """swarmbot-sim16 as the scenario has it (16 robots, 500 steps) on the
    boards' images: every step shadow-checked, and the run the host gives
    (48 min on a 2-core machine, nearly all of it the cortex-m3 run)."""
    res = {t: _run(t, tmp_path / t, scen.load_coverage("swarmbot-sim16").steps)
           for t in ("host", "cortex-m3")}
    s = res["cortex-m3"].summary
    assert res["cortex-m3"].exit_code == 0, json.dumps(s["reference_check"], indent=1)
    assert all(r["steps"] == 500 and r["alive"] for r in s["robots"])
    assert s["nodes"]["instructions_per_step"]["per_node"][0]["steps"] == 500
    assert (res["host"].out / "mavlink.tlog").read_bytes() == \
        (res["cortex-m3"].out / "mavlink.tlog").read_bytes()
    assert [r["final_pose"] for r in s["robots"]] == \
        [r["final_pose"] for r in res["host"].summary["robots"]]
