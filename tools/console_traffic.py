"""Synthetic SwarmBot telemetry at the HIL's rate: per robot and simulated
second 50 SYSTEM_TIME, 2 each of COVCTL_STEP, COVCTL_AHAT, LOCAL_POSITION_NED,
POSITION_TARGET_LOCAL_NED, 4 COVCTL_STEP_NB, 20 COVCTL_NB_AHAT, 1 HEARTBEAT
and COVCTL_LINK_STATS (the message mix of a `make hil` run: ~83 messages per
robot per second), robots on a lattice circling slowly; robot 1 also
announces the environment and basis (ENV_*, BAS_*) at the start."""

from __future__ import annotations

import math
import socket
import time
from typing import Any

from covwire import mavlink_dialect, ned
from hil.scenarios import node_params, scenario

Q16 = 65536
SIDE = 2.44


def robot_xy(i: int, n: int, t: float) -> tuple[float, float]:
    k = math.ceil(math.sqrt(n))
    cx = (i % k + 0.5) * SIDE / k
    cy = (i // k + 0.5) * SIDE / k
    r = 0.2 * SIDE / k
    return cx + r * math.cos(0.5 * t + i), cy + r * math.sin(0.5 * t + i)


def param_frames(mav: Any, mod: Any) -> list[bytes]:
    p = _sim16().params
    np_ = node_params
    vals = {"ENV_N": float(len(p.env)), "BAS_M": float(p.m)}
    for k, (x, y) in enumerate(p.env):
        vals[np_.ENV_X[k]], vals[np_.ENV_Y[k]] = float(x), float(y)
    for k in range(p.m):
        vals[np_.BAS_X[k]], vals[np_.BAS_Y[k]] = float(p.mu[k, 0]), float(p.mu[k, 1])
        vals[np_.BAS_S[k]] = float(p.sigma[k])
    return [bytes(mod.MAVLink_param_value_message(n.encode(), v, 9, len(vals), j).pack(mav))
            for j, (n, v) in enumerate(vals.items())]


def tick_frames(mavs: list[Any], mod: Any, t_ms: int) -> list[bytes]:
    """Everything the swarm says in the 20 ms tick at t_ms."""
    n = len(mavs)
    out = []
    t = t_ms / 1000.0
    zeros = {k: 0 for k in ("radio_bad_crc", "radio_bad_field", "radio_unsigned",
                            "radio_bad_sig", "radio_replay", "radio_ignored", "can_bad_frame",
                            "can_bad_field", "can_unknown", "tx_dropped", "storage_errors")}
    for i, mav in enumerate(mavs):
        out.append(bytes(mod.MAVLink_system_time_message(0, t_ms).pack(mav)))
        if t_ms % 500 == 0:
            x, y = robot_xy(i, n, t)
            step = t_ms // 500
            out.append(bytes(mod.MAVLink_covctl_step_message(
                time_usec=t_ms * 1000, step=step, pos_x=int(x * Q16), pos_y=int(y * Q16),
                heading=0, phi=Q16, waypoint_x=int((x + 0.01) * Q16), waypoint_y=int(y * Q16),
                centroid_x=int((x + 0.02) * Q16), centroid_y=int(y * Q16), mass=1 << 32,
                cell_area=1 << 30, grid_squares=100, pitch_used=Q16 // 100, cov_flags=0, nu=Q16,
                sat_step=0, sat_total=0, bad_radio=0, bad_can=0, rc=0, n_nb=6, n_voronoi=5,
                epoch=step % 256, node_flags=1).pack(mav)))
            a = [int((1 + 20 * ((i + k) % 10)) * Q16) for k in range(9)] + [0] * 7
            out.append(bytes(mod.MAVLink_covctl_ahat_message(step, step % 256, 9, a).pack(mav)))
            nn, ee = ned.en_to_ned(x, y)
            out.append(bytes(mod.MAVLink_local_position_ned_message(
                t_ms, nn, ee, 0, 0, 0, 0).pack(mav)))
            out.append(bytes(mod.MAVLink_position_target_local_ned_message(
                t_ms, 1, 0xFFC, nn, ee, 0, 0, 0, 0, 0, 0, 0, 0, 0).pack(mav)))
            for first in (0, 8):
                out.append(bytes(mod.MAVLink_covctl_step_nb_message(
                    step, first, 8 if first == 0 else 0, 8, [0] * 8, [0] * 8, [0] * 8, [0] * 8,
                    [0] * 8, [0] * 8, [0] * 8, [0] * 8).pack(mav)))
            for j in range(10):
                out.append(bytes(mod.MAVLink_covctl_nb_ahat_message(
                    step, (i + j) % n + 1, step % 256, 0x1FF, 9, a).pack(mav)))
        if t_ms % 1000 == 0:
            out.append(bytes(mod.MAVLink_heartbeat_message(10, 8, 128, 1, 4, 3).pack(mav)))
            out.append(bytes(mod.MAVLink_covctl_link_stats_message(
                time_usec=t_ms * 1000, radio_rx=60 * t_ms // 1000, can_rx=100 * t_ms // 1000,
                **zeros).pack(mav)))
    return out


def mavs_for(n: int) -> list[Any]:
    return [mavlink_dialect.mavlink(i + 1, 1) for i in range(n)]


def stream(addr: tuple[str, int], n: int, seconds: float, stop: Any, counts: Any) -> None:
    """Sends n robots' traffic to addr in real time for ``seconds``."""
    mod = mavlink_dialect.load()
    mavs = mavs_for(n)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
    sent = 0
    try:
        for f in param_frames(mavs[0], mod):
            sock.sendto(f, addr)
            sent += 1
        t0 = time.monotonic()
        t_ms = 0
        while t_ms <= seconds * 1000 and not stop.is_set():
            for f in tick_frames(mavs, mod, t_ms):
                sock.sendto(f, addr)
                sent += 1
            t_ms += 20
            ahead = t_ms / 1000.0 - (time.monotonic() - t0)
            if ahead > 0:
                time.sleep(ahead)
        counts["late_s"] = int(1000 * max(0.0, (time.monotonic() - t0) - seconds))
        counts["sent"] = sent
    finally:
        sock.close()


def _sim16() -> scenario.CoverageScenario:
    sc = scenario.load("swarmbot-sim16")
    assert isinstance(sc, scenario.CoverageScenario)
    return sc
