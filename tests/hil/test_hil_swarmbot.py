"""The SwarmBot HIL end to end: node processes over real ptys and the CAN
emulator in lockstep with the emulated world, every step shadow-checked;
kill/revive and crashes reported; deterministic; the run record readable by
pymavlink's mavlogdump and python-can."""

from __future__ import annotations

import json
import socket
import struct
import subprocess
import sys
import threading
from dataclasses import replace
from pathlib import Path
from typing import Any

import can
import numpy as np
import pymavlink
import pytest
from shapely.geometry import Point, Polygon

from hil import scenario as scen
from hil import swarmbot_frames as frames
from hil.hil_run import HilResult, HilRun
from hil.link_can import EmulatedCanBus, frame_bits
from hil.protocol import can_db, can_stream
from hil.run_record import validate
from tests.node.harness import build_node

MAVLOGDUMP = Path(pymavlink.__file__).parent / "tools" / "mavlogdump.py"
RUN_WITH_DIALECT = (
    "import sys, runpy; from hil.protocol import mavlink_dialect as d; d.load(); "
    "sys.argv = ['mavlogdump.py'] + sys.argv[1:]; "
    f"runpy.run_path({str(MAVLOGDUMP)!r}, run_name='__main__')"
)
REPO = Path(__file__).resolve().parents[2]
STEPS = 24


def _scenario(n: int | None = None, **hil: Any) -> scen.CoverageScenario:
    sc = scen.load("swarmbot-sim16")
    if hil:
        sc = replace(sc, hil=replace(sc.hil, **hil))
    return sc if n is None else replace(sc, n_robots=n)


def _run(sc: scen.CoverageScenario, out: Path, steps: int, **kw: Any) -> HilResult:
    binary = build_node("node-host")
    return HilRun(sc, out, seed=1, steps=steps, binary=binary, progress=False,
                  metric_stride=4, **kw).run()


