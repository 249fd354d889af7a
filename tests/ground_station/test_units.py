"""Connection strings, geometry against the reference and closed forms, the
model from messages, command planning and ACK tracking, map glyph placement."""

from __future__ import annotations

import math
import os
import struct
import time
import tty
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from covwire import mavlink_dialect, ned
from ground_station import connection, geometry, mapview
from ground_station.commands import CommandCenter, CommandError, plan
from ground_station.model import SwarmModel
from hil.reference import coverage as ref
from hil.scenarios import scenario

MOD = mavlink_dialect.load()
Q16 = 65536


# ------------------------------------------------------------------ connection
@pytest.mark.parametrize(("text", "kind", "device"), [
    ("udpin:0.0.0.0:14550", "udpin", "udpin:0.0.0.0:14550"),
    ("udpout:10.0.0.2:14551", "udpout", "udpout:10.0.0.2:14551"),
    ("tcp:localhost:5760", "tcp", "tcp:localhost:5760"),
    (" udp:127.0.0.1:14550 ", "udp", "udp:127.0.0.1:14550"),
])
def test_network_strings(text: str, kind: str, device: str) -> None:
    ep = connection.parse(text)
    assert (ep.kind, ep.device) == (kind, device)


def test_serial_with_baud(tmp_path: Path) -> None:
    dev = tmp_path / "ttyFAKE"
    dev.touch()
    ep = connection.parse(f"{dev},57600")
    assert (ep.kind, ep.device, ep.baud) == ("serial", str(dev), 57600)
    assert connection.parse(str(dev), baud=115200).baud == 115200


@pytest.mark.parametrize(("text", "says"), [
    ("", "empty"), ("udpin:0.0.0.0", "HOST:PORT"), ("udpin:0.0.0.0:99999", "port"),
    ("tcp:host:abc", "port"), ("bogus:1:2", "not a connection string"),
    ("/dev/does-not-exist-gcs", "does not exist"), ("/dev/null,12345", "baud 12345"),
    ("/dev/null,fast", "not a number"),
])
def test_bad_strings_say_why(text: str, says: str) -> None:
    with pytest.raises(connection.ConnectionStringError, match=says):
        connection.parse(text)


def test_tlog_check(tmp_path: Path) -> None:
    good = tmp_path / "a.tlog"
    frame = bytes(MOD.MAVLink_heartbeat_message(10, 8, 0, 0, 4, 3).pack(
        mavlink_dialect.mavlink(1, 1)))
    good.write_bytes(struct.pack(">Q", 1_800_000_000 * 10**6) + frame)
    assert connection.check_tlog(good).kind == "replay"
    bad = tmp_path / "b.tlog"
    bad.write_text("this is not a telemetry log\n")
    with pytest.raises(connection.ConnectionStringError, match="not a tlog"):
        connection.check_tlog(bad)
    with pytest.raises(connection.ConnectionStringError, match="no such file"):
        connection.check_tlog(tmp_path / "missing.tlog")


# ------------------------------------------------------------------ geometry
def test_voronoi_cells_match_reference_halfplanes() -> None:
    """shapely's Voronoi diagram clipped to Q equals the reference's
    intersection of bisector half-planes, for random swarms."""
    rng = np.random.default_rng(7)
    env = np.array([[0.0, 0.0], [2.44, 0.0], [2.44, 2.44], [0.0, 2.44]])
    params = None
    for trial in range(5):
        pts = rng.uniform(0.05, 2.39, (8 + 8 * trial, 2))
        cells = geometry.voronoi_cells(Polygon(env), pts)
        for i in range(len(pts)):
            others = np.delete(pts, i, axis=0)
            want = _reference_cell(env, pts[i], others, params)
            assert cells[i].symmetric_difference(want).area < 1e-9 * want.area
            assert cells[i].covers(Point(pts[i]))
        assert sum(c.area for c in cells) == pytest.approx(env_area(env), rel=1e-9)


def env_area(env: np.ndarray) -> float:
    return float(Polygon(env).area)


def _reference_cell(env: np.ndarray, p: np.ndarray, nb: np.ndarray, _params: object) -> Polygon:
    from dataclasses import replace

    base = _sim16().params
    return ref.voronoi_cell(replace(base, env=env), p, nb).polygon


