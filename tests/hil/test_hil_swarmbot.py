"""The SwarmBot HIL end to end: node processes over real ptys and the CAN
emulator in lockstep with the emulated world, every step shadow-checked;
kill/revive and crashes reported; deterministic; the run record readable by
pymavlink's mavlogdump and python-can."""

from __future__ import annotations

import json
import re
import socket
import struct
import threading
from dataclasses import replace
from pathlib import Path
from typing import Any

import can
import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from covwire import can_db, can_stream
from hil.analysis.run_record import validate
from hil.boards import swarmbot_frames as frames
from hil.hil_run import HilResult, HilRun, HilSetupError
from hil.hil_run import main as hil_main
from hil.links.link_can import EmulatedCanBus, frame_bits
from hil.problem.coverage_params import DataWeight, Law
from hil.scenarios import node_params
from hil.scenarios import scenario as scen
from tests.node.harness import build_node
from tests.support.coverage_tolerances import AHAT_REL, AREA_REL, CENTROID_TOL_M
from tests.support.mavlogdump import check_installed, mavlogdump
from tests.support.tally import check_shadow_counts

REPO = Path(__file__).resolve().parents[2]
STEPS = 24


def _scenario(n: int | None = None, **hil: Any) -> scen.CoverageScenario:
    sc = scen.load_coverage("swarmbot-sim16")
    if hil:
        sc = replace(sc, hil=replace(sc.hil, **hil))
    return sc if n is None else replace(sc, n_robots=n)


def _run(sc: scen.CoverageScenario, out: Path, steps: int, seed: int = 1,
         extra_hil: dict[str, Any] | None = None, metric_stride: int = 4,
         **kw: Any) -> HilResult:
    binary = build_node("node-host")
    if extra_hil:
        sc = replace(sc, hil=replace(sc.hil, **extra_hil))
    return HilRun(sc, out, seed=seed, steps=steps, binary=binary, progress=False,
                  metric_stride=metric_stride, **kw).run()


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
    check_shadow_counts(s, 16 * STEPS)
    assert rc["nodes_compared"] == 16
    # the equivalence tests' tolerances (~10x the worst measured), tighter than
    # the run's own pass/fail (hil/shadow/shadow.py: 1 mm, 0.1 %, 0.1 %)
    assert rc["max_centroid_dev_m"]["value"] <= CENTROID_TOL_M
    assert rc["max_a_hat_rel"]["value"] <= AHAT_REL
    assert rc["max_area_rel"]["value"] <= AREA_REL
    assert not s["nodes"]["crashes"]
    cf = s["configuration"]
    assert cf["rounds_max"] == 1 and cf["resent"] == 0 and cf["ticks"] == 0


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
                 "parameter_error.png", "disagreement.png", "cost.png"):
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
    check_installed()
    out = mavlogdump("--dialect", "covctl", "--types", "COVCTL_STEP,ATT_POS_MOCAP",
                     str(res.out / "mavlink.tlog"))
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
    check_shadow_counts(s, 15 * 12 + 1)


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
    check_shadow_counts(s, 4 * 6)


