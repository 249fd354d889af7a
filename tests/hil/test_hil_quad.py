"""The quad-rotor HIL end to end (hil/hil_quad.py): quad node processes over
real ptys and the CAN emulator in lockstep with the quad-rotor world, every
COVCTL_CAM_STEP shadow-checked against the float reference; the thesis's
Sec. 6.4 outcome (H jumps at each removal, then falls; the last robot
re-centres) and Sec. 6.5 outcome (fields of view spread, the robots rise);
the run record; the scenario loader's errors; closed-form checks of the
world model."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import can
import numpy as np
import pytest

from hil.analysis.run_record import validate
from hil.hil_quad import QUAD_BINARY, QuadHilRun
from hil.hil_run import HilResult, HilSetupError
from hil.reference.camera import Discretisation, StepRule
from hil.reference.camera_model import Environment
from hil.reference.camera_optimise import minimise_single_camera
from hil.reference.camera_scenarios import quad3_failures
from hil.reference.camera_sim import simulate
from hil.scenarios import scenario as scen
from hil.scenarios import scenario_camera as scam
from hil.sensors.sensor_vicon import NeighbourRelay, Vicon
from hil.world.world_quad import HOVER, AttitudeCommand, G, QuadWorld, thrust_acceleration
from tests.firmware.build_helpers import describe, make
from tests.hil.test_hil_swarmbot import _UdpSink
from tests.support.tally import check_shadow_counts

REPO = Path(__file__).resolve().parents[2]
STAGE_S = 40  # the short Sec. 6.4 run: three stages of 40 updates (the thesis's are longer)
QUAD10_STEPS = 30
RECT_STAGE_S = 15  # the short rectangular run: three stages of 15 updates

_built: list[Path] = []


def quad_binary() -> Path:
    if not _built:
        proc = make("quad-host")
        assert proc.returncode == 0, describe(proc)
        _built.append(QUAD_BINARY)
    return _built[0]


def short_quad3(tmp: Path, stage_s: int = STAGE_S, name: str = "quad3-failures",
                **hil: Any) -> scam.CameraScenario:
    """quad3-failures (or ``name``, another of its set-up) with the kills
    after ``stage_s`` and 2 ``stage_s`` updates."""
    sc = scam.load(name)
    faults = (scen.Fault(1, "kill", float(stage_s)), scen.Fault(2, "kill", 2.0 * stage_s))
    return replace(sc, steps=3 * stage_s, hil=replace(sc.hil, faults=faults, **hil))


def run(sc: scam.CameraScenario, out: Path, steps: int | None = None,
        **kw: Any) -> HilResult:
    kw.setdefault("udp", None)
    return QuadHilRun(sc, out, sc.seed, sc.steps if steps is None else steps,
                      binary=quad_binary(), progress=False, **kw).run()


@pytest.fixture(scope="module")
def quad3(tmp_path_factory: pytest.TempPathFactory) -> HilResult:
    out = tmp_path_factory.mktemp("quad3")
    return run(short_quad3(out), out / "run")


@pytest.fixture(scope="module")
def quad3_rect(tmp_path_factory: pytest.TempPathFactory) -> HilResult:
    out = tmp_path_factory.mktemp("quad3-rect")
    return run(short_quad3(out, RECT_STAGE_S, "quad3-rect"), out / "run")


@pytest.fixture(scope="module")
def quad10(tmp_path_factory: pytest.TempPathFactory) -> tuple[HilResult, _UdpSink]:
    out = tmp_path_factory.mktemp("quad10")
    sink = _UdpSink()
    try:
        res = run(scam.load("quad10-nonconvex"), out / "run", QUAD10_STEPS,
                  udp=("127.0.0.1", sink.port))
    finally:
        sink.close()
    return res, sink


# ---------------------------------------------------------------- Sec. 6.4


def test_quad3_h_jumps_at_each_removal_then_falls(quad3: HilResult) -> None:
    s = quad3.summary
    st = s["metrics"]["stages"]
    assert [x.get("removed_robot") for x in st] == [1, 2, None]
    assert st[0]["h_end"] < 0.7 * st[0]["h_start"]  # three cameras cover Q
    for k in (0, 1):
        jump = st[k]["h_after_removal"] - st[k]["h_end"]
        assert jump > 0.1 * st[k]["h_end"], (k, st[k])  # losing a camera uncovers Q
        fall = st[k + 1]["h_start"] - st[k + 1]["h_end"]
        assert fall > 0.1 * jump, (k, st[k + 1])  # the survivors reconfigure
        assert st[k + 1]["h_start"] == pytest.approx(st[k]["h_after_removal"])


def test_quad3_stage_costs_match_the_float_reference(quad3: HilResult) -> None:
    """H at each stage end and just after each removal against the float
    reference's own run of the same set-up (hil/reference/camera_sim.py:
    integrator robots, no PID, no flight dynamics, no Vicon noise): the
    firmware-in-the-loop swarm reaches the same configurations.  Measured:
    within 0.5 % (2.0090 / 2.3885 / 2.9428 against 2.0104 / 2.3867 / 2.9432)."""
    ref = quad3_failures(STAGE_S)
    sim = simulate(ref.initial, ref.env, ref.camera, ref.phi, Discretisation(), StepRule(),
                   3 * STAGE_S, removals=ref.removals)
    h = sim.cost / ref.camera.w
    st = quad3.summary["metrics"]["stages"]
    assert [x["h_end"] for x in st] == pytest.approx(
        [h[STAGE_S - 1], h[2 * STAGE_S - 1], h[-1]], rel=0.01)
    assert [st[0]["h_after_removal"], st[1]["h_after_removal"]] == pytest.approx(
        [h[STAGE_S], h[2 * STAGE_S]], rel=0.02)


def test_quad3_last_robot_recentres(quad3: HilResult) -> None:
    s = quad3.summary
    sc = scam.load("quad3-failures")
    alive = [r for r in s["robots"] if r["alive"]]
    assert [r["id"] for r in alive] == [3]
    best = minimise_single_camera(sc.env, sc.camera, sc.phi, (sc.rule.z_min, sc.rule.z_max))
    centre = np.array(sc.env.geometry.centroid.coords[0])
    final = np.array(alive[0]["final_pose"][:3])
    data = np.load(quad3.out / "timeseries.npz")
    t = data["tick_t_s"]
    before = data["tick_poses"][np.flatnonzero(t < 2 * STAGE_S)[-1], 2, :3]
    assert float(np.linalg.norm(before[:2] - centre)) > 0.3  # it was off-centre
    assert float(np.linalg.norm(final[:2] - centre)) < 0.05, final
    assert abs(final[2] - best.state[2]) < 0.05, (final, best.state)


def every_step_checked(res: HilResult, stage_s: int) -> dict[str, Any]:
    """Asserts a short three-stage run shadow-checked every step of every
    node within the tolerances; its reference_check."""
    s = res.summary
    rc: dict[str, Any] = s["reference_check"]
    assert res.exit_code == 0 and rc["passed"] and rc["failures"] == 0
    # one step a second while alive: robot 1 for one stage, robot 2 for two, robot 3 for three
    steps = {r["id"]: r["steps"] for r in s["robots"]}
    assert steps == {1: stage_s, 2: 2 * stage_s, 3: 3 * stage_s + 1}, steps
    assert rc["steps_compared"] == sum(steps.values())
    check_shadow_counts(s, 6 * stage_s + 1)
    # the run passes at the shadow check's own thresholds (cosine 0.999, 1 %,
    # 1 mm); these are ~10x the worst measured over these short runs and the
    # full quad3-failures (cosine deficit 8.5e-12, magnitude 4.4e-6, waypoint
    # 0.018 mm; short runs 1.7e-12, 1.2e-6, 0.018 mm), so a scaling or
    # quantisation change the run's thresholds let through fails here
    assert rc["max_cosine_deficit"]["value"] <= 1e-10
    assert rc["max_magnitude_rel"]["value"] <= 5e-5
    assert rc["max_waypoint_dev_m"]["value"] <= 2e-4
    return rc


def test_quad3_every_step_shadow_checked(quad3: HilResult) -> None:
    every_step_checked(quad3, STAGE_S)


def test_quad3_faults_counted_and_nodes_configured(quad3: HilResult) -> None:
    s = quad3.summary
    assert [(e["robot"], e["event"]) for e in s["nodes"]["events"]] == [(1, "kill"), (2, "kill")]
    assert [(x["robot"], x["signal"]) for x in s["nodes"]["stopped"]] == [(1, "SIGKILL"),
                                                                           (2, "SIGKILL")]
    assert [(x["robot"], x["t_s"]) for x in s["removals"]] == [(1, STAGE_S), (2, 2 * STAGE_S)]
    assert not s["nodes"]["crashes"]
    # per node: 9 of the step rule, 2 of the field of view (CAM_THETA1, CAM_FOV),
    # hover, period, 4 vertices (8), ENV_NV0, ENV_NP
    assert s["nodes"]["params_set"] == 3 * 23
    fc = s["links"]["flight_controller"]
    assert fc["bad"] == 0 and fc["commands"] > 0 and fc["armed_commands"] == fc["commands"]


def test_quad3_run_record(quad3: HilResult) -> None:
    s = json.loads((quad3.out / "summary.json").read_text())
    validate(s)
    assert s["algorithm"] == "camera"
    cam = s["camera"]
    assert (cam["a"], cam["b"], cam["w"], cam["fov"]) == (1e-6, 1e-2, 1e-6, "circle")
    assert cam["theta"] == pytest.approx(math.radians(35.0))
    assert all(len(r["final_pose"]) == 4 for r in s["robots"])
    for name in ("fov.png", "cost.png", "timeseries.csv", "shadow.csv", "can.asc"):
        assert (quad3.out / name).stat().st_size > 0, name


def test_quad3_tlog_readable_by_pymavlink(quad3: HilResult) -> None:
    code = (
        "import sys; from covwire import mavlink_dialect as d; d.load(); "
        "from pymavlink import mavutil; "
        "m = mavutil.mavlink_connection(sys.argv[1], dialect='covctl'); n = {}\n"
        "while True:\n"
        "    x = m.recv_match()\n"
        "    if x is None: break\n"
        "    n[x.get_type()] = n.get(x.get_type(), 0) + 1\n"
        "import json; print(json.dumps(n))")
    out = subprocess.run([sys.executable, "-c", code, str(quad3.out / "mavlink.tlog")],
                         capture_output=True, text=True, timeout=120, check=False,
                         env={"MAVLINK20": "1", "PYTHONPATH": str(REPO)})
    assert out.returncode == 0, out.stderr
    counts = json.loads(out.stdout.strip())
    s = quad3.summary
    assert "BAD_DATA" not in counts
    assert counts["COVCTL_CAM_STEP"] == s["reference_check"]["steps_compared"]
    assert counts["ATT_POS_MOCAP"] == s["links"]["radio"]["messages_sent_by_type"]["ATT_POS_MOCAP"]


def test_quad3_can_log_readable_by_python_can(quad3: HilResult) -> None:
    msgs = list(can.LogReader(str(quad3.out / "can.asc")))
    c = quad3.summary["links"]["can"]
    assert len(msgs) == c["to_node"] + c["from_node"]
    assert {m.arbitration_id for m in msgs} == {0x100, 0x110, 0x111}
    assert {m.channel for m in msgs} == {1, 2, 3}


# ---------------------------------------------------------------- Sec. 6.5


def test_quad10_fields_of_view_spread_and_rise(quad10: tuple[HilResult, _UdpSink]) -> None:
    res, _ = quad10
    s = res.summary
    m = s["metrics"]
    assert res.exit_code == 0 and s["reference_check"]["passed"]
    check_shadow_counts(s, 10 * (QUAD10_STEPS + 1))
    assert m["covered_fraction_initial"] < 0.2 and m["covered_fraction_final"] > 0.8
    assert m["mean_z_initial_m"] < 0.5 and m["mean_z_final_m"] > 0.8
    assert m["spread_x_initial_m"] < 0.7 and m["spread_x_final_m"] > 1.5
    assert m["h_final"] < 0.6 * m["h_initial"]
    nr = s["links"]["neighbour_relay"]
    assert nr["lost"] > 0 and nr["delivered"] > 0  # the Sec. 6.5 link failures happened
    # the nodes took the U-shaped environment (8 vertices) by PARAM_SET
    assert s["nodes"]["params_set"] == 10 * (11 + 2 + 16 + 2)


def test_quad10_udp_endpoint_carries_every_robot(quad10: tuple[HilResult, _UdpSink]) -> None:
    res, sink = quad10
    udp = res.summary["links"]["udp"]
    assert sink.sysids == set(range(1, 11)), sorted(sink.sysids)
    assert udp["errors"] == 0 and udp["datagrams_sent"] >= sink.count > 0.9 * udp["datagrams_sent"]


# ---------------------------------------------------------------- links and faults


def test_link_faults_counted_and_the_shadow_check_holds(tmp_path: Path) -> None:
    sc = short_quad3(tmp_path, 4, radio_bit_error=0.02, radio_loss=0.02, can_loss=0.01,
                     vicon_dropout=0.05)
    res = run(sc, tmp_path / "faults", 8)
    s = res.summary
    assert res.exit_code == 0 and s["reference_check"]["passed"]
    check_shadow_counts(s, 3 * 7)
    radio, c = s["links"]["radio"], s["links"]["can"]
    assert radio["corrupted"] > 0 and radio["dropped"] > 0 and c["dropped"] > 0
    assert sum(radio["dropped_by_type"].values()) == radio["dropped"]
    assert sum(radio["corrupted_by_type"].values()) == radio["corrupted"]
    assert s["links"]["vicon"]["poses_dropped"] > 0
    rep = s["links"]["node_reported"]
    assert sum(r["radio_bad_crc"] + r["radio_bad_field"] for r in rep) > 0


def test_kill_revive_and_crash_reported_and_the_rest_continue(tmp_path: Path) -> None:
    sc = replace(scam.load("quad3-failures"), steps=6)
    faults = (scen.Fault(1, "kill", 2.0), scen.Fault(2, "signal", 3.0, "SIGSEGV"),
              scen.Fault(1, "revive", 4.0))
    sc = replace(sc, hil=replace(sc.hil, faults=faults))
    res = run(sc, tmp_path / "krc")
    s = res.summary
    assert res.exit_code == 1  # an unscheduled crash fails the run
    assert [(e["robot"], e["event"]) for e in s["nodes"]["events"]] == [
        (1, "kill"), (2, "signal"), (2, "crash"), (1, "revive")]
    crashes = s["nodes"]["crashes"]
    assert [(c["robot"], c["signal"]) for c in crashes] == [(2, "SIGSEGV")]
    assert crashes[0]["t_s"] == pytest.approx(3.0, abs=0.02)
    assert [(x["robot"], x["signal"]) for x in s["nodes"]["stopped"]] == [(1, "SIGKILL")]
    r = {x["id"]: x for x in s["robots"]}
    assert r[1]["starts"] == 2 and r[1]["alive"] and r[1]["steps"] == 2 + 3  # 0, 1; 4, 5, 6
    assert not r[2]["alive"] and r[2]["steps"] == 3  # 0, 1, 2
    assert r[3]["steps"] == 7
    assert s["reference_check"]["passed"]
    check_shadow_counts(s, 5 + 3 + 7)
    assert s["nodes"]["params_set"] == 4 * 23  # the revived node configured again


def test_run_record_contract_for_camera_runs(quad3: HilResult) -> None:
    from hil.analysis.run_record import RecordError

    s = json.loads((quad3.out / "summary.json").read_text())
    bad = json.loads(json.dumps(s))
    del bad["camera"]["theta"]
    with pytest.raises(RecordError, match=r"camera\.theta"):
        validate(bad)
    bad = json.loads(json.dumps(s))
    bad["robots"][0]["final_pose"] = bad["robots"][0]["final_pose"][:2]
    with pytest.raises(RecordError, match=r"\[x, y, z, yaw\]"):
        validate(bad)


def test_same_seed_same_run(tmp_path: Path) -> None:
    sc = replace(scam.load("quad10-nonconvex"), start=scam.load("quad10-nonconvex").start[:4])
    a = run(sc, tmp_path / "a", 3)
    b = run(sc, tmp_path / "b", 3)
    for name in ("mavlink.tlog",):
        ta = (tmp_path / "a" / name).read_bytes()
        tb = (tmp_path / "b" / name).read_bytes()
        assert ta == tb
    np.testing.assert_array_equal(np.load(tmp_path / "a" / "timeseries.npz")["tick_poses"],
                                  np.load(tmp_path / "b" / "timeseries.npz")["tick_poses"])
    assert a.summary["metrics"]["h_final"] == b.summary["metrics"]["h_final"]


def test_node_that_refuses_its_environment_stops_the_run(tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """Two polygons are more than the node holds: the harness refuses before
    starting a node; with that check lifted the harness still refuses, before
    anything goes on the wire, to set the second polygon's ENV_NV1 (not in
    the node's parameter spec) and names the parameter.  (The node's refusal
    of a polygon that is not simple, with its STATUSTEXT, is
    tests/node/test_quad_env_land.py's.)"""
    import hil.hil_quad

    sc = scam.load("quad3-failures")
    far = [[3.0, 3.0], [4.0, 3.0], [4.0, 4.0]]
    two = replace(sc, env=Environment([sc.env.polygons[0], far]))
    with pytest.raises(HilSetupError, match=r"environment\.polygons"):
        run(two, tmp_path / "two", 2)
    monkeypatch.setattr(hil.hil_quad, "NODE_MAX_POLYS", 2)
    with pytest.raises(HilSetupError, match=r"'ENV_NV1' is not a quad node parameter"):
        run(two, tmp_path / "two-node", 2)


