"""``make hil``: the SwarmBot swarm of a scenario as real node processes (the
host build of the firmware) in lockstep with an emulated world.

The harness owns simulated time.  Each tick (``hil.tick_ms``, 20 ms: the
overhead camera's 50 Hz):

1. scheduled faults (node kill, revive, signal) take effect;
2. the IR ring (range and bearing of the live neighbours within IR range,
   with noise) and the light sensor (the simulated phi, noiseless as in
   thesis Sec. 5.3.1) put their frames on each robot's CAN bus at
   ``hil.ir_rate_hz``; the buses run one tick in arbitration order at their
   bit rate (hil/links/link_can.py): the node gets what fits, the harness gets the
   node's MOTOR_CMD (answered with MOTOR_ODOM) and IR_AHAT_TX frames (relayed
   by IR as IR_AHAT_RX to the robots in range);
3. each node's radio pty gets the overhead-camera pose (ATT_POS_MOCAP, with
   noise, latency and dropout) and SYSTEM_TIME; the harness waits until
   every node has answered the tick, decodes its telemetry, runs the shadow
   check (hil/shadow/shadow.py) and forwards everything to the UDP MAVLink endpoint
   (udpout 127.0.0.1:14550, one system id per robot);
4. the unicycle bodies move for one tick under the wheel speeds the motor
   boards were given (limits and actuator noise, hil/world/world_unicycle.py).

Before the first tick (t = 0, before any control step) and whenever a node
is revived, the harness configures every node from the scenario: each
parameter of the node's table (hil/scenarios/node_params.py) by a signed PARAM_SET,
confirmed by its PARAM_VALUE echo, in rounds closed by a TIMESYNC marker
(lockstep: no simulated time passes); a lost PARAM_SET is sent again in the
next round, at most CONFIG_ROUNDS rounds; a refused or never-confirmed
parameter stops the run (HilSetupError naming robot, parameter, wanted and
echoed value).  A console can ask for reconfiguration while the run goes
on (``request_kill``, ``request_revive``, ``request_sensory``,
``request_environment``): applied at the start of the next tick, logged.

Every random draw is seeded from the run's seed: the same seed gives the
same run.  The run directory (../shared/DESIGN.md) gets summary.json,
timeseries.csv/.npz, shadow.csv, mavlink.tlog, can.asc (can.blf with
``--can-log blf``) and PNG figures.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from shapely.geometry import Polygon

from covwire import can_db, ned
from hil.analysis.coverage_figures import cost_figure, metric_figures, trajectories
from hil.analysis.coverage_loop import SwarmRun, SwarmSetup
from hil.analysis.coverage_metrics import (
    CoverageMetrics,
    Truth,
    compute,
    peak_grouping,
    summary_block,
)
from hil.analysis.run_record import write_csv, write_summary
from hil.boards import swarmbot_frames as frames
from hil.links.link_can import CAN_LOG_DEFAULT, EmulatedCanBus
from hil.links.link_serial import PtyLink
from hil.lockstep.lockstep import (
    UDP_DEFAULT,
    Endpoint,
    HilResult,
    HilSetupError,
    LinkedRobot,
    Lockstep,
    add_run_arguments,
    overruns,
    print_crashes,
    print_instructions,
    run_options,
)
from hil.lockstep.progress import Progress
from hil.lockstep.qemu_node import TargetError
from hil.lockstep.supervisor import NODE_BINARY
from hil.problem.coverage_params import MAX_ENV_VERTS, Law, Mode
from hil.reference import coverage as ref
from hil.scenarios import node_params
from hil.scenarios import scenario as scen
from hil.sensors.sensor_camera import OverheadCamera
from hil.sensors.sensor_ir import IrRing
from hil.sensors.sensor_light import LightSensor, TrueField
from hil.shadow.shadow import SHADOW_PARAMS, ShadowCheck, params_from_node
from hil.world.world_unicycle import UnicycleWorld

FArray = npt.NDArray[np.float64]
CONFIG_ROUNDS = 10  # PARAM_SET rounds before a parameter counts as never confirmed
# CAN identifiers, from the DBC files (protocol/swarmbot_*.dbc)
ID_MOTOR_CMD = can_db.frame_id("MOTOR_CMD", "swarmbot_motor")
ID_MOTOR_ODOM = can_db.frame_id("MOTOR_ODOM", "swarmbot_motor")
ID_IR_RB = can_db.frame_id("IR_RANGE_BEARING", "swarmbot_ir")
ID_IR_AHAT_RX = can_db.frame_id("IR_AHAT_RX", "swarmbot_ir")
ID_IR_AHAT_TX = can_db.frame_id("IR_AHAT_TX", "swarmbot_ir")
ID_LIGHT = can_db.frame_id("LIGHT_PHI", "swarmbot_light")


def swarmbot_sensors(cfg: scen.HilConfig, field: TrueField,
                     seed: int) -> tuple[OverheadCamera, IrRing, LightSensor]:
    """A run's overhead camera, IR ring and light sensor, with the [hil]
    table's injected noise, latency and loss."""
    camera = OverheadCamera(noise=cfg.camera_noise, heading_noise=cfg.camera_heading_noise,
                            latency_ms=cfg.camera_latency_ms, dropout=cfg.camera_dropout,
                            seed=seed)
    ir = IrRing(range_m=cfg.ir_range, range_noise=cfg.ir_range_noise,
                bearing_noise=cfg.ir_bearing_noise, loss=cfg.ir_loss, seed=seed)
    light = LightSensor(field, noise=cfg.light_noise, seed=seed)
    return camera, ir, light