def test_voronoi_neighbours_of_a_grid() -> None:
    """A 3 x 3 lattice: the centre touches its 4 edge neighbours (corner
    cells meet it only at a point)."""
    env = Polygon([(0, 0), (3, 0), (3, 3), (0, 3)])
    pts = np.array([[0.5 + i, 0.5 + j] for j in range(3) for i in range(3)])
    cells = geometry.voronoi_cells(env, pts)
    nbs = geometry.voronoi_neighbours(cells)
    assert nbs[4] == [1, 3, 5, 7]
    assert nbs[0] == [1, 3]
    for c in cells:
        assert c.area == pytest.approx(1.0)


def test_fov_closed_form() -> None:
    theta = math.radians(35.0)
    assert geometry.fov_radius(1.2, theta) == pytest.approx(1.2 * math.tan(theta))
    disc = geometry.fov_disc(0.3, -0.2, 1.0, theta)
    r = math.tan(theta)
    assert disc.area == pytest.approx(math.pi * r * r, rel=2e-3)
    assert disc.centroid.x == pytest.approx(0.3) and disc.centroid.y == pytest.approx(-0.2)
    assert geometry.fov_radius(-1.0, theta) == 0.0


def test_cost_closed_form() -> None:
    """One robot at the centre of the unit square, phi = 1: H = 1/2 int |q|^2
    = 1/12; on an n x n midpoint grid exactly 1/12 - h^2/12."""
    env = Polygon([(0, 0), (1, 0), (1, 1), (0, 1)])
    n = 40
    q, inside, da = geometry.grid(env, n, n)
    h = 1.0 / n
    assert geometry.coverage_cost(q, inside * da, np.array([[0.5, 0.5]])) == \
        pytest.approx(1.0 / 12.0 - h * h / 12.0, rel=1e-12)
    # four robots at the quarter centres: each square of side 1/2 gives 1/4 of
    # the cost of a unit square scaled by (1/2)^2 -> 1/48 - h^2/12
    four = np.array([[0.25, 0.25], [0.75, 0.25], [0.25, 0.75], [0.75, 0.75]])
    assert geometry.coverage_cost(q, inside * da, four) == \
        pytest.approx(1.0 / 48.0 - h * h / 12.0, rel=1e-9)


def test_phi_hat_matches_reference() -> None:
    p = _sim16().params
    a = np.linspace(1.0, 200.0, p.m)
    q = np.random.default_rng(3).uniform(0, 2.44, (50, 2))
    assert np.allclose(geometry.phi_hat(p.mu, p.sigma, a, q), ref.phi_hat(p, a, q), rtol=1e-9,
                       atol=1e-9)


# ------------------------------------------------------------------ model
def _mav(sysid: int) -> object:
    return mavlink_dialect.mavlink(sysid, 1)


def _roundtrip(msg: object, sysid: int) -> object:
    buf = msg.pack(_mav(sysid))  # type: ignore[attr-defined]
    return mavlink_dialect.mavlink(255, 190).parse_buffer(bytes(buf))[0]


def test_model_from_messages() -> None:
    m = SwarmModel()
    m.a_true = np.array([1.0, 2.0])
    n, e = ned.en_to_ned(0.7, 1.9)
    m.handle(_roundtrip(MOD.MAVLink_heartbeat_message(10, 8, 128, 0, 4, 3), 3), 10.0)
    m.handle(_roundtrip(MOD.MAVLink_local_position_ned_message(0, n, e, 0, 0, 0, 0), 3), 10.1)
    r = m.robots[3]
    assert r.armed and r.pos == pytest.approx((0.7, 1.9))
    step = MOD.MAVLink_covctl_step_message(
        time_usec=0, step=12, pos_x=int(1.0 * Q16), pos_y=int(1.0 * Q16), heading=0, phi=0,
        waypoint_x=0, waypoint_y=0, centroid_x=int(1.3 * Q16), centroid_y=int(1.4 * Q16),
        mass=0, cell_area=0, grid_squares=0, pitch_used=0, cov_flags=0, nu=Q16, sat_step=0,
        sat_total=0, bad_radio=5, bad_can=6, rc=0, n_nb=0, n_voronoi=0, epoch=12, node_flags=0)
    m.handle(_roundtrip(step, 3), 10.5)
    assert r.centroid_dist == pytest.approx(0.5, abs=1e-4)
    assert (r.bad_radio, r.bad_can, r.step) == (5, 6, 12)
    ah = MOD.MAVLink_covctl_ahat_message(12, 12, 2, [4 * Q16, 6 * Q16] + [0] * 14)
    m.handle(_roundtrip(ah, 3), 10.5)
    assert m.param_error(r) == pytest.approx(math.hypot(3.0, 4.0))
    stats = {k: 0 for k in ("radio_bad_crc", "radio_bad_field", "radio_unsigned",
                            "radio_bad_sig", "radio_replay", "radio_ignored", "can_rx",
                            "can_bad_frame", "can_bad_field", "can_unknown", "tx_dropped",
                            "storage_errors")}
    m.handle(_roundtrip(MOD.MAVLink_covctl_link_stats_message(
        time_usec=1_000_000, radio_rx=100, **stats), 3), 11.0)
    stats["radio_unsigned"] = 4
    m.handle(_roundtrip(MOD.MAVLink_covctl_link_stats_message(
        time_usec=3_000_000, radio_rx=200, **stats), 3), 13.0)
    assert r.rx_rate == pytest.approx(50.0) and r.bad_rate == pytest.approx(2.0)
    assert r.link_bad_total == 4
    assert m.clock == 13.0 and r.last_heartbeat == 10.0
    # the harness's GCS-side messages (system 255) are not robots
    m.handle(_roundtrip(MOD.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3), 255), 13.0)
    assert sorted(m.robots) == [3]


