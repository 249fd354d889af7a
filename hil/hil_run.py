"""``make hil``: the SwarmBot swarm of a scenario as real node processes (the
host build of the firmware) in lockstep with an emulated world.

The harness owns simulated time.  Each tick (``hil.tick_ms``, 20 ms: the
overhead camera's 50 Hz):

1. scheduled faults (node kill, revive, signal) take effect;
2. the IR ring (range and bearing of the live neighbours within IR range,
   with noise) and the light sensor (the simulated phi, noiseless as in
   thesis Sec. 5.3.1) put their frames on each robot's CAN bus at
   ``hil.ir_rate_hz``; the buses run one tick in arbitration order at their
   bit rate (hil/link_can.py): the node gets what fits, the harness gets the
   node's MOTOR_CMD (answered with MOTOR_ODOM) and IR_AHAT_TX frames (relayed
   by IR as IR_AHAT_RX to the robots in range);
3. each node's radio pty gets the overhead-camera pose (ATT_POS_MOCAP, with
   noise, latency and dropout) and SYSTEM_TIME; the harness waits until
   every node has answered the tick, decodes its telemetry, runs the shadow
   check (hil/shadow.py) and forwards everything to the UDP MAVLink endpoint
   (udpout 127.0.0.1:14550, one system id per robot);
4. the unicycle bodies move for one tick under the wheel speeds the motor
   boards were given (limits and actuator noise, hil/world_unicycle.py).

Every random draw is seeded from the run's seed: the same seed gives the
same run.  The run directory (../shared/DESIGN.md) gets summary.json,
timeseries.csv/.npz, shadow.csv, mavlink.tlog, can.asc and PNG figures.
"""

from __future__ import annotations

import argparse
import math
import os
import select
import signal
import socket
import struct
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import can
import numpy as np
import numpy.typing as npt
from shapely.geometry import Polygon

from hil import scenario as scen
from hil import swarmbot_frames as frames
from hil.coverage_figures import metric_figures, trajectories
from hil.coverage_loop import SwarmRun, SwarmSetup
from hil.coverage_metrics import CoverageMetrics, compute
from hil.link_can import EmulatedCanBus
from hil.link_serial import PtyLink
from hil.progress import Progress
from hil.protocol import mavlink_dialect, ned
from hil.reference import coverage as ref
from hil.run_record import write_csv, write_summary
from hil.sensor_camera import OverheadCamera
from hil.sensor_ir import IrRing
from hil.shadow import ShadowCheck, params_from_node
from hil.supervisor import NODE_BINARY, NodeReport, Supervisor
from hil.world_unicycle import UnicycleWorld

FArray = npt.NDArray[np.float64]
UDP_DEFAULT = ("127.0.0.1", 14550)
TLOG_EPOCH_US = 1_800_000_000 * 1_000_000  # tlog timestamps: a fixed epoch + simulated time
ACK_TIMEOUT_S = 10.0
ID_MOTOR_CMD = 0x100
ID_MOTOR_ODOM = 0x101
ID_IR_RB = 0x200
ID_IR_AHAT_RX = 0x210
ID_IR_AHAT_TX = 0x220
ID_LIGHT = 0x300


class HilSetupError(RuntimeError):
    """The run cannot be set up (e.g. the nodes' parameters are not the
    scenario's: configuring nodes by PARAM_SET is not implemented yet)."""


@dataclass
class Robot:
    """One robot's harness-side state."""

    rid: int  # robot id = MAVLink system id
    bus: EmulatedCanBus
    radio: PtyLink | None = None
    alive: bool = False
    params: dict[str, float] = field(default_factory=dict)
    ir_seq: int = 0
    phi_seq: int = 0
    odom_seq: int = 0
    starts: int = 0


@dataclass
class HilResult:
    summary: dict[str, Any]
    out: Path
    exit_code: int


class Tlog:
    """MAVLink traffic both ways, as pymavlink's .tlog (big-endian us + frame)."""

    def __init__(self, path: Path) -> None:
        self.fh = path.open("wb")

    def add(self, t_us: int, buf: bytes) -> None:
        self.fh.write(struct.pack(">Q", TLOG_EPOCH_US + t_us) + buf)

    def close(self) -> None:
        self.fh.close()