@pytest.mark.slow
def test_quad10_full_length(tmp_path: Path) -> None:
    """The Sec. 6.5 run at its scenario length (120 updates)."""
    res = run(scam.load("quad10-nonconvex"), tmp_path / "full10")
    m = res.summary["metrics"]
    assert res.exit_code == 0 and res.summary["reference_check"]["passed"]
    assert m["covered_fraction_final"] > 0.9 and m["mean_z_final_m"] > 0.8
    assert m["spread_x_final_m"] > 1.5 and m["h_final"] < 0.5 * m["h_initial"]


@pytest.mark.slow
def test_quad3_full_length(tmp_path: Path) -> None:
    """The thesis-length Sec. 6.4 run (three stages of 150 updates)."""
    res = run(scam.load("quad3-failures"), tmp_path / "full")
    s = res.summary
    assert res.exit_code == 0 and s["reference_check"]["passed"]
    st = s["metrics"]["stages"]
    for k in (0, 1):
        assert st[k]["h_after_removal"] - st[k]["h_end"] > 0.1 * st[k]["h_end"]
        assert st[k + 1]["h_end"] < st[k + 1]["h_start"]


# ---------------------------------------------------------------- Theorem 6.3


def test_quad3_rect_every_step_shadow_checked_with_yaw(quad3_rect: HilResult) -> None:
    """The rectangular field of view with yaw in the loop: the nodes take it
    by PARAM_SET, and every step (x, y, z and psi) matches the float
    reference's Theorem 6.3 gradient and step."""
    s = quad3_rect.summary
    rc = every_step_checked(quad3_rect, RECT_STAGE_S)
    assert rc["out_of_domain_steps"] == 0 and rc["failed_steps_rc"] == 0
    assert rc["max_waypoint_yaw_dev_rad"]["value"] <= 1e-3
    assert s["camera"]["fov"] == "rect"
    assert (s["camera"]["theta1"], s["camera"]["theta2"]) == pytest.approx(
        (math.radians(35.0), math.radians(27.7065)))
    assert (quad3_rect.out / "fov.png").stat().st_size > 0