@dataclass(kw_only=True)
class Robot(LinkedRobot):
    """One SwarmBot's harness-side state."""

    ir_seq: int = 0
    phi_seq: int = 0
    odom_seq: int = 0
    pversion: int = 0  # bumped by every PARAM_VALUE the shadow check depends on
    shadow_pversion: int = 0  # the version the shadow check has


class HilRun(Lockstep[Robot]):
    def __init__(self, sc: scen.CoverageScenario, out: Path, seed: int, steps: int, *,
                 binary: Path = NODE_BINARY, extra_args: dict[int, Sequence[str]] | None = None,
                 faults: Sequence[scen.Fault] = (),
                 udp: Endpoint | Sequence[Endpoint] | None = UDP_DEFAULT,
                 progress: bool = True, metric_stride: int = 5,
                 require_params: bool = True, pace: float | None = None,
                 injected: Sequence[str] = (), target: str = "host",
                 can_log: str = CAN_LOG_DEFAULT) -> None:
        if sc.a_true is None and not sc.lights:
            raise ValueError(f"{sc.path}: the HIL needs a known true phi (sensory.a or "
                             "sensory.lights)")
        if pace is not None and not pace > 0:
            raise ValueError(f"pace: expected a number > 0 (simulated s per wall s), got {pace}")
        self.sc = sc
        self.cfg = sc.hil
        self.out = out
        self.seed = seed
        self.steps = steps
        self.params = sc.params  # in force (the environment can change while the run goes on)
        self.field = TrueField(sc.params, a=sc.a_true, lights=sc.lights)
        self.truth: list[Truth] = [Truth(0, self.field)]
        self.metric_stride = max(1, metric_stride)
        self.require_params = require_params
        self.pace = pace
        self.injected = list(injected)
        self.faults = sorted([*sc.hil.faults, *faults], key=lambda f: (f.at_s, f.robot))
        self.progress_on = progress
        n = sc.n_robots
        # the links check the node program first: no run directory for a missing one
        self._init_links(out, seed, n, binary, extra_args, udp, target, can_log)
        self.want = node_params.wanted(sc.params.quantised(), self.cfg)
        start = sc.start_positions(seed)
        rng = np.random.default_rng([seed, 0x4EAD])
        headings = rng.uniform(-math.pi, math.pi, n)
        self.world = UnicycleWorld(env=sc.params.env, poses=np.column_stack([start, headings]),
                                   wheel_max=self.cfg.wheel_max,
                                   actuator_noise=self.cfg.actuator_noise, seed=seed)
        self.camera, self.ir, self.light = swarmbot_sensors(self.cfg, self.field, seed)
        self.robots = [Robot(rid=i + 1, bus=EmulatedCanBus(i + 1, self.cfg.can_bitrate,
                                                           loss=self.cfg.can_loss, seed=seed,
                                                           listener=self.can_log))
                       for i in range(n)]
        self.node_link_lives: list[dict[str, Any]] = []  # last stats of nodes that went down
        self.shadow = ShadowCheck()
        self.reconfigurations: list[dict[str, Any]] = []
        self.configurations: list[dict[str, Any]] = []
        self.tick_alive: list[list[bool]] = []
        self.period_ms = self.cfg.node_period_ms
        self.sync_marker = 0
        self._requests: list[tuple[str, Any]] = []
        self._req_lock = threading.Lock()
        self.tick_poses: list[FArray] = []
        self.tick_times: list[float] = []
        self.node_params_match: bool | None = None

    # ------------------------------------------------------------ nodes
    def _start(self, r: Robot) -> None:
        r.radio = PtyLink(r.rid, loss=self.cfg.radio_loss, bit_error=self.cfg.radio_bit_error,
                          seed=self.seed + 1000 * r.starts)
        r.bus.connect()
        self.sup.start(r.rid, r.radio.slave, r.bus.node_fd, key_file=self.key_file)
        r.radio.close_slave()
        r.bus.release_node_end()
        r.alive = True
        r.starts += 1
        r.params = {}

    def _down(self, r: Robot) -> None:
        r.alive = False
        if r.rid in self.node_link_stats:
            self.node_link_lives.append(self.node_link_stats.pop(r.rid))
        self._close_radio(r)
        r.bus.disconnect()
        self.world.stop(r.rid - 1)

    def _revive(self, r: Robot) -> None:
        self._start(r)
        self._configure([r], self.want, "revive")

    # ------------------------------------------------------------ configuration
    def _configure(self, robots: Sequence[Robot], want: dict[str, float], why: str) -> None:
        """Sets ``want`` on every live robot of ``robots`` by PARAM_SET, each
        parameter confirmed by its PARAM_VALUE echo; rounds closed by a
        TIMESYNC marker, lost ones sent again (CONFIG_ROUNDS at most).  No
        simulated time passes.  Raises HilSetupError for a refused or never
        confirmed parameter."""
        wall0 = time.monotonic()
        todo = {r.rid: dict(want) for r in robots if r.alive}
        n_conf = len(todo)
        sets = rounds = 0
        while any(todo.values()):
            if rounds == CONFIG_ROUNDS:
                rid, left = next((k, v) for k, v in todo.items() if v)
                name, val = next(iter(left.items()))
                raise HilSetupError(
                    f"{self.sc.path}: robot {rid}: parameter {name} (wanted {val:g}) not "
                    f"confirmed after {CONFIG_ROUNDS} PARAM_SET rounds ({len(left)} "
                    f"parameters left; echoed value: "
                    f"{self.robots[rid - 1].params.get(name, 'none')})")
            rounds += 1
            for rid, left in todo.items():
                r = self.robots[rid - 1]
                if not r.alive:
                    continue
                for name, val in left.items():
                    self._send(r, self.mod.MAVLink_param_set_message(
                        rid, 1, name.encode(), val, self.mod.MAV_PARAM_TYPE_REAL32),
                        signed=True)
                    sets += 1
            got = self._exchange([self.robots[k - 1] for k, v in todo.items() if v])
            for rid, msgs in got.items():
                left = todo[rid]
                for m in msgs:
                    if m.get_type() != "PARAM_VALUE" or m.param_id not in left:
                        continue
                    echoed = float(m.param_value)
                    if not node_params.confirms(m.param_id, left[m.param_id], echoed):
                        raise HilSetupError(
                            f"{self.sc.path}: robot {rid} refused parameter {m.param_id}: "
                            f"wanted {left[m.param_id]:g}, echoed {echoed:g}")
                    del left[m.param_id]
            todo = {k: v for k, v in todo.items() if self.robots[k - 1].alive}
        # each PARAM_SET is applied on its own; the last one must leave a
        # configuration the core accepts (else the node keeps the previous one
        # and says so): set the last parameter once more and listen
        last, val = next(reversed(want.items()))
        live = [r for r in robots if r.alive]
        for r in live:
            self._send(r, self.mod.MAVLink_param_set_message(
                r.rid, 1, last.encode(), val, self.mod.MAV_PARAM_TYPE_REAL32), control=True,
                signed=True)
            sets += 1
        for rid, msgs in self._exchange(live).items():
            bad = [m.text for m in msgs if m.get_type() == "STATUSTEXT"
                   and "settings invalid" in m.text]
            if bad:
                raise HilSetupError(f"{self.sc.path}: robot {rid} accepted every parameter but "
                                    f"not the configuration they make ({bad[0]!r}): check the "
                                    "scenario's environment, basis and controller together")
        self.configurations.append({
            "t_s": self.t_ms / 1000.0, "why": why, "robots": [r.rid for r in robots],
            "parameters": len(want), "param_sets": sets,
            "resent": max(0, sets - (len(want) + 1) * n_conf),
            "rounds": rounds,
            "wall_s": time.monotonic() - wall0})

    def _exchange(self, robots: Sequence[Robot]) -> dict[int, list[Any]]:
        """Flushes what is queued for ``robots`` followed by a TIMESYNC marker
        and waits until each has answered it (no SYSTEM_TIME: no simulated
        time passes).  Returns what each sent."""
        self.sync_marker += 1
        marker = self.sync_marker
        pending: dict[int, Robot] = {}
        for r in robots:
            if r.alive and r.radio is not None:
                self._send(r, self.mod.MAVLink_timesync_message(0, marker), control=True)
                r.radio.flush()
                pending[r.radio.master] = r
        return self._collect(pending, lambda m: m.get_type() == "TIMESYNC" and m.ts1 == marker,
                             f"configuration marker {marker}")

    def _received(self, r: Robot, name: str, m: Any) -> None:
        if name == "PARAM_VALUE" and m.param_id in SHADOW_PARAMS:
            r.pversion += 1

    def _configured(self) -> None:
        """The parameters in force on the nodes, from their echoes, for the
        shadow check; and whether they are the scenario's."""
        r = next((x for x in self.robots if x.alive and x.params), None)
        if r is not None:
            self._params_known(r)

    # ------------------------------------------------------------ requests
    def request_kill(self, robot: int) -> None:
        """Kills a robot's node at the start of the next tick."""
        self._check_robot(robot)
        self._queue("kill", robot)

    def request_revive(self, robot: int) -> None:
        """Starts a robot's node again (configured before it rejoins) at the
        start of the next tick."""
        self._check_robot(robot)
        self._queue("revive", robot)

    def request_sensory(self, a: Sequence[float]) -> None:
        """Changes the true phi (basis weights a) from the next tick on."""
        if self.field.a is None:
            raise ValueError(f"{self.sc.name}: the true phi is a light field "
                             "(sensory.lights), not basis weights: nothing to change")
        v = np.asarray(a, dtype=np.float64)
        m = self.params.m
        if v.shape != (m,) or not np.isfinite(v).all() or (v < self.params.a_min).any():
            raise ValueError(f"sensory a: expected {m} finite numbers, each >= a_min = "
                             f"{self.params.a_min} (Assumption 4.1), got {list(a)}")
        self._queue("sensory", v)

    def request_environment(self, polygon: Sequence[Sequence[float]]) -> None:
        """Changes the environment (every node's ENV_* by PARAM_SET, and the
        world's boundary) at the start of the next tick; the polygon must be
        convex and contain every live robot."""
        try:
            env = np.asarray(polygon, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError("environment: expected a list of [x, y] vertices") from None
        if env.ndim != 2 or env.shape[1] != 2 or not 3 <= env.shape[0] <= MAX_ENV_VERTS \
                or not np.isfinite(env).all():
            raise ValueError(f"environment: expected 3..{MAX_ENV_VERTS} finite [x, y] "
                             f"vertices, got {np.asarray(polygon).tolist()}")
        poly = Polygon(env)
        if not poly.is_valid or poly.area <= 0 or not scen.is_convex(env):
            raise ValueError(f"environment: expected a convex polygon with positive area, "
                             f"got {env.tolist()}")
        if abs(env).max() >= 16384.0:
            raise ValueError("environment: vertices beyond the nodes' +-16384 m range")
        if self.params.pitch > float(np.ptp(env, axis=0).min()):
            raise ValueError(f"environment: narrower than the grid pitch {self.params.pitch} m")
        outside = self._outside(env)
        if outside:
            raise ValueError(outside)
        self._queue("environment", env)

    def _outside(self, env: FArray) -> str:
        """Why ``env`` does not contain every live robot ('' if it does)."""
        from shapely.geometry import Point

        poly = Polygon(env)
        for r in self.robots:
            q = self.world.poses[r.rid - 1, :2]
            if (r.alive or r.starts == 0) and not poly.covers(Point(q)):
                return (f"environment: robot {r.rid} at ({q[0]:.3f}, {q[1]:.3f}) is outside the "
                        "new polygon (it must contain every live robot)")
        return ""

    def _check_robot(self, robot: int) -> None:
        if not isinstance(robot, int) or not 1 <= robot <= len(self.robots):
            raise ValueError(f"robot: expected 1..{len(self.robots)}, got {robot!r}")

    def _queue(self, kind: str, arg: Any) -> None:
        with self._req_lock:
            self._requests.append((kind, arg))

    def _apply_requests(self) -> None:
        with self._req_lock:
            reqs, self._requests = self._requests, []
        t_s = self.t_ms / 1000.0
        for kind, arg in reqs:
            rec: dict[str, Any] = {"t_s": t_s, "request": kind}
            if kind in ("kill", "revive"):
                rec["robot"] = arg
                self._fault(scen.Fault(arg, kind, t_s))
                ev = self.events[-1]
                ev["event"] = f"request_{kind}"
                rec["ignored"] = ev.get("ignored")
            elif kind == "sensory":
                self.field = TrueField(self.params, a=arg)
                self.light.truth = self.field
                self._truth_from_now()
                rec["a"] = arg.tolist()
                self.events.append({"t_s": t_s, "event": "request_sensory", "a": arg.tolist()})
            elif self._outside(arg):  # a robot moved out since the request
                rec["polygon"] = arg.tolist()
                rec["ignored"] = self._outside(arg)
                self.events.append({"t_s": t_s, "event": "request_environment",
                                    "polygon": arg.tolist(), "ignored": rec["ignored"]})
            else:
                n0 = len(self.configurations)
                self.params = replace(self.params, env=arg)
                want = node_params.environment_params(self.params.quantised().env)
                self.want = node_params.wanted(self.params.quantised(), self.cfg)
                self._configure([r for r in self.robots if r.alive], want, "environment")
                self.world.env = arg.copy()
                self.world.poly = Polygon(arg)
                self.field = replace(self.field, params=self.params)
                self.light.truth = self.field
                self._truth_from_now()
                self._configured()
                rec["polygon"] = arg.tolist()
                rec["configuration"] = self.configurations[n0:]
                self.events.append({"t_s": t_s, "event": "request_environment",
                                    "polygon": arg.tolist()})
            self.reconfigurations.append(rec)

    def _truth_from_now(self) -> None:
        """The true field in force from the next control step on."""
        start = max(0, -(-self.t_ms // self.period_ms) - 1)
        self.truth = [t for t in self.truth if t.start < start] + [Truth(start, self.field)]

    # ------------------------------------------------------------ io
    def _can(self, r: Robot, frame_id: int, data: bytes) -> None:
        r.bus.send_frame(frame_id, data)

    def _sensors(self, t_ms: int) -> None:
        poses = self.world.poses
        alive = [r.alive for r in self.robots]
        period = max(1, round(1000.0 / self.cfg.ir_rate_hz))
        if t_ms % period != 0:
            return
        for s in self.ir.observe(poses, alive):
            r = self.robots[s.observer]
            self._can(r, ID_IR_RB, frames.ir_range_bearing(s.sender + 1, s.range_m, s.bearing,
                                                           r.ir_seq))
        for i, r in enumerate(self.robots):
            if not r.alive:
                continue
            r.ir_seq += 1
            phi = self.light.read(poses[i, :2])
            self._can(r, ID_LIGHT, frames.light_phi(phi, r.phi_seq))
            r.phi_seq += 1

    def _node_frames(self, t_s: float) -> None:
        """Frames the nodes put on their buses this tick: motor commands to the
        motor boards, a-hat entries to the IR ring."""
        alive = [r.alive for r in self.robots]
        for i, r in enumerate(self.robots):
            for ident, data, _ext in r.bus.recv_frames():
                if ident == ID_MOTOR_CMD:
                    lw, rw, _seq, enable = frames.motor_cmd(data)
                    self.world.command(i, lw, rw, enable, t_s)
                    b = self.world.boards[i]
                    self._can(r, ID_MOTOR_ODOM, frames.motor_odom(b.measured_left,
                                                                  b.measured_right, r.odom_seq))
                    r.odom_seq += 1
                elif ident == ID_IR_AHAT_TX and r.alive:
                    for j in self.ir.in_range(self.world.poses, i, alive):
                        if not self.ir.relay_lost():
                            self.robots[j].bus.send_frame(ID_IR_AHAT_RX, data)

    def _tick_nodes(self, t_ms: int) -> None:
        """Pose and SYSTEM_TIME to every live node; waits for every answer."""
        fixes = self.camera.capture(t_ms, self.world.poses)
        for f in fixes:
            r = self.robots[f.robot]
            if not r.alive:
                continue
            n, e = ned.en_to_ned(f.x, f.y)
            self._send(r, self.mod.MAVLink_att_pos_mocap_message(
                f.t_us, ned.quat_from_heading(f.heading), n, e, 0.0))
        t_s = t_ms / 1000.0
        msgs = self._system_time(t_ms)
        for rid, got in msgs.items():
            r = self.robots[rid - 1]
            if r.pversion != r.shadow_pversion and self.shadow.params is not None:
                # the node's parameters changed (an operator's PARAM_SET, a
                # reconfiguration): its steps from now on are checked with them
                r.shadow_pversion = r.pversion
                # (a part-staged change raises: the old ones stay until it completes)
                with contextlib.suppress(KeyError, ValueError):
                    self.shadow.node_params(rid, params_from_node(r.params))
            self.shadow.feed(rid, got, t_s)
        self.shadow.flush()  # the tick's steps to the reference together

    def _params_known(self, r: Robot) -> None:
        p = params_from_node(r.params)
        self.shadow.params = p
        q = self.params.quantised()
        tol = 0.5 / 65536.0
        match = bool(
            p.m == q.m and p.env.shape == q.env.shape and np.allclose(p.env, q.env, atol=tol)
            and np.allclose(p.mu, q.mu, atol=tol) and np.allclose(p.sigma, q.sigma, atol=tol)
            and abs(p.gamma - q.gamma) < tol and abs(p.zeta - q.zeta) < tol
            and abs(p.a_min - q.a_min) < tol and abs(p.pitch - q.pitch) < tol
            and p.weighting == q.weighting and p.forget_shift == q.forget_shift
            and p.integration == q.integration
            and p.law == q.law and p.data_weight == q.data_weight)
        for other in self.robots:  # every configured node holds the same
            if other.alive and other.params:
                match = match and all(other.params.get(k) == v for k, v in self.want.items())
        self.node_params_match = match if self.node_params_match is not False else False
        self.period_ms = int(r.params.get(node_params.NODE_PERIOD_MS, self.cfg.node_period_ms))

    # ------------------------------------------------------------ run
    def run(self) -> HilResult:
        tick = self.cfg.tick_ms
        self.period_ms = self.cfg.node_period_ms
        wall0 = time.monotonic()
        end_ms = self.steps * self.period_ms
        prog = Progress("hil", end_ms // tick + 1, force=False) if self.progress_on else None
        faults = list(self.faults)
        k = 0
        try:
            for r in self.robots:
                self._start(r)
            # t = 0, before the first SYSTEM_TIME: every node gets the scenario's settings
            self._configure(self.robots, self.want, "start")
            self._configured()
            if self.node_params_match is False and self.require_params:
                raise HilSetupError(f"{self.sc.path}: the nodes' parameters after configuration "
                                    "are not the scenario's")
            pace0 = time.monotonic()
            while self.t_ms <= end_ms:
                t_ms = self.t_ms
                t_s = t_ms / 1000.0
                while faults and faults[0].at_s * 1000.0 <= t_ms + 1e-9:
                    self._fault(faults.pop(0))
                self.gcs_bridge.poll(self)  # ground-station commands (hil/lockstep/gcs_bridge.py)
                self._apply_requests()
                self._sensors(t_ms)
                for r in self.robots:
                    if r.alive:
                        r.bus.tick(t_s, tick / 1000.0)
                self._node_frames(t_s)
                self._tick_nodes(t_ms)
                self.tick_times.append(t_s)
                self.tick_poses.append(self.world.poses.copy())
                self.tick_alive.append([r.alive for r in self.robots])
                self.world.step(tick / 1000.0, t_s, [r.alive for r in self.robots])
                end_ms = self.steps * self.period_ms
                self.t_ms += tick
                k += 1
                if prog is not None:
                    prog(min(k, prog.total), prog.total)
                if self.pace is not None:  # at most pace x real time
                    ahead = self.t_ms / 1000.0 / self.pace - (time.monotonic() - pace0)
                    if ahead > 0:
                        time.sleep(ahead)
        finally:
            self._close_links()
        wall = time.monotonic() - wall0
        return self._finish(wall)

    # ------------------------------------------------------------ record
    def _swarm_run(self) -> tuple[SwarmSetup, SwarmRun, SwarmRun, npt.NDArray[np.bool_]]:
        """The run as coverage_loop's SwarmRun (one sample per control step,
        for the metrics; and one per tick, for the trajectory figure), and
        who was alive at each control step."""
        p = self.shadow.params or self.params.quantised()
        N, T, m = self.sc.n_robots, self.steps, p.m
        a0 = self.truth[0].field.a
        setup = SwarmSetup(params=p, a_true=np.full(m, np.nan) if a0 is None else a0,
                           start=self.tick_poses[0][:, :2], steps=T,
                           sensing_range=self.cfg.ir_range)
        poses = np.array(self.tick_poses)
        times = np.array(self.tick_times)

        alive_ticks = np.array(self.tick_alive, dtype=bool)

        def tick_at(t_s: float) -> int:
            return int(np.argmin(np.abs(times - t_s)))

        def pose_at(t_s: float) -> FArray:
            return np.asarray(poses[tick_at(t_s)][:, :2])

        positions = np.zeros((T + 1, N, 2))
        waypoints = np.zeros((T, N, 2))
        a_hat = np.full((T, N, m), p.a_min)
        neighbours: list[list[list[int]]] = [[[] for _ in range(N)] for _ in range(T)]
        have = np.zeros((T, N), dtype=bool)
        period = self.period_ms / 1000.0
        alive_steps = np.ones((T, N), dtype=bool)
        for j in range(T):
            positions[j] = pose_at((j + 1) * period)
            alive_steps[j] = alive_ticks[tick_at((j + 1) * period)]
        positions[T] = poses[-1][:, :2]
        for rec in self.shadow.records:
            j = round(rec.t_s / period) - 1
            if 0 <= j < T:
                i = rec.robot - 1
                waypoints[j, i] = rec.centroid
                a_hat[j, i] = rec.a_hat
                neighbours[j][i] = [v - 1 for v in rec.voronoi_ids]
                have[j, i] = True
        for i in range(N):  # steps without a record (robot down): hold the last
            for j in range(T):
                if not have[j, i]:
                    waypoints[j, i] = waypoints[j - 1, i] if j else positions[j, i]
                    a_hat[j, i] = a_hat[j - 1, i] if j else p.a_min
        sat = np.zeros(N, dtype=np.int64)
        for rec in self.shadow.records:
            sat[rec.robot - 1] = max(sat[rec.robot - 1], rec.sat_total)
        cells = []
        final = poses[-1][:, :2]
        alive = [r.alive for r in self.robots]
        for i in range(N):
            ids = self.ir.in_range(poses[-1], i, alive)
            poly: Polygon = ref.voronoi_cell(p, final[i], final[ids]).polygon
            cells.append(np.zeros((0, 2)) if poly.is_empty
                         else np.asarray(poly.exterior.coords)[:-1])
        # (the node's waypoint is its estimated centroid: the discrete step;
        # the integrated phi error needs Lambda, which the node does not send)
        run = SwarmRun(positions=positions, waypoints=waypoints, a_hat=a_hat,
                       mass=np.zeros((T, N)), centroids=waypoints,
                       phi_error=np.full((T, N), np.nan), cells=[cells], neighbours=neighbours,
                       saturations=sat, flags=[set() for _ in range(T)])
        traj = replace(run, positions=poses[:, :, :2])
        return setup, run, traj, alive_steps

    def _links(self, elapsed: float) -> dict[str, Any]:
        per_can = []
        tot: dict[str, float] = {}
        for r in self.robots:
            c = r.bus.counters.as_dict()
            per_can.append({"robot": r.rid, **c, "mean_load": r.bus.load(elapsed)})
            for k2, v in c.items():
                tot[k2] = max(tot.get(k2, 0.0), v) if k2 == "max_tick_load" else \
                    tot.get(k2, 0) + v
        reported = [{"robot": k2, **v} for k2, v in sorted(self.node_link_stats.items())]
        node_tot: dict[str, int] = {}
        for st in [*self.node_link_lives, *self.node_link_stats.values()]:
            for k2, v in st.items():
                if k2 != "time_usec":
                    node_tot[k2] = node_tot.get(k2, 0) + int(v)
        kinds = [e["event"] for e in self.events if not e.get("ignored")]
        return {
            "radio": {"messages_sent_by_type": dict(sorted(self.sent_by_type.items())),
                      "messages_received_by_type": dict(sorted(self.recv_by_type.items())),
                      "dropped_by_type": dict(sorted(self.dropped_by_type.items())),
                      "corrupted_by_type": dict(sorted(self.corrupted_by_type.items())),
                      **self._radio_totals()},
            "camera": {"poses_sent": self.camera.sent, "poses_dropped": self.camera.dropped,
                       "latency_ms": self.cfg.camera_latency_ms},
            "ir": {"sightings": self.ir.sightings, "lost": self.ir.lost,
                   "ahat_relayed": self.ir.relayed, "ahat_relays_lost": self.ir.relays_lost},
            "light": {"readings": self.light.readings, "noise": self.cfg.light_noise},
            "can": {"bitrate": self.cfg.can_bitrate, "log": self.can_log_path.name,
                    **tot, "per_robot": per_can},
            # the nodes' own counters (COVCTL_LINK_STATS): the last report of
            # each node now running, and totals over every node life
            "node_reported": reported,
            "node_reported_total": node_tot,
            "injected": {
                **{k2: getattr(self.cfg, k2) for k2 in (
                    "radio_loss", "radio_bit_error", "can_loss", "ir_loss", "camera_dropout",
                    "camera_noise", "camera_heading_noise", "camera_latency_ms",
                    "ir_range_noise", "ir_bearing_noise", "actuator_noise", "light_noise")},
                "command_line": self.injected,
                "node_faults": {k2: kinds.count(k2) for k2 in sorted(set(kinds))},
            },
            "udp": {"endpoint": ", ".join(f"{h}:{pt}" for h, pt in self.udp_addrs) or None,
                    "endpoints": [{"endpoint": f"{h}:{pt}", "datagrams_sent": n}
                                  for (h, pt), n in self.udp_sent_to.items()],
                    "datagrams_sent": self.udp_sent, "errors": self.udp_errors},
        }

    def _radio_totals(self) -> dict[str, int]:
        return dict(self.radio_totals)

    def _finish(self, wall: float) -> HilResult:
        sim_time = self.tick_times[-1] if self.tick_times else 0.0
        setup, run, traj, alive = self._swarm_run()
        metrics = compute(setup, run, self.metric_stride, truth=self.truth, alive=alive)
        m_block = summary_block(metrics)
        final = np.asarray(self.tick_poses[-1])[:, :2][np.asarray(self.tick_alive[-1], dtype=bool)]
        m_block.update(peak_grouping(self.field, final))
        if self.field.a is None:
            m_block["param_error_note"] = (
                "not defined: the true phi is a light field (sensory.lights, inverse-square "
                "fall-off), which no basis weight vector a represents; the true centroids are "
                "grid sums of the light field over the true Voronoi cells")
        m_block.update({
            "wall_time_s": wall,
            "real_time_factor": sim_time / wall if wall > 0 else None,
            "saturations_total": int(run.saturations.sum()),
            "wheel_saturations": self.world.saturated,
            "boundary_hits": self.world.boundary_hits,
            "node_steps": len(self.shadow.records),
        })
        sh = self.shadow.summary()
        unscheduled = [c for c in self.crashes if not c.scheduled]
        p = setup.params
        last_a: dict[int, FArray] = {}
        for rec in self.shadow.records:
            last_a[rec.robot] = rec.a_hat
        summary: dict[str, Any] = {
            "scenario": self.sc.name,
            "algorithm": "coverage",
            "thesis_section": self.sc.thesis_section,
            "seed": self.seed,
            "steps": self.steps,
            "target": self.target,
            "sim_time_s": sim_time,
            "tick_ms": self.cfg.tick_ms,
            "environment": {"polygons": [self.sc.params.env.tolist()],
                            **({"final_polygons": [self.params.env.tolist()]}
                               if not np.array_equal(self.params.env, self.sc.params.env)
                               else {})},
            "sensory": self._sensory_block(),
            "basis": {"centers": p.mu.tolist(), "sigma": p.sigma.tolist()},
            "node_params_match_scenario": self.node_params_match,
            "configuration": self._configuration_block(),
            "reconfigurations": self.reconfigurations,
            "robots": [
                {"id": r.rid, "alive": r.alive,
                 "final_pose": self.world.poses[r.rid - 1, :2].tolist(),
                 "final_heading": float(self.world.poses[r.rid - 1, 2]),
                 "final_a_hat": last_a[r.rid].tolist() if r.rid in last_a else None,
                 "starts": r.starts,
                 "steps": sum(1 for x in self.shadow.records if x.robot == r.rid)}
                for r in self.robots
            ],
            "metrics": m_block,
            "reference_check": {**sh, "passed": bool(sh["passed"])},
            "nodes": {
                "binary": str(self.sup.binary),
                "target": self.target,
                "instructions_per_step": self.instruction_block(self.period_ms),
                "stack": self.stack_block(),
                "events": self.events,
                "crashes": [c.as_dict() for c in unscheduled],
                "stopped": [c.as_dict() for c in self.crashes if c.scheduled]
                + [c.as_dict() for c in self.sup.reports if c.scheduled],
            },
            "faults": [f.__dict__ for f in self.faults],
            "links": self._links(sim_time),
        }
        write_summary(self.out, summary)
        self.write_instructions(self.out / "instructions.csv")
        self._series(setup, run, metrics)
        title = f"{self.sc.name}: HIL, {len(self.robots)} nodes, {self.steps} steps, " \
                f"seed {self.seed}"
        trajectories(setup, traj, self.out / "trajectories.png", title, field=self.field)
        metric_figures({"firmware (HIL)": metrics}, self.out)
        if metrics.cost is not None:
            cost_figure((metrics.t + 1) * self.period_ms / 1000.0, metrics.cost, self.events,
                        self.out / "cost.png", f"{title}: coverage cost")
        code = 0 if summary["reference_check"]["passed"] and not unscheduled \
            and not overruns(summary) else 1
        return HilResult(summary, self.out, code)

    def _sensory_block(self) -> dict[str, Any]:
        f0 = self.truth[0].field
        if f0.a is None:
            block: dict[str, Any] = {
                "model": "point lights: phi(q) = sum_k intensity_k / (|q - (x_k, y_k)|^2 "
                         "+ height_k^2)",
                "lights": [lt.__dict__ for lt in f0.lights]}
        else:
            block = {"centers": self.sc.params.mu.tolist(),
                     "sigma": self.sc.params.sigma.tolist(), "a": f0.a.tolist()}
        block["noise"] = self.cfg.light_noise
        changes = [{"from_step": t.start, "a": t.field.a.tolist()} for t in self.truth[1:]
                   if t.field.a is not None and t.field.a is not f0.a]
        if changes:
            block["changes"] = changes
        return block

    def _configuration_block(self) -> dict[str, Any]:
        c = self.configurations
        return {
            "rounds_max": max((x["rounds"] for x in c), default=0),
            "param_sets": sum(x["param_sets"] for x in c),
            "resent": sum(x["resent"] for x in c),
            "wall_s": sum(x["wall_s"] for x in c),
            "simulated_s": 0.0,  # configuration happens between ticks: no simulated time
            "ticks": 0,
            "log": c,
        }

    def _series(self, setup: SwarmSetup, run: SwarmRun, m: CoverageMetrics) -> None:
        cols: dict[str, Any] = {
            "step": m.t, "t_s": (m.t + 1) * self.period_ms / 1000.0,
            "true_centroid_dist_m": m.true_centroid_dist,
            "est_centroid_dist_m": m.est_centroid_dist, "param_error": m.param_error,
            "param_error_rel": m.param_error_rel,
            "disagreement": m.disagreement}
        if m.cost is not None:
            cols["cost_H"] = m.cost
        write_csv(self.out / "timeseries.csv", cols)
        devs = self.shadow.deviations
        if devs:
            write_csv(self.out / "shadow.csv", {
                "robot": np.array([d.robot for d in devs]),
                "step": np.array([d.step for d in devs]),
                "t_s": np.array([d.t_s for d in devs]),
                "centroid_dev_m": np.array([d.centroid_m for d in devs]),
                "a_hat_rel": np.array([d.a_hat_rel for d in devs]),
                "a_hat_abs": np.array([d.a_hat_abs for d in devs]),
                "area_rel": np.array([d.area_rel for d in devs]),
                "n_nb": np.array([d.n_nb for d in devs]),
                "passed": np.array([d.passed for d in devs], dtype=np.float64)})
        np.savez_compressed(self.out / "timeseries.npz", tick_t_s=np.array(self.tick_times),
                            tick_poses=np.array(self.tick_poses), step_positions=run.positions,
                            step_waypoints=run.waypoints, step_a_hat=run.a_hat,
                            a_true=setup.a_true, cost_step=m.t,
                            cost_H=m.cost if m.cost is not None else np.zeros(0))


def print_summary(s: dict[str, Any], out: Path) -> None:
    mt = s["metrics"]
    rc = s["reference_check"]
    ln = s["links"]
    alive = sum(1 for r in s["robots"] if r["alive"])
    print(f"scenario {s['scenario']} (thesis {s['thesis_section']}), seed {s['seed']}, "
          f"{s['steps']} control steps, {s['sim_time_s']:.2f} s simulated")
    print(f"  nodes                 {len(s['robots'])} started, {alive} alive at the end, "
          f"{len(s['nodes']['crashes'])} crashed, {len(s['nodes']['events'])} fault events")
    print(f"  real-time factor      {mt['real_time_factor']:.1f} x "
          f"(wall {mt['wall_time_s']:.1f} s, target {s['target']})")
    print_instructions(s)
    print(f"  dist. to true centr.  {mt['true_centroid_dist_initial_m']:.4f} -> "
          f"{mt['true_centroid_dist_final_m']:.4f} m")
    print(f"  dist. to est. centr.  {mt['est_centroid_dist_initial_m']:.4f} -> "
          f"{mt['est_centroid_dist_final_m']:.4f} m")
    pe0 = mt["param_error_initial"]
    if pe0 is None or pe0 != pe0:
        print("  parameter error       not defined (the true phi is a light field)")
    else:
        print(f"  parameter error       {mt['param_error_initial']:.2f} -> "
              f"{mt['param_error_final']:.2f} (relative {mt['param_error_rel_initial']:.4f} -> "
              f"{mt['param_error_rel_final']:.4f})")
    if "cost_initial" in mt:
        print(f"  coverage cost H       {mt['cost_initial']:.4g} -> {mt['cost_final']:.4g}")
    if mt.get("peak_fraction") == mt.get("peak_fraction"):
        print(f"  near the peaks        {mt['peak_fraction']:.2f} of the robots within 0.6 m "
              f"(uniform spread: {mt['peak_fraction_uniform']:.2f})")
    cf = s["configuration"]
    print(f"  configuration         {cf['param_sets']} PARAM_SETs ({cf['resent']} resent), "
          f"at most {cf['rounds_max']} rounds, {cf['wall_s']:.2f} s wall, 0 simulated")

    def v(key: str) -> float:
        x = rc[key]["value"]
        return float("nan") if x is None else float(x)

    print(f"  shadow check          {rc['steps_compared']} steps of {rc['nodes_compared']} "
          f"nodes; max centroid dev {v('max_centroid_dev_m') * 1e3:.4f} mm, a-hat rel "
          f"{v('max_a_hat_rel'):.2e}, area rel {v('max_area_rel'):.2e}; "
          f"{rc['failures']} failures -> {'PASSED' if rc['passed'] else 'FAILED'}")
    c = ln["can"]
    print(f"  CAN                   {int(c['to_node'])} frames to nodes, {int(c['from_node'])} "
          f"from, {int(c['dropped'])} dropped, {int(c['bad_from_node'])} bad; peak tick load "
          f"{c['max_tick_load'] * 100:.0f} %")
    cam = ln["camera"]
    print(f"  camera / IR           {cam['poses_sent']} poses ({cam['poses_dropped']} dropped), "
          f"{ln['ir']['sightings']} IR sightings; UDP {ln['udp']['datagrams_sent']} datagrams "
          f"to {ln['udp']['endpoint']}")
    print_crashes(s)
    print(f"  run directory         {out}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hil.hil_run",
                                 description="SwarmBot HIL run: node processes in lockstep")
    add_run_arguments(ap, scenario="swarmbot-sim16", binary=NODE_BINARY, steps_help="control steps",
                      inject_example="radio_loss=0.05, camera_dropout=0.1")
    ap.add_argument("--pace", type=float, default=None, metavar="X",
                    help="hold simulated time to at most X x wall time (1 = real time); "
                    "default: as fast as the nodes go")
    ap.add_argument("--metric-stride", type=int, default=5)
    args = ap.parse_args(argv)
    try:
        sc = scen.with_hil_overrides(scen.load_coverage(args.scenario), args.inject)
    except scen.ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if sc.params.mode == Mode.CONTINUOUS:
        print(f"error: {sc.name}: controller.mode = \"continuous\" (thesis Sec. 4.8's "
              "continuous-time controller): the SwarmBot node runs the discrete Algorithm 1 "
              f"(Sec. 5.2); run it on the core with make demo SCENARIO={sc.name}",
              file=sys.stderr)
        return 2
    if sc.params.law == Law.LEAST_SQUARES:
        print(f"error: {sc.name}: controller.law = \"least_squares\": the SwarmBot node is "
              "built without the least-squares law (COV_WITH_LEAST_SQUARES=0 in mk/node.mk: its "
              "solve does not fit the Cortex-M3 stack); make demo runs it on the core",
              file=sys.stderr)
        return 2
    if args.pace is not None and not (math.isfinite(args.pace) and args.pace > 0):
        print(f"error: --pace: expected a number > 0, got {args.pace}", file=sys.stderr)
        return 2
    if args.metric_stride < 1:
        print(f"error: --metric-stride: expected >= 1, got {args.metric_stride}", file=sys.stderr)
        return 2
    try:
        o = run_options(args, sc.name, sc.n_robots, sc.seed, sc.steps)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    try:
        run = HilRun(sc, o.out, o.seed, o.steps, binary=o.binary or NODE_BINARY,
                     faults=args.fault, udp=o.udp, progress=not args.no_progress,
                     metric_stride=args.metric_stride, pace=args.pace, injected=args.inject,
                     target=o.target, can_log=o.can_log)
    except (TargetError, FileNotFoundError) as e:
        print(f"error: {sc.name} on target {o.target}: {e}", file=sys.stderr)
        return 2
    run.gcs_bridge.key = o.gcs_key
    try:
        res = run.run()
    except HilSetupError as e:
        print(f"error: {e}" + (f" (target {o.target})" if o.target != "host" else ""),
              file=sys.stderr)
        return 2
    print_summary(res.summary, o.out)
    return res.exit_code

if __name__ == "__main__":
    os.environ.setdefault("MAVLINK20", "1")
    sys.exit(main())