class HilRun:
    def __init__(self, sc: scen.CoverageScenario, out: Path, seed: int, steps: int, *,
                 binary: Path = NODE_BINARY, extra_args: dict[int, Sequence[str]] | None = None,
                 faults: Sequence[scen.Fault] = (), udp: tuple[str, int] | None = UDP_DEFAULT,
                 progress: bool = True, metric_stride: int = 5,
                 require_params: bool = True) -> None:
        if sc.a_true is None:
            raise ValueError(f"{sc.path}: the HIL needs a known true phi (sensory.a)")
        self.sc = sc
        self.cfg = sc.hil
        self.out = out
        self.seed = seed
        self.steps = steps
        self.a_true: FArray = sc.a_true
        self.metric_stride = max(1, metric_stride)
        self.require_params = require_params
        self.faults = sorted([*sc.hil.faults, *faults], key=lambda f: (f.at_s, f.robot))
        self.progress_on = progress
        out.mkdir(parents=True, exist_ok=True)
        self.mod = mavlink_dialect.load()
        self.gcs = mavlink_dialect.mavlink(255, 190)
        self.sup = Supervisor(out, binary=binary, extra_args=dict(extra_args or {}))
        n = sc.n_robots
        start = sc.start_positions(seed)
        rng = np.random.default_rng([seed, 0x4EAD])
        headings = rng.uniform(-math.pi, math.pi, n)
        self.world = UnicycleWorld(env=sc.params.env, poses=np.column_stack([start, headings]),
                                   wheel_max=self.cfg.wheel_max,
                                   actuator_noise=self.cfg.actuator_noise, seed=seed)
        self.camera = OverheadCamera(self.cfg.camera_noise, self.cfg.camera_heading_noise,
                                     self.cfg.camera_latency_ms, self.cfg.camera_dropout, seed)
        self.ir = IrRing(self.cfg.ir_range, self.cfg.ir_range_noise, self.cfg.ir_bearing_noise,
                         self.cfg.ir_loss, seed)
        self.can_log_path = out / "can.asc"
        self.can_log = can.ASCWriter(str(self.can_log_path))
        self.tlog = Tlog(out / "mavlink.tlog")
        self.udp_addr = udp
        self.udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM) if udp else None
        self.udp_sent = 0
        self.udp_errors = 0
        self.robots = [Robot(i + 1, EmulatedCanBus(i + 1, self.cfg.can_bitrate,
                                                   loss=self.cfg.can_loss, seed=seed,
                                                   listener=self.can_log)) for i in range(n)]
        self.node_link_stats: dict[int, dict[str, Any]] = {}
        self.shadow = ShadowCheck()
        self.events: list[dict[str, Any]] = []
        self.crashes: list[NodeReport] = []
        self.tick_poses: list[FArray] = []
        self.tick_times: list[float] = []
        self.t_ms = 0
        self.node_params_match: bool | None = None
        self.sent_by_type: dict[str, int] = {}
        self.recv_by_type: dict[str, int] = {}
        self.radio_totals: dict[str, int] = {}

    # ------------------------------------------------------------ nodes
    def _start(self, r: Robot) -> None:
        r.radio = PtyLink(r.rid, loss=self.cfg.radio_loss, bit_error=self.cfg.radio_bit_error,
                          seed=self.seed + 1000 * r.starts)
        r.bus.connect()
        self.sup.start(r.rid, r.radio.slave, r.bus.node_fd)
        r.radio.close_slave()
        r.bus.release_node_end()
        r.alive = True
        r.starts += 1
        # the node's parameters, for the shadow check (answered within the first tick)
        self._send(r, self.mod.MAVLink_param_request_list_message(r.rid, 1), control=True)

    def _down(self, r: Robot) -> None:
        r.alive = False
        self._close_radio(r)
        r.bus.disconnect()
        self.world.stop(r.rid - 1)

    def _crashed(self, rep: NodeReport) -> None:
        r = self.robots[rep.robot - 1]
        self._down(r)
        self.crashes.append(rep)
        self.events.append({"t_s": rep.t_s, "robot": rep.robot, "event": "crash",
                            "returncode": rep.returncode, "signal": rep.signal})
        if self.progress_on:
            sys.stderr.write("\n" + rep.describe() + "\n")

    def _fault(self, f: scen.Fault) -> None:
        r = self.robots[f.robot - 1]
        t_s = self.t_ms / 1000.0
        ev: dict[str, Any] = {"t_s": t_s, "robot": f.robot, "event": f.action}
        if f.action == "kill" and r.alive:
            self.sup.kill(r.rid, t_s)
            self._down(r)
        elif f.action == "revive" and not r.alive:
            self._start(r)
        elif f.action == "signal" and r.alive:
            ev["signal"] = f.signal
            self.sup.signal(r.rid, int(getattr(signal, f.signal)))
        else:
            ev["ignored"] = "robot already " + ("up" if r.alive else "down")
        self.events.append(ev)

    # ------------------------------------------------------------ io
    def _send(self, r: Robot, msg: Any, control: bool = False) -> None:
        """One message to a node; injected radio faults spare the lockstep
        harness's control messages (SYSTEM_TIME is the simulator's clock, the
        parameter request is the shadow check's, neither the radio's)."""
        assert r.radio is not None
        buf = bytes(msg.pack(self.gcs))
        sent = r.radio.queue(buf, faults=not control)
        name = msg.get_type()
        self.sent_by_type[name] = self.sent_by_type.get(name, 0) + 1
        if sent is not None:
            self.tlog.add(self.t_ms * 1000, sent)

    def _can(self, r: Robot, frame_id: int, data: bytes) -> None:
        r.bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))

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
            phi = float(ref.phi_hat(self.sc.params, self.a_true, poses[i, :2])[0])
            self._can(r, ID_LIGHT, frames.light_phi(phi, r.phi_seq))
            r.phi_seq += 1

    def _node_frames(self, t_s: float) -> None:
        """Frames the nodes put on their buses this tick: motor commands to the
        motor boards, a-hat entries to the IR ring."""
        alive = [r.alive for r in self.robots]
        for i, r in enumerate(self.robots):
            while True:
                msg = r.bus.recv(0.0)
                if msg is None:
                    break
                if msg.arbitration_id == ID_MOTOR_CMD:
                    lw, rw, _seq, enable = frames.motor_cmd(bytes(msg.data))
                    self.world.command(i, lw, rw, enable, t_s)
                    b = self.world.boards[i]
                    self._can(r, ID_MOTOR_ODOM, frames.motor_odom(b.measured_left,
                                                                  b.measured_right, r.odom_seq))
                    r.odom_seq += 1
                elif msg.arbitration_id == ID_IR_AHAT_TX and r.alive:
                    for j in self.ir.in_range(self.world.poses, i, alive):
                        if not self.ir.relay_lost():
                            self._can(self.robots[j], ID_IR_AHAT_RX, bytes(msg.data))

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
        pending: dict[int, Robot] = {}
        for r in self.robots:
            if r.alive and r.radio is not None:
                self._send(r, self.mod.MAVLink_system_time_message(0, t_ms), control=True)
                r.radio.flush()
                pending[r.radio.master] = r
        msgs: dict[int, list[Any]] = {r.rid: [] for r in pending.values()}
        deadline = time.monotonic() + ACK_TIMEOUT_S
        t_s = t_ms / 1000.0
        while pending:
            ready, _, _ = select.select(list(pending), [], [], 0.2)
            for fd in ready:
                r = pending[fd]
                assert r.radio is not None
                got = r.radio.read()
                msgs[r.rid] += got
                if any(m.get_type() == "SYSTEM_TIME" and m.time_boot_ms == t_ms for m in got):
                    del pending[fd]
            for rep in self.sup.poll(t_s):
                self._crashed(rep)
                pending = {fd: r for fd, r in pending.items() if r.rid != rep.robot}
            if pending and time.monotonic() > deadline:
                for r in list(pending.values()):
                    hung = self.sup.kill(r.rid, t_s, scheduled=False)
                    if hung is not None:
                        hung.output += f"\n(harness: tick {t_ms} ms not answered within " \
                                       f"{ACK_TIMEOUT_S} s; killed)"
                        self._crashed(hung)
                pending = {}
        for rid, got in msgs.items():
            r = self.robots[rid - 1]
            for m in got:
                buf = bytes(m.get_msgbuf())
                self.tlog.add(t_ms * 1000, buf)
                name = m.get_type()
                self.recv_by_type[name] = self.recv_by_type.get(name, 0) + 1
                if self.udp is not None and self.udp_addr is not None:
                    try:
                        self.udp.sendto(buf, self.udp_addr)
                        self.udp_sent += 1
                    except OSError:
                        self.udp_errors += 1
                if name == "COVCTL_LINK_STATS":
                    self.node_link_stats[rid] = {
                        k2: v for k2, v in m.to_dict().items() if k2 != "mavpackettype"}
                if name == "PARAM_VALUE":
                    r.params[m.param_id] = float(m.param_value)
            if self.shadow.params is None and len(r.params) >= 20 and "BAS_S0" in r.params:
                self._params_known(r)
            self.shadow.feed(rid, got, t_s)

    def _params_known(self, r: Robot) -> None:
        p = params_from_node(r.params)
        self.shadow.params = p
        q = self.sc.params.quantised()
        self.node_params_match = bool(
            p.m == q.m and p.env.shape == q.env.shape and np.allclose(p.env, q.env, atol=1e-4)
            and np.allclose(p.mu, q.mu, atol=1e-4) and np.allclose(p.sigma, q.sigma, atol=1e-4)
            and abs(p.gamma - q.gamma) < 1e-4 and abs(p.zeta - q.zeta) < 1e-4
            and abs(p.a_min - q.a_min) < 1e-4 and abs(p.pitch - q.pitch) < 1e-4
            and p.weighting == q.weighting)
        self.period_ms = int(r.params.get("NODE_PERIOD_MS", 500))

    # ------------------------------------------------------------ run
    def run(self) -> HilResult:
        tick = self.cfg.tick_ms
        self.period_ms = 500
        wall0 = time.monotonic()
        for r in self.robots:
            self._start(r)
        end_ms = self.steps * self.period_ms
        prog = Progress("hil", end_ms // tick + 1, force=False) if self.progress_on else None
        faults = list(self.faults)
        k = 0
        try:
            while self.t_ms <= end_ms:
                t_ms = self.t_ms
                t_s = t_ms / 1000.0
                while faults and faults[0].at_s * 1000.0 <= t_ms + 1e-9:
                    self._fault(faults.pop(0))
                self._sensors(t_ms)
                for r in self.robots:
                    if r.alive:
                        r.bus.tick(t_s, tick / 1000.0)
                self._node_frames(t_s)
                self._tick_nodes(t_ms)
                if k == 0 and self.node_params_match is False and self.require_params:
                    raise HilSetupError(
                        f"{self.sc.path}: the nodes run the firmware's default coverage "
                        "parameters (Sec. 5.3.1), which are not this scenario's; setting "
                        "them by PARAM_SET is not implemented")
                self.tick_times.append(t_s)
                self.tick_poses.append(self.world.poses.copy())
                self.world.step(tick / 1000.0, t_s, [r.alive for r in self.robots])
                end_ms = self.steps * self.period_ms
                self.t_ms += tick
                k += 1
                if prog is not None:
                    prog(min(k, prog.total), prog.total)
        finally:
            for r in self.robots:
                self._close_radio(r)
            self.sup.stop_all()
            for r in self.robots:
                r.bus.shutdown()
            self.can_log.stop()
            self.tlog.close()
            if self.udp is not None:
                self.udp.close()
        wall = time.monotonic() - wall0
        return self._finish(wall)

    # ------------------------------------------------------------ record
    def _swarm_run(self) -> tuple[SwarmSetup, SwarmRun, SwarmRun]:
        """The run as coverage_loop's SwarmRun (one sample per control step,
        for the metrics; and one per tick, for the trajectory figure)."""
        p = self.shadow.params or self.sc.params.quantised()
        N, T, m = self.sc.n_robots, self.steps, p.m
        setup = SwarmSetup(params=p, a_true=self.a_true, start=self.tick_poses[0][:, :2],
                           steps=T, sensing_range=self.cfg.ir_range)
        poses = np.array(self.tick_poses)
        times = np.array(self.tick_times)

        def pose_at(t_s: float) -> FArray:
            return np.asarray(poses[int(np.argmin(np.abs(times - t_s)))][:, :2])

        positions = np.zeros((T + 1, N, 2))
        waypoints = np.zeros((T, N, 2))
        a_hat = np.full((T, N, m), p.a_min)
        neighbours: list[list[list[int]]] = [[[] for _ in range(N)] for _ in range(T)]
        have = np.zeros((T, N), dtype=bool)
        period = self.period_ms / 1000.0
        for j in range(T):
            positions[j] = pose_at((j + 1) * period)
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
        run = SwarmRun(positions=positions, waypoints=waypoints, a_hat=a_hat,
                       mass=np.zeros((T, N)), cells=[cells], neighbours=neighbours,
                       saturations=sat, flags=[set() for _ in range(T)])
        traj = replace(run, positions=poses[:, :, :2])
        return setup, run, traj

    def _links(self, elapsed: float) -> dict[str, Any]:
        per_can = []
        tot: dict[str, float] = {}
        for r in self.robots:
            c = r.bus.counters.as_dict()
            per_can.append({"robot": r.rid, **c, "mean_load": r.bus.load(elapsed)})
            for k2, v in c.items():
                tot[k2] = max(tot.get(k2, 0.0), v) if k2 == "max_tick_load" else \
                    tot.get(k2, 0) + v
        return {
            "radio": {"messages_sent_by_type": dict(sorted(self.sent_by_type.items())),
                      "messages_received_by_type": dict(sorted(self.recv_by_type.items())),
                      **self._radio_totals()},
            "camera": {"poses_sent": self.camera.sent, "poses_dropped": self.camera.dropped,
                       "latency_ms": self.cfg.camera_latency_ms},
            "ir": {"sightings": self.ir.sightings, "lost": self.ir.lost},
            "can": {"bitrate": self.cfg.can_bitrate, "log": self.can_log_path.name,
                    **tot, "per_robot": per_can},
            "node_reported": [{"robot": k2, **v} for k2, v in
                              sorted(self.node_link_stats.items())],
            "injected": {"radio_loss": self.cfg.radio_loss,
                         "radio_bit_error": self.cfg.radio_bit_error,
                         "can_loss": self.cfg.can_loss, "ir_loss": self.cfg.ir_loss,
                         "camera_dropout": self.cfg.camera_dropout},
            "udp": {"endpoint": f"{self.udp_addr[0]}:{self.udp_addr[1]}" if self.udp_addr
                    else None, "datagrams_sent": self.udp_sent, "errors": self.udp_errors},
        }

    def _radio_totals(self) -> dict[str, int]:
        return dict(self.radio_totals)

    def _close_radio(self, r: Robot) -> None:
        if r.radio is not None:
            for k2, v in r.radio.counters.as_dict().items():
                self.radio_totals[k2] = self.radio_totals.get(k2, 0) + v
            r.radio.close()
            r.radio = None

    def _finish(self, wall: float) -> HilResult:
        sim_time = self.tick_times[-1] if self.tick_times else 0.0
        setup, run, traj = self._swarm_run()
        metrics = compute(setup, run, self.metric_stride)
        m_block = _metric_block(metrics)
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
            "sim_time_s": sim_time,
            "tick_ms": self.cfg.tick_ms,
            "environment": {"polygons": [self.sc.params.env.tolist()]},
            "sensory": {"centers": self.sc.params.mu.tolist(),
                        "sigma": self.sc.params.sigma.tolist(), "a": self.a_true.tolist()},
            "basis": {"centers": p.mu.tolist(), "sigma": p.sigma.tolist()},
            "node_params_match_scenario": self.node_params_match,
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
                "events": self.events,
                "crashes": [c.as_dict() for c in unscheduled],
                "stopped": [c.as_dict() for c in self.crashes if c.scheduled]
                + [c.as_dict() for c in self.sup.reports if c.scheduled],
            },
            "faults": [f.__dict__ for f in self.faults],
            "links": self._links(sim_time),
        }
        write_summary(self.out, summary)
        self._series(setup, run, metrics)
        title = f"{self.sc.name}: HIL, {len(self.robots)} nodes, {self.steps} steps, " \
                f"seed {self.seed}"
        trajectories(setup, traj, self.out / "trajectories.png", title)
        metric_figures({"firmware (HIL)": metrics}, self.out)
        code = 0 if summary["reference_check"]["passed"] and not unscheduled else 1
        return HilResult(summary, self.out, code)

    def _series(self, setup: SwarmSetup, run: SwarmRun, m: CoverageMetrics) -> None:
        write_csv(self.out / "timeseries.csv", {
            "step": m.t, "true_centroid_dist_m": m.true_centroid_dist,
            "est_centroid_dist_m": m.est_centroid_dist, "param_error": m.param_error,
            "disagreement": m.disagreement})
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
                            a_true=setup.a_true)