class _UdpSink:
    """A ground station's end of udpout: records the system ids it hears."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.port = int(self.sock.getsockname()[1])
        self.sysids: set[int] = set()
        self.count = 0
        self.stop = False
        self.thread = threading.Thread(target=self._loop, daemon=True)
        self.thread.start()

    def _loop(self) -> None:
        while not self.stop:
            try:
                data = self.sock.recv(4096)
            except TimeoutError:
                continue
            if len(data) >= 6 and data[0] == 0xFD:
                self.sysids.add(data[5])
                self.count += 1

    def close(self) -> None:
        self.stop = True
        self.thread.join()
        self.sock.close()


@pytest.fixture(scope="module")
def sim16(tmp_path_factory: pytest.TempPathFactory) -> tuple[HilResult, _UdpSink]:
    sink = _UdpSink()
    try:
        res = _run(_scenario(), tmp_path_factory.mktemp("hil") / "sim16", STEPS,
                   udp=("127.0.0.1", sink.port))
    finally:
        sink.close()
    return res, sink


def test_sim16_every_node_step_shadow_checked(sim16: tuple[HilResult, _UdpSink]) -> None:
    res, _ = sim16
    s = res.summary
    rc = s["reference_check"]
    assert res.exit_code == 0, json.dumps(rc, indent=1)
    assert rc["passed"] and rc["failures"] == 0 and rc["incomplete_telemetry_steps"] == 0
    assert s["node_params_match_scenario"] is True
    assert all(r["steps"] == STEPS and r["alive"] for r in s["robots"]), s["robots"]
    assert rc["steps_compared"] + rc["ambiguous_voronoi_steps"] == 16 * STEPS
    assert rc["nodes_compared"] == 16
    assert rc["max_centroid_dev_m"]["value"] < 1e-3
    assert rc["max_a_hat_rel"]["value"] < 1e-3
    assert rc["max_area_rel"]["value"] < 1e-3
    assert not s["nodes"]["crashes"]


def test_sim16_summary_follows_the_run_record(sim16: tuple[HilResult, _UdpSink]) -> None:
    res, _ = sim16
    data = json.loads((res.out / "summary.json").read_text())
    validate(data)
    assert data["algorithm"] == "coverage" and data["scenario"] == "swarmbot-sim16"
    assert data["sim_time_s"] == pytest.approx(STEPS * 0.5)
    assert len(data["robots"]) == 16 and all(len(r["final_a_hat"]) == 9 for r in data["robots"])
    env = Polygon(data["environment"]["polygons"][0])
    assert all(env.covers(Point(r["final_pose"])) for r in data["robots"])
    links = data["links"]
    assert links["camera"]["poses_sent"] > 0 and links["camera"]["poses_dropped"] > 0
    assert links["can"]["to_node"] > 0 and links["can"]["from_node"] > 0
    assert links["can"]["bad_from_node"] == 0
    assert links["radio"]["sent"] > 0 and links["radio"]["bad"] == 0
    for name in ("summary.json", "timeseries.csv", "timeseries.npz", "shadow.csv",
                 "mavlink.tlog", "can.asc", "trajectories.png", "centroid_distance.png",
                 "parameter_error.png", "disagreement.png"):
        assert (res.out / name).stat().st_size > 0, name


def test_sim16_robots_move_toward_their_centroids(sim16: tuple[HilResult, _UdpSink]) -> None:
    m = sim16[0].summary["metrics"]
    assert m["true_centroid_dist_final_m"] < 0.6 * m["true_centroid_dist_initial_m"]
    assert m["est_centroid_dist_final_m"] < 0.6 * m["est_centroid_dist_initial_m"]
    assert m["param_error_final"] < m["param_error_initial"]


def test_sim16_udp_endpoint_carries_every_robot(sim16: tuple[HilResult, _UdpSink]) -> None:
    res, sink = sim16
    assert sink.sysids >= set(range(1, 17)), sorted(sink.sysids)
    assert res.summary["links"]["udp"]["errors"] == 0


def test_sim16_tlog_readable_by_mavlogdump(sim16: tuple[HilResult, _UdpSink]) -> None:
    res, _ = sim16
    env = {"MAVLINK20": "1", "PYTHONPATH": str(REPO)}
    out = subprocess.run([sys.executable, "-c", RUN_WITH_DIALECT, "--dialect", "covctl",
                          "--types", "COVCTL_STEP,ATT_POS_MOCAP",
                          str(res.out / "mavlink.tlog")],
                         capture_output=True, text=True, timeout=120, env=env, check=False)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert not any("BAD_DATA" in ln for ln in lines)
    assert sum(": COVCTL_STEP " in ln for ln in lines) == 16 * STEPS
    poses = res.summary["links"]["radio"]["messages_sent_by_type"]["ATT_POS_MOCAP"]
    assert sum(": ATT_POS_MOCAP " in ln for ln in lines) == poses


def test_sim16_can_log_readable_by_python_can(sim16: tuple[HilResult, _UdpSink]) -> None:
    res, _ = sim16
    msgs = list(can.LogReader(str(res.out / "can.asc")))
    c = res.summary["links"]["can"]
    assert len(msgs) == c["to_node"] + c["from_node"]
    ids = {m.arbitration_id for m in msgs}
    assert {0x100, 0x101, 0x200, 0x210, 0x220, 0x300} <= ids
    assert {m.channel for m in msgs} == set(range(1, 17))


def test_kill_and_revive_reported_and_the_rest_continue(tmp_path: Path) -> None:
    faults = (scen.Fault(3, "kill", 2.0), scen.Fault(3, "revive", 4.0))
    res = _run(_scenario(), tmp_path / "kr", 12, faults=faults)
    s = res.summary
    assert res.exit_code == 0
    assert [(e["robot"], e["event"]) for e in s["nodes"]["events"]] == [(3, "kill"),
                                                                        (3, "revive")]
    assert [(x["robot"], x["signal"]) for x in s["nodes"]["stopped"]] == [(3, "SIGKILL")]
    assert not s["nodes"]["crashes"]
    r3 = s["robots"][2]
    assert r3["starts"] == 2 and r3["alive"] and 0 < r3["steps"] < 12
    assert all(r["steps"] == 12 for r in s["robots"] if r["id"] != 3)
    rc = s["reference_check"]
    assert rc["passed"] and rc["restarts_seen"] == 1


def test_crashed_nodes_reported_with_their_output(tmp_path: Path) -> None:
    faults = (scen.Fault(4, "signal", 1.0, "SIGSEGV"),)
    res = _run(_scenario(6), tmp_path / "crash", 6, faults=faults,
               extra_args={2: ["--no-such-option"]})
    s = res.summary
    assert res.exit_code == 1
    crashes = {c["robot"]: c for c in s["nodes"]["crashes"]}
    assert set(crashes) == {2, 4}
    assert crashes[2]["returncode"] == 2 and "usage" in crashes[2]["output"]
    assert crashes[4]["signal"] == "SIGSEGV" and crashes[4]["t_s"] == pytest.approx(1.0)
    alive = [r for r in s["robots"] if r["id"] not in (2, 4)]
    assert all(r["alive"] and r["steps"] == 6 for r in alive)
    assert s["reference_check"]["passed"]


def test_hung_node_killed_and_reported(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import hil.hil_run

    monkeypatch.setattr(hil.hil_run, "ACK_TIMEOUT_S", 1.0)
    faults = (scen.Fault(2, "signal", 1.0, "SIGSTOP"),)
    res = _run(_scenario(3), tmp_path / "hung", 4, faults=faults, udp=None)
    crashes = res.summary["nodes"]["crashes"]
    assert res.exit_code == 1 and [c["robot"] for c in crashes] == [2]
    assert crashes[0]["signal"] == "SIGKILL" and "not answered" in crashes[0]["output"]
    assert all(r["steps"] == 4 for r in res.summary["robots"] if r["id"] != 2)


def test_link_faults_counted_and_the_shadow_check_holds(tmp_path: Path) -> None:
    sc = _scenario(5, radio_bit_error=0.05, radio_loss=0.05, can_loss=0.02, ir_loss=0.05)
    res = _run(sc, tmp_path / "faults", 6, udp=None)
    s = res.summary
    assert res.exit_code == 0 and s["reference_check"]["passed"]
    radio, c = s["links"]["radio"], s["links"]["can"]
    assert radio["corrupted"] > 0 and radio["dropped"] > 0
    assert c["dropped"] > 0 and s["links"]["ir"]["lost"] > 0
    # the nodes saw the corrupted frames and said so
    rep = s["links"]["node_reported"]
    assert len(rep) == 5 and sum(r["radio_bad_crc"] for r in rep) > 0
    assert all(r["steps"] >= 5 for r in s["robots"])


def test_same_seed_same_run(tmp_path: Path) -> None:
    a = _run(_scenario(4), tmp_path / "a", 4, udp=None)
    b = _run(_scenario(4), tmp_path / "b", 4, udp=None)

    def strip(s: dict[str, Any]) -> dict[str, Any]:
        s = json.loads(json.dumps(s))
        for k in ("wall_time_s", "real_time_factor"):
            s["metrics"].pop(k)
        s["nodes"].pop("binary")
        return s

    assert strip(a.summary) == strip(b.summary)
    assert (a.out / "mavlink.tlog").read_bytes() == (b.out / "mavlink.tlog").read_bytes()
    za, zb = np.load(a.out / "timeseries.npz"), np.load(b.out / "timeseries.npz")
    assert all(np.array_equal(za[k], zb[k]) for k in za.files)
    ca = [(m.timestamp, m.channel, m.arbitration_id, bytes(m.data))
          for m in can.LogReader(str(a.out / "can.asc"))]
    cb = [(m.timestamp, m.channel, m.arbitration_id, bytes(m.data))
          for m in can.LogReader(str(b.out / "can.asc"))]
    assert ca == cb


def test_scenario_the_nodes_do_not_run_stops_at_the_first_tick(tmp_path: Path) -> None:
    from hil.hil_run import HilSetupError

    sc = replace(scen.load("sim20-basic"), n_robots=2)
    with pytest.raises(HilSetupError, match="sim20-basic"):
        _run(sc, tmp_path / "s20", 2, udp=None)


# ---------------------------------------------------------------- units

def test_frame_layouts_match_the_databases() -> None:
    db = can_db.swarmbot()
    rb = db.decode_message(0x200, frames.ir_range_bearing(7, 1.234, -2.5, 300), scaling=False)
    assert isinstance(rb, dict)
    assert (rb["sender"], rb["range"], rb["seq"], rb["quality"]) == (7, 1234, 44, 200)
    assert rb["bearing"] == round(-2.5 / frames.BEARING_LSB)
    ph = db.decode_message(0x300, frames.light_phi(12.5, 3))
    assert isinstance(ph, dict)
    assert ph["phi"] == pytest.approx(12.5) and ph["status"] == 0
    od = db.decode_message(0x101, frames.motor_odom(0.123, -0.2, 9))
    assert isinstance(od, dict)
    assert od["left_speed"] == pytest.approx(0.123) and od["right_speed"] == pytest.approx(-0.2)
    cmd = db.get_message_by_name("MOTOR_CMD").encode(
        {"left_speed": 0.15, "right_speed": -0.05, "seq": 4, "enable": 1})
    assert frames.motor_cmd(cmd) == (pytest.approx(0.15), pytest.approx(-0.05), 4, True)


def test_can_emulator_arbitrates_by_identifier_at_its_bit_rate() -> None:
    bits = frame_bits(0x300, bytes(6))
    bus = EmulatedCanBus(1, bitrate=100_000)
    node = socket.socket(fileno=bus.node_fd)
    try:
        for ident in (0x300, 0x100, 0x220, 0x200):
            bus.send(can.Message(arbitration_id=ident, data=bytes(6), is_extended_id=False))
        # a tick long enough for two frames only
        bus.tick(0.0, 2.5 * bits / 100_000)
        dec = can_stream.Decoder()
        got = [f.arbitration_id for f in dec.feed(node.recv(4096))]
        assert got == [0x100, 0x200]
        assert bus.counters.delayed == 2
        bus.tick(0.01, 1.0)
        assert [f.arbitration_id for f in dec.feed(node.recv(4096))] == [0x220, 0x300]
        # and the node's frames reach the harness through python-can
        node.sendall(can_stream.encode(0x100, bytes([1, 0, 2, 0, 3, 1])))
        bus.tick(0.02, 1.0)
        msg = bus.recv(0.0)
        assert msg is not None and msg.arbitration_id == 0x100 and msg.channel == 1
        assert bus.load(1.0) > 0.0
    finally:
        node.detach()
        bus.shutdown()


def test_emulator_stream_frames_are_can_stream_frames() -> None:
    from hil.link_can import _stream_frame

    rng = np.random.default_rng(5)
    for k in range(300):
        data = bytes(rng.integers(0, 256, k % 9, dtype=np.uint8))
        ident = int(rng.integers(0, 0x800))
        assert _stream_frame(ident, data, False) == can_stream.encode(ident, data)


def _stuff_sequential(bits: str) -> int:
    stuffed = 0
    last, run = bits[0], 1
    for ch in bits[1:]:
        run = run + 1 if ch == last else 1
        last = ch
        if run == 5:
            stuffed += 1
            last, run = ("1" if last == "0" else "0"), 1
    return stuffed


def test_crc15_and_stuffing_match_bitwise_definitions() -> None:
    from hil.link_can import _crc15, _crc15_bitwise, stuff_bits

    rng = np.random.default_rng(11)
    for n in range(1, 130):
        for p1 in (0.5, 0.9, 0.1):
            bits = "".join("1" if x else "0" for x in rng.random(n) < p1)
            assert _crc15(bits) == _crc15_bitwise(bits), bits
            assert stuff_bits(bits) == _stuff_sequential(bits), bits


def test_frame_bits_counts_stuffing() -> None:
    # 47 bits of frame overhead + 3 interframe + data, plus stuff bits
    assert frame_bits(0x7FF, b"") >= 50
    assert frame_bits(0x000, bytes(8)) > frame_bits(0x555, bytes([0x55] * 8))


def test_hil_table_validated(tmp_path: Path) -> None:
    base = (scen.SCENARIO_DIR / "swarmbot-sim16.toml").read_text()
    cases = [
        ("camera_dropout = 0.02", "camera_dropout = 1.5", "hil.camera_dropout", "<= 1"),
        ("faults = []", 'faults = [{robot = 3, action = "explode", at_s = 1.0}]',
         "hil.faults[0].action", "kill"),
        ("faults = []", 'faults = [{robot = 30, action = "kill", at_s = 1.0}]',
         "hil.faults[0].robot", "<= 16"),
        ("faults = []", 'faults = [{robot = 3, action = "signal", at_s = 1.0, signal = "X"}]',
         "hil.faults[0].signal", "SIGSEGV"),
        ("wheel_max = 0.2", "wheel_speed = 0.2", "hil.wheel_speed", "unknown key"),
    ]
    for old, new, field, expected in cases:
        path = tmp_path / "bad.toml"
        path.write_text(base.replace(old, new))
        with pytest.raises(scen.ScenarioError) as e:
            scen.load(path)
        msg = str(e.value)
        assert str(path) in msg and f"'{field}'" in msg and expected in msg, msg
    ok = tmp_path / "ok.toml"
    ok.write_text(base.replace("faults = []", 'faults = [{robot = 2, action = "revive", '
                               'at_s = 3.0}, {robot = 2, action = "kill", at_s = 1.0}]'))
    sc = scen.load(ok)
    assert [(f.action, f.at_s) for f in sc.hil.faults] == [("kill", 1.0), ("revive", 3.0)]
    assert scen.load("sim20-basic").hil == scen.HilConfig()  # no [hil]: the defaults


def test_tlog_records_are_timestamped_in_simulated_time(
        sim16: tuple[HilResult, _UdpSink]) -> None:
    raw = (sim16[0].out / "mavlink.tlog").read_bytes()
    (t0,) = struct.unpack(">Q", raw[:8])
    assert t0 == 1_800_000_000 * 1_000_000


@pytest.mark.slow
def test_sim16_long_run(tmp_path: Path) -> None:
    """200 control steps: every step still within the shadow tolerances, the
    robots near their true centroids (within about the 5 cm dead zone)."""
    res = _run(_scenario(), tmp_path / "long", 200)
    assert res.exit_code == 0 and res.summary["reference_check"]["steps_compared"] >= 3000
    m = res.summary["metrics"]
    assert m["true_centroid_dist_final_m"] < 0.4 * m["true_centroid_dist_initial_m"]
    assert m["est_centroid_dist_final_m"] < 0.05
    assert m["param_error_final"] < 0.5 * m["param_error_initial"]