def test_quad3_rect_yaw_moves_and_h_falls(quad3_rect: HilResult) -> None:
    """The yaw step is exercised (the nodes' yaw waypoints differ from their
    yaw, and the bodies turn: the reference run of the same set-up turns
    each robot by 0.17 to 0.43 rad over 120 updates), and the coverage cost
    falls in every stage."""
    s = quad3_rect.summary
    data = np.load(quad3_rect.out / "timeseries.npz")
    dyaw = np.abs(np.remainder(data["step_waypoint"][:, 3] - data["step_pose"][:, 3] + math.pi,
                               2 * math.pi) - math.pi)
    assert dyaw.max() > 0.01, dyaw.max()
    spans = s["metrics"]["yaw_span_rad"]
    assert max(spans) > 0.05, spans
    present = data["tick_present"]
    for i in range(present.shape[1]):
        yaw = np.unwrap(data["tick_poses"][present[:, i], i, 3])
        assert float(np.ptp(yaw)) == pytest.approx(spans[i])
    st = s["metrics"]["stages"]
    assert len(st) == 3
    for x in st:
        assert x["h_end"] < x["h_start"], x
    assert st[0]["h_end"] < 0.8 * st[0]["h_start"]


# ---------------------------------------------------------------- scenario loader


def _write(tmp: Path, text: str) -> Path:
    p = tmp / "s.toml"
    p.write_text(text)
    return p