def _metric_block(m: CoverageMetrics) -> dict[str, Any]:
    k = int(np.argmax(m.disagreement))
    return {
        "true_centroid_dist_initial_m": float(m.true_centroid_dist[0]),
        "true_centroid_dist_final_m": float(m.true_centroid_dist[-1]),
        "est_centroid_dist_initial_m": float(m.est_centroid_dist[0]),
        "est_centroid_dist_final_m": float(m.est_centroid_dist[-1]),
        "param_error_initial": float(m.param_error[0]),
        "param_error_final": float(m.param_error[-1]),
        "disagreement_max": float(m.disagreement[k]),
        "disagreement_final": float(m.disagreement[-1]),
    }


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
          f"(wall {mt['wall_time_s']:.1f} s)")
    print(f"  dist. to true centr.  {mt['true_centroid_dist_initial_m']:.4f} -> "
          f"{mt['true_centroid_dist_final_m']:.4f} m")
    print(f"  dist. to est. centr.  {mt['est_centroid_dist_initial_m']:.4f} -> "
          f"{mt['est_centroid_dist_final_m']:.4f} m")
    print(f"  parameter error       {mt['param_error_initial']:.2f} -> "
          f"{mt['param_error_final']:.2f}")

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
    for cr in s["nodes"]["crashes"]:
        print(f"  CRASH robot {cr['robot']} at {cr['t_s']:.2f} s: "
              f"{cr['signal'] or 'exit ' + str(cr['returncode'])}; "
              f"{(cr['output'].strip().splitlines() or ['(no output)'])[-1]}")
    print(f"  run directory         {out}")


