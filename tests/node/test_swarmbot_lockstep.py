"""The SwarmBot node process in lockstep over a pty and a CAN socket, fed
poses, phi and IR neighbours, checked step by step against the float
reference on exactly the inputs its telemetry says it used; its wheel
commands (MOTOR_CMD) drive it toward the step's waypoint."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from covwire import can_db
from covwire import params as cw_params
from hil.problem.coverage_params import CoverageParams
from hil.problem.qformat import FX_ONE
from hil.reference import coverage as ref
from hil.shadow.shadow import params_from_node
from tests.node.harness import Node

MOTOR_CMD = can_db.frame_id("MOTOR_CMD", "swarmbot_motor")
# below the distances to the waypoints of these steps (~4 cm; the default
# 5 cm dead zone would hold the wheels still)
DEADZONE = 0.01
A_TRUE = np.array([1.0, 1.0, 200.0, 1.0, 1.0, 1.0, 200.0, 1.0, 1.0])
NEIGHBOURS = {2: (0.45, 0.3), 3: (0.5, 2.2), 4: (0.6, -1.0), 5: (0.9, -2.7), 6: (0.3, 3.0)}


def params() -> CoverageParams:
    """The node's defaults, from its parameter spec (protocol/params/swarmbot.toml)
    as the node reports them."""
    spec = cw_params.spec("swarmbot")
    return params_from_node({p.name: cw_params.from_raw(p.default_raw, p.kind)
                             for p in spec.params})


def run(steps: int) -> list[dict[str, Any]]:
    p = params()
    out: list[dict[str, Any]] = []
    with Node(1, insecure=True) as node:
        node.wait_for("STATUSTEXT")
        node.send(node.mod.MAVLink_param_set_message(1, 1, b"CTL_DEADZONE", DEADZONE, 9))
        echo = node.wait_for("PARAM_VALUE").of("PARAM_VALUE")[-1]
        assert echo.param_id == "CTL_DEADZONE"
        assert echo.param_value == pytest.approx(DEADZONE, abs=1e-5)
        x, y, h = 0.8, 1.1, 0.3
        for s in range(steps):
            t_ms = 500 * s
            node.pose(x, y, h, t_us=t_ms * 1000)
            node.phi(float(ref.phi_hat(p, A_TRUE, np.array([x, y]))[0]), seq=s)
            for j, (r, b) in NEIGHBOURS.items():
                node.neighbour(j, r + 0.01 * s, b)
                node.neighbour_ahat(j, s & 0xFF, [int(FX_ONE * (1.0 + 0.1 * j + 0.05 * k))
                                                  for k in range(9)])
            tick = node.tick(t_ms)
            st = tick.of("COVCTL_STEP")
            assert len(st) == 1, [m.get_type() for m in tick.msgs]
            nbs = tick.of("COVCTL_STEP_NB")
            ahs = {m.id: m for m in tick.of("COVCTL_NB_AHAT")}
            cmd = [can_db.decode(node.db, MOTOR_CMD, bytes(f.data))
                   for f in tick.frames if f.arbitration_id == MOTOR_CMD]
            out.append({"step": st[0], "nb": nbs, "ahat": ahs, "own": tick.of("COVCTL_AHAT"),
                        "motor": cmd, "raw": b"".join(m.get_msgbuf() for m in tick.msgs)})
            # the robot moves a little toward its waypoint (as the world would)
            wx, wy = st[0].waypoint_x / FX_ONE, st[0].waypoint_y / FX_ONE
            x, y = x + 0.3 * (wx - x), y + 0.3 * (wy - y)
            h += 0.1
    return out


def test_lockstep_steps_match_reference() -> None:
    p = params()
    steps = run(6)
    rs = ref.RobotState.initial(p)
    for k, rec in enumerate(steps):
        st = rec["step"]
        assert st.rc == 0 and st.step == k + 1
        nb_pos: list[list[float]] = []
        nb_ah: list[np.ndarray | None] = []
        for msg in rec["nb"]:
            for i in range(msg.count):
                nb_pos.append([msg.x[i] / FX_ONE, msg.y[i] / FX_ONE])
                used = msg.flags[i] & 1
                a = rec["ahat"].get(msg.id[i]) if used else None
                nb_ah.append(None if a is None else np.array(a.a_hat[:9]) / FX_ONE)
        assert len(nb_pos) == st.n_nb == len(NEIGHBOURS)
        pos = np.array([st.pos_x, st.pos_y]) / FX_ONE
        r = ref.step(p, rs, pos, st.phi / FX_ONE, np.array(nb_pos), nb_ah)
        wp = np.array([st.waypoint_x, st.waypoint_y]) / FX_ONE
        assert float(np.hypot(*(wp - r.waypoint))) < 1e-3, (k, wp, r.waypoint)
        own = np.array(rec["own"][0].a_hat[:9]) / FX_ONE
        assert np.allclose(own, r.a_hat, rtol=1e-3, atol=1e-3), (k, own, r.a_hat)
        assert st.cell_area / 2.0**32 == pytest.approx(r.area, rel=1e-3)
        rs.a_hat = own.copy()  # continue from the firmware's state, as the shadow check does
        # wheel command: enabled, and turning toward the waypoint (counter-
        # clockwise, right wheel faster, when the waypoint is to the left)
        assert rec["motor"], "no MOTOR_CMD in the tick"
        cmd = rec["motor"][-1]
        assert cmd["enable"] == 1
        to_wp = wp - pos
        assert float(np.hypot(*to_wp)) > DEADZONE
        err = math.remainder(math.atan2(to_wp[1], to_wp[0]) - st.heading / FX_ONE, math.tau)
        turn = cmd["right_speed"] - cmd["left_speed"]
        assert abs(err) > 0.1 and turn != 0 and math.copysign(1, turn) == math.copysign(1, err), (
            k, err, cmd)
        if abs(err) < math.pi / 2:  # ahead: forward as well
            assert cmd["left_speed"] + cmd["right_speed"] > 0, (k, err, cmd)


def test_lockstep_is_deterministic() -> None:
    a = run(3)
    b = run(3)
    assert [r["raw"] for r in a] == [r["raw"] for r in b]


def test_neighbour_positions_from_range_and_bearing() -> None:
    rec = run(1)[0]
    st = rec["step"]
    h = st.heading / FX_ONE
    for msg in rec["nb"]:
        for i in range(msg.count):
            r, b = NEIGHBOURS[msg.id[i]]
            ex = st.pos_x / FX_ONE + r * math.cos(h + b)
            ey = st.pos_y / FX_ONE + r * math.sin(h + b)
            assert abs(msg.x[i] / FX_ONE - ex) < 2e-4 and abs(msg.y[i] / FX_ONE - ey) < 2e-4