def _edit(old: str, new: str) -> str:
    base = (REPO / "hil" / "scenarios" / "quad3-failures.toml").read_text()
    assert old in base, old
    return base.replace(old, new, 1)


@pytest.mark.parametrize(("old", "new", "field"), [
    ("seed = 1", "seed = 1\nspeed = 2", "speed"),
    ("\nw = 1e-6", "\nw = 1e-6\nzoom = 2", "camera.zoom"),
    ("theta_deg = 35.0", "theta_deg = 95.0", "camera.theta_deg"),
    ("theta_deg = 35.0", "theta_deg = 0.0", "camera.theta_deg"),
    ("theta_deg = 35.0", "theta_deg = '35'", "camera.theta_deg"),
    ("\nw = 1e-6", "\nw = 0.0", "camera.w"),
    ("\nw = 1e-6", "\nw = -1e-6", "camera.w"),
    ("a = 1e-6\n", "", "camera.a"),
    ("steps = 450", "steps = 4.5", "steps"),
    ("count = 3", "count = 4", "robots.positions"),
    ("[-0.9, -0.75, 0.5]", "[-3.0, -0.75, 0.5]", "robots.positions[0]"),
    ("[-0.9, -0.75, 0.5]", "[-0.9, -0.75, 0.005]", "robots.positions[0]"),
    ("polygons = [[[-1.478, -1.113], [0.814, -0.709], [1.478, 1.113], [-0.814, 0.709]]]",
     "polygons = [[[-1.478, -1.113], [1.478, 1.113], [0.814, -0.709], [-0.814, 0.709]]]",
     "environment.polygons[0]"),
    ("polygons = [[[-1.478, -1.113], [0.814, -0.709], [1.478, 1.113], [-0.814, 0.709]]]",
     "polygons = [[[0, 0], [1, 1]]]", "environment.polygons[0]"),
    ("polygons = [[[-1.478, -1.113], [0.814, -0.709], [1.478, 1.113], [-0.814, 0.709]]]",
     "polygons = []", "environment.polygons"),
    ("z_min = 0.3", "z_min = 5.0", "controller.z_min"),
    ("gain_min = 0.02", "gain_min = 2.0", "controller.gain_min"),
    ('action = "kill", at_s = 150.0', 'action = "explode", at_s = 150.0', "hil.faults[0].action"),
    ("{ robot = 1,", "{ robot = 9,", "hil.faults[0].robot"),
    ("vicon_rate_hz = 50.0", "vicon_rate_hz = 30.0", "hil.vicon_rate_hz"),
    ("vicon_dropout = 0.0", "vicon_dropout = 1.0", "hil.vicon_dropout"),
    ('algorithm = "camera"', 'algorithm = "kamera"', "algorithm"),
])
def test_scenario_errors_name_file_field_expected(tmp_path: Path, old: str, new: str,
                                                  field: str) -> None:
    p = _write(tmp_path, _edit(old, new))
    with pytest.raises(scen.ScenarioError) as e:
        scam.load(p)
    assert e.value.field == field, str(e.value)
    assert str(p) in str(e.value) and "expected" in str(e.value)