def _fault_arg(text: str) -> scen.Fault:
    parts = text.split(":")
    if len(parts) not in (3, 4) or parts[1] not in scen.FAULT_ACTIONS:
        raise argparse.ArgumentTypeError(f"{text!r}: expected ROBOT:kill|revive|signal:AT_S"
                                         "[:SIGNAME]")
    return scen.Fault(int(parts[0]), parts[1], float(parts[2]),
                      parts[3] if len(parts) == 4 else "")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hil.hil_run",
                                 description="SwarmBot HIL run: node processes in lockstep")
    ap.add_argument("--scenario", default="swarmbot-sim16")
    ap.add_argument("--out", type=Path, default=None, help="run directory (default runs/hil-NAME)")
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--steps", type=int, default=None,
                    help="control steps (default: the scenario's)")
    ap.add_argument("--binary", type=Path, default=NODE_BINARY)
    ap.add_argument("--fault", type=_fault_arg, action="append", default=[],
                    help="ROBOT:kill|revive|signal:AT_S[:SIGNAME] (repeatable)")
    ap.add_argument("--udp", default="127.0.0.1:14550",
                    help="udpout endpoint for the telemetry ('' for none)")
    ap.add_argument("--metric-stride", type=int, default=5)
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    try:
        sc = scen.load(args.scenario)
    except scen.ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for f in args.fault:
        if not 1 <= f.robot <= sc.n_robots:
            print(f"error: --fault robot {f.robot}: expected 1..{sc.n_robots}", file=sys.stderr)
            return 2
    seed = sc.seed if args.seed is None else args.seed
    steps = sc.steps if args.steps is None else args.steps
    if steps < 1:
        print("error: --steps must be >= 1", file=sys.stderr)
        return 2
    udp = None
    if args.udp:
        host, _, port = args.udp.rpartition(":")
        udp = (host, int(port))
    out = args.out or Path("runs") / f"hil-{sc.name}"
    run = HilRun(sc, out, seed, steps, binary=args.binary, faults=args.fault, udp=udp,
                 progress=not args.no_progress, metric_stride=args.metric_stride)
    try:
        res = run.run()
    except HilSetupError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print_summary(res.summary, out)
    return res.exit_code


if __name__ == "__main__":
    os.environ.setdefault("MAVLINK20", "1")
    sys.exit(main())