def test_model_environment_from_params() -> None:
    m = SwarmModel()
    square = [(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (0.0, 1.0)]
    vals = {"ENV_N": 4.0, "BAS_M": 1.0, "BAS_X0": 1.0, "BAS_Y0": 0.5, "BAS_S0": 0.3}
    for k, (x, y) in enumerate(square):
        vals[f"ENV_X{k}"], vals[f"ENV_Y{k}"] = x, y
    for name, v in vals.items():
        m.handle(_roundtrip(MOD.MAVLink_param_value_message(name.encode(), v, 9, 60, 0), 2),
                 1.0)
    assert m.env is not None and m.env.equals(Polygon(square))
    assert m.basis_mu is not None and m.basis_mu.tolist() == [[1.0, 0.5]]
    assert "robot 2" in m.env_source


def test_model_run_dir_errors(tmp_path: Path) -> None:
    from ground_station.model import RunDirError

    with pytest.raises(RunDirError, match="no such file"):
        SwarmModel().load_run_dir(tmp_path)
    (tmp_path / "summary.json").write_text('{"environment": {"polygons": []}}')
    with pytest.raises(RunDirError, match=r"environment.polygons\[0\]"):
        SwarmModel().load_run_dir(tmp_path)


# ------------------------------------------------------------------ commands
def test_plan_messages() -> None:
    p = plan("arm all", MOD, [1, 2])
    assert [(t, msg.command, msg.param1) for t, _, _, msg in p.sends] == \
        [(1, 400, 1.0), (2, 400, 1.0)]
    p = plan("set 3 cov_gamma 0.5", MOD, [])
    (t, key, _, msg), = p.sends
    assert (t, key, msg.param_id, msg.param_value) == (3, (3, "param:COV_GAMMA"),
                                                       "COV_GAMMA", 0.5)
    p = plan("kill 4", MOD, [])
    assert [(t, m.command, m.param1, m.param2) for t, _, _, m in p.sends] == \
        [(250, 31010, 4.0, 0.0)]
    p = plan("sensory 1,200 3", MOD, [])
    names = [k[1] for _, k, _, _ in p.sends]
    assert names == ["param:HIL_A_N", "param:HIL_A0", "param:HIL_A1", "param:HIL_A2",
                     "cmd31011"]
    with pytest.raises(CommandError, match=r"set: 'COV_GAMA' is not a swarmbot node parameter"
                                           r".*did you mean COV_GAMMA\?.*not a quad node"):
        plan("set 3 cov_gama 0.5", MOD, [])
    assert plan("set 3 CAM_GAIN 0.3", MOD, []).sends  # a quad-rotor's
    for bad, says in (("arm", "expected arm"), ("arm 0", "robot id"), ("set 1 X y", "number"),
                      ("env 1,1 2,2", "3..16"), ("dance 2", "unknown command"),
                      ("arm all", "no robot")):
        with pytest.raises(CommandError, match=says):
            plan(bad, MOD, [] if bad == "arm all" else [1])


class _Clock:
    t = 0.0

    def __call__(self) -> float:
        return self.t


def test_command_center_ack_refusal_and_timeout() -> None:
    sent: list[object] = []
    clk = _Clock()
    cc = CommandCenter(sent.append, timeout_s=1.0, retries=2, clock=clk)
    for _, key, label, msg in plan("arm 1", MOD, []).sends + plan("land 2", MOD, []).sends \
            + plan("set 3 COV_GAMMA 0.5", MOD, []).sends:
        cc.submit(key[0], key, label, msg)
    clk.t = 0.2
    cc.answer(1, MOD.MAVLink_command_ack_message(400, 0))
    cc.answer(2, MOD.MAVLink_command_ack_message(21, 3))
    cc.answer(3, MOD.MAVLink_param_value_message(b"COV_GAMMA", 0.25, 9, 60, 0))
    texts = [o.text for o in cc.log if o.ok is not None]
    assert texts[0] == "arm robot 1: COMMAND_ACK ACCEPTED"
    assert "UNSUPPORTED (refused: not supported by the receiver)" in texts[1]
    assert "value in force is 0.25, not 0.5" in texts[2]
    assert cc.round_trips == [pytest.approx(0.2)] * 3
    cc.submit(5, (5, "cmd400"), "arm robot 5", plan("arm 5", MOD, []).sends[0][3])
    for k in range(1, 5):
        clk.t = 0.2 + 1.01 * k
        cc.poll()
    assert len(sent) == 4 + 2  # 4 first sends, 2 retries
    assert "arm robot 5: no answer after 3 tries of 1 s" in cc.log[-1].text
    assert cc.log[-1].ok is False and not cc.pending


# ------------------------------------------------------------------ map
def test_map_glyphs_at_their_cells() -> None:
    env = Polygon([(0, 0), (2.44, 0), (2.44, 2.44), (0, 2.44)])
    pos = np.array([[0.2, 0.2], [2.2, 2.2], [1.22, 1.22], [0.3, 2.1]])
    mi = mapview.MapInput(env=env, ids=[1, 2, 10, 36], pos=pos, stale=[False] * 4,
                          a_hat=[None] * 4, quad_z=[None] * 4, mu=None, sigma=None,
                          half_angle=0.6)
    text, lay = mapview.render(mi, 60, 30)
    rows = text.plain.split("\n")
    assert len(rows) == lay.rows and all(len(r) == lay.cols for r in rows)
    assert lay.cols == 2 * lay.rows  # square arena, characters twice as tall as wide
    for (x, y), rid in zip(pos, [1, 2, 10, 36], strict=True):
        r = int((2.44 - y) / lay.dy)
        c = int(x / lay.dx)
        assert rows[r][c] == mapview.glyph(rid)
    assert mapview.glyph(10) == "A" and mapview.glyph(36) == "a"
    assert rows[0] == "#" * lay.cols  # the border
    assert mapview.EDGE in text.plain  # cell edges between the robots


def test_map_quad_fov_ring() -> None:
    env = Polygon([(0, 0), (2, 0), (2, 2), (0, 2)])
    theta = math.radians(35.0)
    mi = mapview.MapInput(env=env, ids=[1], pos=np.array([[1.0, 1.0]]), stale=[False],
                          a_hat=[None], quad_z=[1.0], mu=None, sigma=None, half_angle=theta)
    text, lay = mapview.render(mi, 80, 40)
    rows = text.plain.split("\n")
    rad = math.tan(theta)
    r0, c0 = lay.cell_of(1.0, 1.0)
    c_ring = lay.cell_of(1.0 + rad, 1.0)[1]
    assert rows[r0][c0] == "1"
    assert mapview.FOV in rows[r0][c_ring - 1:c_ring + 2]
    assert mapview.FOV not in rows[r0][c0 + 2:c_ring - 2]


def _sim16() -> scenario.CoverageScenario:
    sc = scenario.load("swarmbot-sim16")
    assert isinstance(sc, scenario.CoverageScenario)
    return sc


def test_model_quad_environment_and_pose() -> None:
    """The quad node's ENV_NP / ENV_NV0 / ENV_X, ENV_Y scheme, and its pose
    (x, y, z, psi Q16.16) from COVCTL_CAM_STEP."""
    m = SwarmModel()
    quad = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
    vals = {"ENV_NP": 1.0, "ENV_NV0": 4.0}
    for k, (x, y) in enumerate(quad):
        vals[f"ENV_X{k}"], vals[f"ENV_Y{k}"] = x, y
    m.handle(_roundtrip(MOD.MAVLink_heartbeat_message(2, 8, 128, 0, 4, 3), 7), 0.0)
    for name, v in vals.items():
        m.handle(_roundtrip(MOD.MAVLink_param_value_message(name.encode(), v, 9, 60, 0), 7),
                 0.0)
    assert m.env is not None and m.env.equals(Polygon(quad))
    cam = MOD.MAVLink_covctl_cam_step_message(
        time_usec=0, grad=[0] * 4, step=3, pose=[Q16 // 2, -Q16 // 4, 3 * Q16 // 2, 0],
        waypoint=[0] * 4, gain_used=0, step_len=0, cam_flags=0, sat_step=0, bad_radio=1,
        bad_can=2, nb_x=[0] * 8, nb_y=[0] * 8, nb_z=[0] * 8, nb_psi=[0] * 8, nb_id=[0] * 8,
        n_nb=0, rc=0, node_flags=0, fc_status=0)
    m.handle(_roundtrip(cam, 7), 1.0)
    r = m.robots[7]
    assert r.is_quad and r.pos == (0.5, -0.25) and r.z == 1.5 and r.step == 3
    assert m.cells() == {}  # no Voronoi cells for cameras: fields of view instead


def test_model_joins_chunked_statustext() -> None:
    m = SwarmModel()
    long = "sensory a: expected 9 finite numbers, each >= a_min = 1 (Assumption 4.1)"
    raw = long.encode()
    for k in range(len(raw) // 50 + 1):
        m.handle(_roundtrip(MOD.MAVLink_statustext_message(4, raw[50 * k:50 * k + 50], 9, k),
                            250), 1.0)
    assert [e.text for e in m.events] == [f"harness: {long}"]


def test_replay_speed(tmp_path: Path) -> None:
    """A tlog spanning 1 s of recorded time (11 frames 0.1 s apart) replays in
    0.1 s at --speed 10 and 0.25 s at 4: each frame is held until its
    recorded offset / speed on the replay's clock (a fake clock here, so the
    schedule is checked exactly, not against this machine's load)."""
    mav = mavlink_dialect.mavlink(1, 1)
    log = tmp_path / "one-second.tlog"
    t0 = 1_800_000_000 * 10**6
    with log.open("wb") as fh:
        for k in range(11):
            frame = bytes(MOD.MAVLink_heartbeat_message(10, 8, 0, 0, 4, 3).pack(mav))
            fh.write(struct.pack(">Q", t0 + k * 100_000) + frame)
    for speed, want in ((10.0, 0.1), (4.0, 0.25), (0.0, 0.0)):
        now = [100.0]
        released: list[float] = []

        def sleep(dt: float, now: list[float] = now) -> None:
            assert dt > 0
            now[0] += dt

        rep = connection.Replay(connection.open_endpoint(connection.check_tlog(log)), speed,
                                clock=lambda now=now: now[0], sleep=sleep)
        stamps = []
        while (got := rep.next()) is not None:
            stamps.append(got[1])
            released.append(now[0] - 100.0)
        assert len(stamps) == 11 and stamps[-1] - stamps[0] == pytest.approx(1.0)
        # frame k leaves at k * 0.1 s / speed (all at once at speed 0); 1e-6:
        # the recorded times are float64 seconds since 1970 (ulp 2.4e-7 s)
        assert released == pytest.approx([k * want / 10 for k in range(11)], abs=1e-6)


def test_serial_link_over_a_pty() -> None:
    """A serial connection string (device,baud) opens through pymavlink and
    carries MAVLink both ways (a pty stands in for the radio)."""
    master, slave = os.openpty()
    tty.setraw(master)
    name = os.ttyname(slave)
    try:
        conn = connection.open_endpoint(connection.parse(f"{name},57600"))
        robot = mavlink_dialect.mavlink(7, 1)
        os.write(master, bytes(MOD.MAVLink_heartbeat_message(10, 8, 128, 0, 4, 3).pack(robot)))
        msg = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=3)
        assert msg is not None and msg.get_srcSystem() == 7
        conn.mav.send(MOD.MAVLink_command_long_message(7, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
        time.sleep(0.1)
        got = mavlink_dialect.mavlink(7, 1).parse_buffer(os.read(master, 4096)) or []
        assert [(m.get_type(), m.command, m.get_srcSystem()) for m in got] == \
            [("COMMAND_LONG", 400, 255)]
        conn.close()
    finally:
        os.close(master)
        os.close(slave)