def test_scenario_files_load_with_the_thesis_parameters() -> None:
    from hil.reference.camera_scenarios import QUAD3_POLYGON, QUAD10_POLYGON, quad10_nonconvex

    q3 = scam.load("quad3-failures")
    assert q3.n_robots == 3 and q3.thesis_section == "6.4" and q3.steps == 450
    assert np.allclose(q3.env.polygons[0], QUAD3_POLYGON)
    assert [(f.robot, f.action, f.at_s) for f in q3.hil.faults] == [(1, "kill", 150.0),
                                                                     (2, "kill", 300.0)]
    assert q3.camera.a == 1e-6 and q3.camera.b == 1e-2 and q3.camera.w == 1e-6
    assert q3.theta == pytest.approx(math.radians(35.0))
    q10 = scam.load("quad10-nonconvex")
    ref = quad10_nonconvex()
    assert np.allclose(q10.env.polygons[0], QUAD10_POLYGON)
    assert np.allclose(q10.start[:, :3], ref.initial, atol=1e-4)
    assert q10.velocity_noise_std == ref.velocity_noise_std and q10.comm_range == ref.comm_range


def test_scenario_dispatch_by_algorithm() -> None:
    sc = scen.load("quad3-failures")
    assert isinstance(sc, scam.CameraScenario)
    assert isinstance(scen.load("swarmbot-sim16"), scen.CoverageScenario)