def test_hung_node_killed_and_reported(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import hil.lockstep.lockstep

    monkeypatch.setattr(hil.lockstep.lockstep, "ACK_TIMEOUT_S", 1.0)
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
    check_shadow_counts(s, 5 * 5)


def test_same_seed_same_run(tmp_path: Path) -> None:
    a = _run(_scenario(4), tmp_path / "a", 4, udp=None)
    b = _run(_scenario(4), tmp_path / "b", 4, udp=None)

    def strip(s: dict[str, Any]) -> dict[str, Any]:
        s = json.loads(json.dumps(s))
        for k in ("wall_time_s", "real_time_factor"):
            s["metrics"].pop(k)
        s["configuration"].pop("wall_s")
        for c in s["configuration"]["log"]:
            c.pop("wall_s")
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


def _sim20(n: int | None = None) -> scen.CoverageScenario:
    sc = scen.load_coverage("sim20-basic")
    return sc if n is None else replace(sc, n_robots=n)


def test_nodes_configured_from_the_scenario_before_the_first_step(tmp_path: Path) -> None:
    """sim20-basic differs from the firmware's defaults (Sec. 5.3.1) in every
    coverage parameter and the node period: the nodes run it from step 1,
    or the shadow check (with the scenario's parameters) would fail."""
    res = _run(_sim20(3), tmp_path / "cfg", 6, udp=None)
    s = res.summary
    assert res.exit_code == 0 and s["node_params_match_scenario"] is True
    assert s["reference_check"]["passed"]
    check_shadow_counts(s, 3 * 6)
    cf = s["configuration"]
    assert cf["resent"] == 0 and cf["rounds_max"] == 1 and cf["simulated_s"] == 0.0
    # one PARAM_SET per parameter and robot, plus the closing one
    assert cf["param_sets"] == 3 * (len(node_params.wanted(_sim20().params, _sim20().hil)) + 1)
    assert s["links"]["radio"]["messages_received_by_type"]["PARAM_VALUE"] == cf["param_sets"]
    assert s["sim_time_s"] == pytest.approx(6 * 0.1)  # NODE_PERIOD_MS = 100 in force
    # every robot's first step already ran the scenario's basis (sigma 0.18)
    assert s["basis"]["sigma"][0] == pytest.approx(0.18, abs=1e-4)


def test_lost_parameter_sets_are_sent_again(tmp_path: Path) -> None:
    res = _run(_sim20(3), tmp_path / "lossy", 3, udp=None, extra_hil={"radio_loss": 0.3})
    cf = res.summary["configuration"]
    assert res.exit_code == 0 and res.summary["node_params_match_scenario"] is True
    assert cf["resent"] > 0 and cf["rounds_max"] > 1
    assert res.summary["links"]["radio"]["dropped_by_type"]["PARAM_SET"] == cf["resent"]
    assert res.summary["reference_check"]["passed"]
    check_shadow_counts(res.summary, 3 * 3)


def test_never_confirmed_parameter_stops_the_run(tmp_path: Path) -> None:
    sc = _sim20(2)
    first, wanted = next(iter(node_params.wanted(sc.params.quantised(), sc.hil).items()))
    with pytest.raises(HilSetupError, match=rf"robot 1: parameter {first} \(wanted "
                       rf"{re.escape(f'{wanted:g}')}\) not confirmed after 10 PARAM_SET "
                       r"rounds .* echoed value: none"):
        _run(sc, tmp_path / "deaf", 2, udp=None, extra_hil={"radio_loss": 1.0})


def test_refused_parameter_stops_the_run(tmp_path: Path,
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    real = node_params.wanted

    def bad(p: Any, cfg: Any) -> dict[str, float]:
        return {**real(p, cfg), "COV_FORGET": 25.0}  # the node takes 1..20

    monkeypatch.setattr(node_params, "wanted", bad)
    with pytest.raises(HilSetupError,
                       match="robot 1 refused parameter COV_FORGET: wanted 25, echoed 12"):
        _run(_sim20(2), tmp_path / "refused", 2, udp=None)


def test_revived_node_configured_again_before_it_rejoins(tmp_path: Path) -> None:
    faults = (scen.Fault(2, "kill", 0.5), scen.Fault(2, "revive", 1.0))
    res = _run(_sim20(4), tmp_path / "revive20", 16, udp=None, faults=faults)
    s = res.summary
    assert res.exit_code == 0, json.dumps(s["reference_check"], indent=1)
    log = s["configuration"]["log"]
    assert [(c["why"], c["robots"]) for c in log] == [("start", [1, 2, 3, 4]),
                                                      ("revive", [2])]
    assert log[1]["t_s"] == pytest.approx(1.0)
    r2 = s["robots"][1]
    assert r2["starts"] == 2 and 0 < r2["steps"] < 17
    # the revived node's steps are checked against the sim20 parameters
    rc = s["reference_check"]
    assert rc["passed"] and rc["restarts_seen"] == 1
    check_shadow_counts(s, 3 * 16 + 5)
    shadow = np.genfromtxt(res.out / "shadow.csv", delimiter=",", names=True)
    assert ((shadow["robot"] == 2) & (shadow["t_s"] > 1.0)).sum() >= 5


# ---------------------------------------------------------------- Sec. 4.8

SIM20_STEPS = 30


@pytest.fixture(scope="module")
def sim20_pair(tmp_path_factory: pytest.TempPathFactory) -> dict[str, HilResult]:
    base = tmp_path_factory.mktemp("sim20")
    return {name: _run(scen.load_coverage(name), base / name, SIM20_STEPS, udp=None, seed=4)
            for name in ("sim20-consensus", "sim20-basic")}


def test_sim20_consensus_beats_basic_in_the_hil(sim20_pair: dict[str, HilResult]) -> None:
    """Sec. 4.8: on the same seed, the consensus learning law ends nearer the
    true centroids and with a lower parameter error than the basic one."""
    c = sim20_pair["sim20-consensus"].summary["metrics"]
    b = sim20_pair["sim20-basic"].summary["metrics"]
    assert c["true_centroid_dist_initial_m"] == b["true_centroid_dist_initial_m"]  # same start
    assert c["true_centroid_dist_final_m"] < b["true_centroid_dist_final_m"]
    assert c["param_error_final"] < b["param_error_final"]
    for m in (c, b):
        assert m["param_error_final"] < m["param_error_initial"]
        assert m["true_centroid_dist_final_m"] < 0.7 * m["true_centroid_dist_initial_m"]
        assert m["cost_final"] < m["cost_initial"]


def test_sim20_every_step_shadow_checked(sim20_pair: dict[str, HilResult]) -> None:
    for name, res in sim20_pair.items():
        s = res.summary
        rc = s["reference_check"]
        assert res.exit_code == 0 and rc["passed"], (name, rc)
        assert s["node_params_match_scenario"] is True
        assert rc["nodes_compared"] == 20 and rc["incomplete_telemetry_steps"] == 0
        check_shadow_counts(s, 20 * SIM20_STEPS)
        assert rc["max_centroid_dev_m"]["value"] <= CENTROID_TOL_M


def test_sim20_same_seed_same_run(tmp_path: Path) -> None:
    """20 nodes on saturated buses: the run does not depend on how the node
    processes were scheduled (CAN of a tick is read before its SYSTEM_TIME;
    without that, runs of one seed differed from t = 0.3 s on)."""
    a, b = (_run(scen.load_coverage("sim20-consensus"), tmp_path / k, 12, udp=None, seed=4)
            for k in ("a", "b"))
    assert (a.out / "mavlink.tlog").read_bytes() == (b.out / "mavlink.tlog").read_bytes()
    za, zb = np.load(a.out / "timeseries.npz"), np.load(b.out / "timeseries.npz")
    assert all(np.array_equal(za[k], zb[k]) for k in za.files)


# ---------------------------------------------------------------- Sec. 5.3.2

LIGHT_STEPS = 30


@pytest.fixture(scope="module")
def light16(tmp_path_factory: pytest.TempPathFactory) -> HilResult:
    return _run(scen.load_coverage("swarmbot-light16"), tmp_path_factory.mktemp("light") / "l16",
                LIGHT_STEPS, udp=None)


def _light_phi(s: dict[str, Any], q: Any) -> Any:
    q = np.atleast_2d(q)
    return sum(lt["intensity"] / ((q[:, 0] - lt["x"]) ** 2 + (q[:, 1] - lt["y"]) ** 2
                                  + lt["height"] ** 2) for lt in s["sensory"]["lights"])


def test_light16_robots_gather_where_the_light_is(light16: HilResult) -> None:
    """Sec. 5.3.2: the robots collect where the light is bright, the distance
    to the estimated centroid falls, and they learn a large weight on the
    Gaussians near the lamps (Fig. 5-5b)."""
    s = light16.summary
    z = np.load(light16.out / "timeseries.npz")
    poses = z["tick_poses"]
    phi0 = _light_phi(s, poses[0, :, :2]).mean()
    phi1 = _light_phi(s, poses[-1, :, :2]).mean()
    assert phi1 > 1.1 * phi0, (phi0, phi1)
    m = s["metrics"]
    assert m["est_centroid_dist_final_m"] < 0.5 * m["est_centroid_dist_initial_m"]
    assert m["true_centroid_dist_final_m"] < m["true_centroid_dist_initial_m"]
    a = np.array([r["final_a_hat"] for r in s["robots"]])
    near = a[:, [0, 1, 3]].mean()  # the Gaussians at and beside the lower-left square
    far = a[:, [5, 7, 8]].mean()
    assert near > 3.0 * far, a.round(1)


def test_light16_record_has_no_parameter_error(light16: HilResult) -> None:
    data = json.loads((light16.out / "summary.json").read_text())
    validate(data)
    m = data["metrics"]
    assert m["param_error_initial"] is None and m["param_error_final"] is None
    assert "light field" in m["param_error_note"]
    assert data["sensory"]["lights"] == [
        {"x": 0.3, "y": 0.6, "height": 0.25, "intensity": 12.0},
        {"x": 0.6, "y": 0.3, "height": 0.25, "intensity": 12.0}]
    assert "a" not in data["sensory"] and data["sensory"]["noise"] == 1.0
    assert data["reference_check"]["passed"] and data["node_params_match_scenario"] is True
    check_shadow_counts(data, 16 * LIGHT_STEPS)
    assert data["links"]["light"]["readings"] > 16 * LIGHT_STEPS


def test_light16_nodes_read_the_light_field(light16: HilResult) -> None:
    """The LIGHT_PHI frames on the buses are the lamps' field at the robots'
    poses of that tick (noise 1.0: within 5 sigma)."""
    z = np.load(light16.out / "timeseries.npz")
    times, poses = z["tick_t_s"], z["tick_poses"]
    s = light16.summary
    dev = []
    for msg in can.LogReader(str(light16.out / "can.asc")):
        if msg.arbitration_id != 0x300 or msg.timestamp > 5.0:
            continue
        k = int(np.argmin(np.abs(times - round(msg.timestamp / 0.1) * 0.1)))
        raw = struct.unpack_from("<i", bytes(msg.data))[0] / 65536.0
        dev.append(raw - float(_light_phi(s, poses[k, int(str(msg.channel)) - 1, :2])[0]))
    assert len(dev) > 16 * 40
    assert np.abs(dev).max() < 5.0 and abs(np.mean(dev)) < 0.2 and 0.7 < np.std(dev) < 1.3


# ---------------------------------------------------------------- reconfiguration

def _hooked(sc: scen.CoverageScenario, out: Path, steps: int,
            at: dict[int, Any], **kw: Any) -> HilResult:
    """A run whose console calls at[t_ms](run) just before the tick at t_ms."""
    run = HilRun(sc, out, seed=1, steps=steps, binary=build_node("node-host"), progress=False,
                 udp=None, **kw)
    apply = run._apply_requests

    def hook() -> None:
        if run.t_ms in at:
            at[run.t_ms](run)
        apply()

    run._apply_requests = hook  # type: ignore[method-assign]
    return run.run()


def test_kill_raises_the_cost_and_the_rest_bring_it_down(tmp_path: Path) -> None:
    """Cf. Figs. 6-6, 6-7: killing robots leaves part of the environment
    uncovered (H jumps), the others reconfigure (H falls again)."""
    kill_ms = 6000

    def kill(run: HilRun) -> None:
        for rid in (1, 6, 11):
            run.request_kill(rid)

    res = _hooked(_scenario(), tmp_path / "cost", 30, {kill_ms: kill}, metric_stride=1)
    s = res.summary
    assert res.exit_code == 0 and s["reference_check"]["passed"]
    check_shadow_counts(s, 13 * 30)
    assert [(e["robot"], e["event"]) for e in s["nodes"]["events"]] == [
        (1, "request_kill"), (6, "request_kill"), (11, "request_kill")]
    assert [r["request"] for r in s["reconfigurations"]] == ["kill"] * 3
    ts = np.genfromtxt(res.out / "timeseries.csv", delimiter=",", names=True)
    t, h = ts["t_s"], ts["cost_H"]
    kill_s = kill_ms / 1000.0
    before = h[t < kill_s][-1]
    after = h[t >= kill_s][0]  # the sample at the kill: the three no longer count
    assert after > 1.05 * before, (before, after)
    assert h[-1] < 0.9 * after, (after, h[-1])
    assert np.all(h[t < kill_s][1:] <= h[t < kill_s][:-1] * 1.05)
    assert (res.out / "cost.png").stat().st_size > 0
    # H is the float reference's: recomputed here from the recorded positions
    from hil.analysis.coverage_metrics import FieldGrid
    from hil.sensors.sensor_light import TrueField

    sc = _scenario()
    assert sc.a_true is not None
    z = np.load(res.out / "timeseries.npz")
    g = FieldGrid.of(TrueField(sc.params, a=sc.a_true))
    k = len(t) - 1
    live = np.array([r["alive"] for r in s["robots"]])
    assert h[-1] == pytest.approx(g.cost(z["step_positions"][k][live]), rel=1e-7)
    # closed form on the same grid: one robot at the centre of a uniform phi
    q = g.q
    flat = FieldGrid(q, np.ones(len(q)), g.dq)
    side = 2.44
    assert flat.cost(np.array([[side / 2, side / 2]])) == pytest.approx(side**4 / 12, rel=1e-3)


def test_console_requests_applied_at_the_next_tick(tmp_path: Path) -> None:
    sc = _scenario(6)
    start = sc.start_positions(1)
    a_new = [200.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 200.0]
    # the square with its lower-left corner (where no robot is) cut off
    assert not (start.sum(axis=1) < 0.4).any()
    env = [[0.3, 0.0], [2.44, 0.0], [2.44, 2.44], [0.0, 2.44], [0.0, 0.3]]

    calls: dict[int, Any] = {
        1000: lambda run: run.request_kill(2),
        2000: lambda run: run.request_environment(env),
        3000: lambda run: run.request_sensory(a_new),
        4000: lambda run: run.request_revive(2),
    }
    res = _hooked(sc, tmp_path / "req", 12, calls)
    s = res.summary
    assert res.exit_code == 0, json.dumps(s["reference_check"], indent=1)
    assert [(r["t_s"], r["request"]) for r in s["reconfigurations"]] == [
        (1.0, "kill"), (2.0, "environment"), (3.0, "sensory"), (4.0, "revive")]
    assert [e["event"] for e in s["nodes"]["events"]] == [
        "request_kill", "request_environment", "request_sensory", "request_revive"]
    # every live node took the new environment by PARAM_SET; the revived one too
    log = s["configuration"]["log"]
    assert [(c["why"], c["robots"]) for c in log] == [
        ("start", [1, 2, 3, 4, 5, 6]), ("environment", [1, 3, 4, 5, 6]), ("revive", [2])]
    assert log[1]["parameters"] == 11 and log[1]["t_s"] == 2.0
    assert s["environment"]["final_polygons"] == [env]
    # the shadow check ran the new environment after t = 2 s and still passed
    rc = s["reference_check"]
    assert rc["passed"] and rc["restarts_seen"] == 1
    check_shadow_counts(s, 5 * 12)
    # every robot stayed inside the new environment
    z = np.load(res.out / "timeseries.npz")
    after = z["tick_poses"][z["tick_t_s"] >= 2.0]
    assert all(Polygon(env).buffer(1e-9).covers(Point(q)) for q in after[:, :, :2].reshape(-1, 2))
    # the true phi changed at t = 3 s: the LIGHT_PHI frames carry the new one
    assert s["sensory"]["changes"] == [{"from_step": 5, "a": a_new}]
    from hil.reference import coverage as ref

    p = sc.params
    times, poses = z["tick_t_s"], z["tick_poses"]
    for msg in can.LogReader(str(res.out / "can.asc")):
        if msg.arbitration_id == 0x300 and msg.channel == 1 and 3.0 <= msg.timestamp < 3.1:
            k = int(np.argmin(np.abs(times - 3.0)))
            want = float(ref.phi_hat(p, np.array(a_new), poses[k, 0, :2])[0])
            got = struct.unpack_from("<i", bytes(msg.data))[0] / 65536.0
            assert got == pytest.approx(want, abs=2e-5)
            break
    else:
        raise AssertionError("no LIGHT_PHI frame to robot 1 at t = 3 s")


def test_console_requests_validated(tmp_path: Path) -> None:
    run = HilRun(_scenario(4), tmp_path / "v", seed=1, steps=2, binary=build_node("node-host"),
                 progress=False, udp=None)
    with pytest.raises(ValueError, match=r"robot: expected 1\.\.4, got 5"):
        run.request_kill(5)
    with pytest.raises(ValueError, match="convex"):
        run.request_environment([[0, 0], [2, 0], [1, 0.2], [2, 2], [0, 2]])
    with pytest.raises(ValueError, match=r"robot [1-4] at .* outside the new polygon"):
        run.request_environment([[0, 0], [0.1, 0], [0.1, 0.1], [0, 0.1]])
    with pytest.raises(ValueError, match=r"3\.\.16 finite"):
        run.request_environment([[0, 0], [1, 1]])
    with pytest.raises(ValueError, match=r"9 finite numbers, each >= a_min = 1\.0"):
        run.request_sensory([1.0] * 8)
    with pytest.raises(ValueError, match="a_min"):
        run.request_sensory([0.5] * 9)
    assert run._requests == []
    light = HilRun(scen.load_coverage("swarmbot-light16"), tmp_path / "l", seed=1, steps=2,
                   binary=build_node("node-host"), progress=False, udp=None)
    with pytest.raises(ValueError, match="light field"):
        light.request_sensory([1.0] * 9)


# ---------------------------------------------------------------- command line

def test_fault_injection_pace_and_udp_from_the_command_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from hil.hil_run import main

    build_node("node-host")
    sinks = [_UdpSink(), _UdpSink()]
    out = tmp_path / "cli"
    try:
        code = main(["--scenario", "swarmbot-sim16", "--steps", "8", "--out", str(out),
                     "--no-progress", "--pace", "2",
                     "--udp", f"127.0.0.1:{sinks[0].port}", "--udp", f"127.0.0.1:{sinks[1].port}",
                     "--inject", "radio_loss=0.05", "--inject", "can_loss=0.01",
                     "--inject", "camera_dropout=0.1", "--inject", "ir_range_noise=0.01",
                     "--inject", "radio_bit_error=0.01", "--inject", "ir_loss=0.02",
                     "--fault", "5:kill:1.5", "--fault", "5:revive:2.5"])
    finally:
        for k in sinks:
            k.close()
    s = json.loads((out / "summary.json").read_text())
    assert code == 0, capsys.readouterr().err
    ln = s["links"]
    inj = ln["injected"]
    assert (inj["radio_loss"], inj["can_loss"], inj["camera_dropout"], inj["ir_range_noise"],
            inj["radio_bit_error"]) == (0.05, 0.01, 0.1, 0.01, 0.01)
    assert len(inj["command_line"]) == 6 and inj["node_faults"] == {"kill": 1, "revive": 1}
    r = ln["radio"]
    assert r["dropped"] > 0 and r["corrupted"] > 0
    assert sum(r["dropped_by_type"].values()) == r["dropped"]
    assert sum(r["corrupted_by_type"].values()) == r["corrupted"]
    assert ln["can"]["dropped"] > 0 and ln["ir"]["lost"] > 0 and ln["ir"]["ahat_relays_lost"] > 0
    assert ln["camera"]["poses_dropped"] > 0.05 * ln["camera"]["poses_sent"]
    # the nodes saw corrupted radio frames and counted them (every node life)
    tot = ln["node_reported_total"]
    # (a flipped length byte can make the parser reject the next frame too)
    assert 0.5 * r["corrupted"] <= tot["radio_bad_crc"] <= 2 * r["corrupted"]
    assert s["reference_check"]["passed"] and s["node_params_match_scenario"] is True
    check_shadow_counts(s, 15 * 8)
    # paced at 2 x real time: 4 s simulated take at least 2 s
    assert s["metrics"]["wall_time_s"] >= s["sim_time_s"] / 2.0 - 0.05
    assert s["metrics"]["real_time_factor"] <= 2.05
    # both UDP endpoints heard every robot
    assert all(k.sysids >= set(range(1, 17)) for k in sinks)
    assert [e["datagrams_sent"] for e in ln["udp"]["endpoints"]] == [ln["udp"]["datagrams_sent"]
                                                                    // 2] * 2


@pytest.mark.parametrize(("args", "expected"), [
    (["--inject", "radio_los=0.1"], "'radio_los': expected one of"),
    (["--inject", "radio_loss=2"], "'hil.radio_loss': expected a number <= 1.0, got 2"),
    (["--inject", "camera_dropout=lots"], "'hil.camera_dropout': expected a number, got 'lots'"),
    (["--inject", "radio_loss"], "expected NAME=VALUE"),
    (["--inject", "node_period_ms=30"], "a multiple of hil.tick_ms = 20 ms"),
    (["--pace", "0"], "--pace: expected a number > 0"),
    (["--udp", "nowhere"], "--udp 'nowhere': expected HOST:PORT"),
])
def test_bad_command_line_exits_2(args: list[str], expected: str,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    from hil.hil_run import main

    assert main(["--scenario", "swarmbot-sim16", "--steps", "1", *args]) == 2
    err = capsys.readouterr().err
    assert expected in err, err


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
    from hil.links.link_can import _stream_frame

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
    from hil.links.link_can import _crc15, _crc15_bitwise, stuff_bits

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
            scen.load_coverage(path)
        msg = str(e.value)
        assert str(path) in msg and f"'{field}'" in msg and expected in msg, msg
    ok = tmp_path / "ok.toml"
    ok.write_text(base.replace("faults = []", 'faults = [{robot = 2, action = "revive", '
                               'at_s = 3.0}, {robot = 2, action = "kill", at_s = 1.0}]'))
    sc = scen.load_coverage(ok)
    assert [(f.action, f.at_s) for f in sc.hil.faults] == [("kill", 1.0), ("revive", 3.0)]
    bare = tmp_path / "bare.toml"
    bare.write_text(base[:base.index("[hil]")])
    assert scen.load_coverage(bare).hil == scen.HilConfig()  # no [hil]: the defaults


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


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 3])
def test_sim16_learns_in_the_hil(tmp_path: Path, seed: int) -> None:
    """Sec. 5.3.1 at full length on unicycles with the 5 cm dead zone, IR and
    camera noise: the robots learn phi (relative parameter error <= 5 %;
    measured 0.15 % at seed 3), reach their true centroids to within the dead
    zone + 1 cm (measured 44 mm) and group at the peaks (measured 0.50 of the
    robots within 0.6 m, against 0.30 for a uniform spread)."""
    res = _run(_scenario(), tmp_path / "sim16", 500, seed=seed, udp=None, metric_stride=25)
    m = res.summary["metrics"]
    assert res.exit_code == 0 and res.summary["reference_check"]["passed"]
    assert m["param_error_rel_final"] <= 0.05, m["param_error_rel_final"]
    assert m["true_centroid_dist_final_m"] <= 0.06, m["true_centroid_dist_final_m"]
    assert m["peak_fraction"] > 1.3 * m["peak_fraction_uniform"]


@pytest.mark.slow
def test_sim20_long_consensus_learns_basic_does_not(tmp_path: Path) -> None:
    """Sec. 4.8 at full length (1,000 control steps, 100 s simulated) of each
    law: consensus drives the parameter error to zero (measured 136.7 -> 0.06),
    the basic law does not (-> 119.3): at most 1/10 of it, and a lower true
    position error (measured 10.7 against 26.3 mm)."""
    m = {name: _run(scen.load_coverage(name), tmp_path / name, 1000, udp=None, seed=4,
                    metric_stride=50).summary for name in ("sim20-consensus", "sim20-basic")}
    for s in m.values():
        assert s["reference_check"]["passed"] and s["node_params_match_scenario"] is True
    c, b = m["sim20-consensus"]["metrics"], m["sim20-basic"]["metrics"]
    assert c["true_centroid_dist_final_m"] < b["true_centroid_dist_final_m"]
    assert c["param_error_final"] <= 0.1 * b["param_error_final"]
    assert c["true_centroid_dist_final_m"] < 0.5 * c["true_centroid_dist_initial_m"]


@pytest.mark.slow
def test_light16_long_run(tmp_path: Path) -> None:
    """Sec. 5.3.2 over 200 control steps (100 s simulated)."""
    res = _run(scen.load_coverage("swarmbot-light16"), tmp_path / "light", 200, udp=None,
               metric_stride=20)
    s = res.summary
    assert res.exit_code == 0 and s["reference_check"]["passed"]
    poses = np.load(res.out / "timeseries.npz")["tick_poses"]
    assert _light_phi(s, poses[-1, :, :2]).mean() > 1.2 * _light_phi(s, poses[0, :, :2]).mean()
    m = s["metrics"]
    assert m["est_centroid_dist_final_m"] < 0.06 and m["true_centroid_dist_final_m"] < 0.06
    assert m["cost_final"] < 0.6 * m["cost_initial"]
    # disagreement grows, then falls as the parameters tend to consensus (Fig. 5-4b)
    assert m["disagreement_final"] < 0.6 * m["disagreement_max"]


def _gain_change(run: HilRun) -> None:
    """An operator's signed PARAM_SET of one node's learning gain."""
    msg = run.mod.MAVLink_param_set_message(3, 1, b"COV_GAMMA", 0.2,
                                            run.mod.MAV_PARAM_TYPE_REAL32)
    run._send(run.robots[2], msg, signed=True)


def test_a_gain_changed_mid_run_is_shadow_checked_with_the_new_gain(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The node echoes the new COV_GAMMA; its later steps are re-run with it
    (and only its own), so the check still passes.  Without following the
    node's parameters the same run fails: the check can tell."""
    from hil.shadow.shadow import ShadowCheck

    res = _hooked(_scenario(6), tmp_path / "gain", 12, {2000: _gain_change})
    rc = res.summary["reference_check"]
    assert res.exit_code == 0 and rc["passed"], json.dumps(rc, indent=1)
    assert rc["node_param_changes"] == 1
    assert rc["steps_compared"] == 6 * 12 and rc["failures"] == 0
    check_shadow_counts(res.summary, 6 * 12)

    monkeypatch.setattr(ShadowCheck, "node_params", lambda self, robot, p: None)
    res = _hooked(_scenario(6), tmp_path / "gain-ignored", 12, {2000: _gain_change})
    rc = res.summary["reference_check"]
    assert res.exit_code == 1 and not rc["passed"] and rc["failures"] > 0


@pytest.mark.parametrize("law", [Law.GRADIENT, Law.INSTANT])
def test_a_scenario_law_runs_on_the_nodes_and_is_shadow_checked(tmp_path: Path,
                                                                law: Law) -> None:
    """controller.law reaches every node as COV_LAW; the shadow check reads
    the law back from the nodes' echoes and re-runs every step with it."""
    sc = _scenario()
    sc = replace(sc, params=replace(sc.params, law=law))
    res = _run(sc, tmp_path / law.name, 8, udp=None)
    s = res.summary
    assert res.exit_code == 0 and s["node_params_match_scenario"] is True
    assert s["reference_check"]["passed"] and s["reference_check"]["steps_compared"] == 16 * 8
    m = s["metrics"]
    assert m["param_error_final"] < m["param_error_initial"]


def test_the_speed_data_weighting_runs_on_the_nodes_and_is_shadow_checked(
        tmp_path: Path) -> None:
    """controller.data_weight = speed reaches every node as COV_DATA_WEIGHT
    = 3 and the shadow check re-runs every step with it (its own p_prev per
    robot, from the positions the steps report)."""
    sc = _scenario()
    sc = replace(sc, params=replace(sc.params, data_weight=DataWeight.SPEED))
    res = _run(sc, tmp_path / "speed", 8, udp=None)
    s = res.summary
    assert res.exit_code == 0 and s["node_params_match_scenario"] is True
    assert s["reference_check"]["passed"] and s["reference_check"]["steps_compared"] == 16 * 8


def test_least_squares_is_refused_by_the_swarmbot_hil(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    toml = (Path(scen.__file__).parent / "swarmbot-sim16.toml").read_text()
    path = tmp_path / "ls.toml"
    path.write_text(toml.replace("\ngamma = 1.0\n", "\ngamma = 1.0\nlaw = \"least_squares\"\n"))
    assert hil_main(["--scenario", str(path), "--steps", "2", "--out", str(tmp_path / "o"),
                     "--udp", "", "--no-progress"]) == 2
    assert "built without the least-squares law" in capsys.readouterr().err