# ---------------------------------------------------------------- world and sensors


def test_hover_thrust_holds_altitude() -> None:
    w = QuadWorld(pos=np.array([[0.3, -0.2, 1.0]]), yaw=np.array([0.4]))
    for k in range(300):  # the command refreshed at every tick (the FC's timeout is 0.5 s)
        w.command(0, AttitudeCommand(thrust=HOVER, armed=True, t_s=k * 0.01))
        w.step(0.01, k * 0.01)
    assert w.pos[0] == pytest.approx([0.3, -0.2, 1.0], abs=1e-12)
    assert w.vel[0] == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)


def test_drag_terminal_velocity() -> None:
    """A constant tilt at hover-level lift: the horizontal velocity tends to
    a / drag (a the thrust vector's horizontal part), exactly
    v(t) = (a / c)(1 - e^{-ct})."""
    roll = 0.1
    thrust = HOVER / math.cos(roll)  # vertical component of the thrust = m g
    w = QuadWorld(pos=np.array([[0.0, 0.0, 1.0]]), yaw=np.array([0.0]), drag=0.3)
    cmd = AttitudeCommand(roll=roll, thrust=thrust, armed=True)
    a = thrust_acceleration(roll, 0.0, 1.0 / math.cos(roll), 0.0, G)
    assert a[2] == pytest.approx(0.0, abs=1e-12)
    t = 0.0
    for _ in range(1000):
        w.command(0, replace(cmd, t_s=t))
        w.step(0.01, t)
        t += 0.01
    assert w.vel[0, :2] == pytest.approx(a[:2] / 0.3 * (1 - math.exp(-0.3 * t)), rel=1e-9)
    assert abs(a[1]) == pytest.approx(G * math.tan(roll))  # roll right: towards -y at yaw 0
    assert a[1] < 0
    for _ in range(6000):
        w.command(0, replace(cmd, t_s=t))
        w.step(0.01, t)
        t += 0.01
    assert w.vel[0, 1] == pytest.approx(a[1] / 0.3, rel=1e-6)


def test_disarmed_falls_to_the_ground() -> None:
    w = QuadWorld(pos=np.array([[0.0, 0.0, 0.5]]), yaw=np.array([0.0]))
    t = 0.0
    for _ in range(100):
        w.step(0.01, t)
        t += 0.01
    assert w.pos[0, 2] == 0.0 and w.ground_contacts == 1


def test_velocity_noise_seeded_and_of_the_thesis_size() -> None:
    def drift(seed: int, std: float) -> np.ndarray:
        w = QuadWorld(pos=np.tile([0.0, 0.0, 1.0], (200, 1)), yaw=np.zeros(200),
                      velocity_noise_std=std, seed=seed)
        t = 0.0
        for _ in range(100):
            for i in range(200):
                w.command(i, AttitudeCommand(thrust=HOVER, armed=True, t_s=t))
            w.step(0.01, t)
            t += 0.01
        return np.array(w.pos - [0, 0, 1.0])

    assert np.array_equal(drift(1, 0.01), drift(1, 0.01))
    assert not np.array_equal(drift(1, 0.01), drift(2, 0.01))
    assert np.array_equal(drift(1, 0.0), np.zeros((200, 3)))
    # white velocity noise of std s, one draw per 10 ms tick: after 1 s the
    # displacement per axis has std s * dt * sqrt(100) = s / 10
    d = drift(3, 0.01)
    assert float(d.std()) == pytest.approx(0.001, rel=0.1)


def test_vicon_latency_dropout_and_relay_probability() -> None:
    v = Vicon(latency_ms=40, seed=1)
    poses = np.array([[1.0, 2.0, 0.5, 0.1]])
    assert v.capture(0, poses, [True]) == [] and v.capture(20, poses, [True]) == []
    assert [f.t_us for f in v.capture(40, poses, [True])] == [0]
    lossy = Vicon(dropout=0.25, seed=2)
    for t in range(4000):
        lossy.capture(t, poses, [True])
    assert lossy.dropped / 4000 == pytest.approx(0.25, abs=0.03)
    relay = NeighbourRelay(comm_range=1.5, seed=3)
    assert relay.p_link(0.0) == 1.0 and relay.p_link(0.75) == 0.5 and relay.p_link(2.0) == 0.0
    assert NeighbourRelay().p_link(100.0) == 1.0


def test_console_kill_and_revive_requests(tmp_path: Path) -> None:
    """request_kill / request_revive (what hil/lockstep/gcs_bridge.py calls for the
    console): applied before that tick's inputs, the revived node configured
    again, a request for a robot that is already down or up refused."""

    sc = replace(scam.load("quad3-failures"), steps=6)
    calls = {2000: lambda q: q.request_kill(1), 4000: lambda q: q.request_revive(1)}
    refused: list[str] = []

    q = QuadHilRun(sc, tmp_path / "req", 1, 6, binary=quad_binary(), progress=False, udp=None)
    poll = q.gcs_bridge.poll

    def hook(run: QuadHilRun) -> None:
        if run.t_ms in calls:
            calls[run.t_ms](run)
            for bad in (lambda: run.request_kill(1) if run.t_ms == 2000 else run.request_revive(1),
                        lambda: run.request_kill(9)):
                with pytest.raises(ValueError) as e:
                    bad()
                refused.append(str(e.value))
        poll(run)

    q.gcs_bridge.poll = hook  # type: ignore[method-assign]
    s = q.run().summary
    assert [(e["robot"], e["event"], e["t_s"]) for e in s["nodes"]["events"]] == [
        (1, "request_kill", 2.0), (1, "request_revive", 4.0)]
    assert refused == ["robot 1 is already down", "robot: expected 1..3, got 9",
                       "robot 1 is already up", "robot: expected 1..3, got 9"]
    r = {x["id"]: x for x in s["robots"]}
    assert r[1]["starts"] == 2 and r[1]["alive"] and r[1]["steps"] == 2 + 3
    assert s["nodes"]["params_set"] == 4 * 23  # the revived node configured again
    assert s["reference_check"]["passed"]
    check_shadow_counts(s, 5 + 2 * 7)


def test_command_line_fault_injection(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """--inject sets any [hil] field, validated as the file's table is; the
    injected faults are counted in the run record."""
    from hil.hil_quad import main

    out = tmp_path / "inj"
    code = main(["--scenario", "quad3-failures", "--steps", "4", "--out", str(out), "--udp", "",
                 "--no-progress", "--inject", "vicon_dropout=0.2", "--inject", "radio_loss=0.05",
                 "--inject", "can_loss=0.02"])
    assert code == 0, capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    # a dropped first Vicon pose disarms a quad, which falls below z_min: the
    # others' steps use it at the clamped height (covctl/camera.h), and so
    # does the shadow check: every step compared and within tolerance
    rc = summary["reference_check"]
    assert rc["passed"] and rc["failures"] == 0 and rc["out_of_domain_steps"] == 0
    z = np.load(out / "timeseries.npz")
    assert rc["steps_compared"] == len(z["step_robot"]) > 3 * 4  # every step a node reported
    check_shadow_counts(summary, 3 * 4)
    assert float(z["tick_poses"][:, :, 2].min()) < 0.3  # a quad went below z_min
    ln = summary["links"]
    inj = ln["injected"]
    assert (inj["vicon_dropout"], inj["radio_loss"], inj["can_loss"]) == (0.2, 0.05, 0.02)
    assert inj["command_line"] == ["vicon_dropout=0.2", "radio_loss=0.05", "can_loss=0.02"]
    assert ln["vicon"]["poses_dropped"] > 0 and ln["radio"]["dropped"] > 0
    assert ln["can"]["dropped"] > 0
    assert sum(ln["radio"]["dropped_by_type"].values()) == ln["radio"]["dropped"]
    for bad, what in (("vicon_dropout=2", "hil.vicon_dropout"), ("wind=1", "wind"),
                      ("radio_loss", "radio_loss")):
        assert main(["--scenario", "quad3-failures", "--out", str(tmp_path / "bad"),
                     "--inject", bad]) == 2
        assert f"field '{what}'" in capsys.readouterr().err
