"""The quad-rotor swarm of an Algorithm 2 scenario (thesis Secs. 6.4, 6.5) as
real node processes (the host build of firmware/node/quad.c) in lockstep
with an emulated world: ``python -m hil.hil_quad --scenario quad3-failures``.

The harness owns simulated time.  Each tick (``hil.tick_ms``, 10 ms, so the
nodes' 33 Hz PID lands on 30/40 ms gaps as on the bench):

1. scheduled faults (kill = the robot is removed, Sec. 6.4; revive;
   signal) take effect;
2. the CAN buses run one tick (hil/links/link_can.py): the flight-controller
   boards (hil/boards/fc_board.py) take the nodes' FC_ATT_CMD frames and answer
   with FC_STATE_ATT / FC_STATE_RATE;
3. the Vicon poses (50 Hz, ATT_POS_MOCAP in NED, hil/sensors/sensor_vicon.py) and
   the neighbour relay (COVCTL_NB_POSE at ``hil.relay_rate_hz``, lossy with
   a communication range, Sec. 6.5) go to the radios with SYSTEM_TIME; the
   harness waits until every node answered the tick, decodes its
   telemetry, shadow-checks every COVCTL_CAM_STEP (hil/shadow/shadow_camera.py)
   and forwards everything to the UDP MAVLink endpoint;
4. the bodies move one tick under the held commands (hil/world/world_quad.py).

Before the first tick each node is configured by PARAM_SET from the
scenario (step rule, period, hover thrust, environment) and every
PARAM_VALUE echo is checked; a node that will not take its parameters
stops the run with an error naming the parameter.  Every random draw is
seeded from the run's seed.  The run directory gets summary.json (algorithm
"camera"), timeseries.csv/.npz, shadow.csv, mavlink.tlog, can.asc (can.blf
with ``--can-log blf``), the nodes' logs and the figures fov.png and
cost.png.
"""

from __future__ import annotations

import argparse
import math
import os
import select
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from covwire import ned, params
from hil.analysis.camera_figures import cost_over_time, fields_of_view
from hil.analysis.run_record import write_csv, write_summary
from hil.bindings.camera_core import CameraProblem, quantise_problem
from hil.boards.fc_board import FlightController
from hil.links.link_can import CAN_LOG_DEFAULT, EmulatedCanBus
from hil.links.link_serial import PtyLink
from hil.lockstep.lockstep import (
    ACK_TIMEOUT_S,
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
from hil.lockstep.supervisor import REPO
from hil.problem.qformat import FX_ONE
from hil.reference.camera import StepRule, cost_grid, covered_fraction
from hil.reference.camera_model import Environment
from hil.scenarios import quad_params
from hil.scenarios import scenario as scen
from hil.scenarios import scenario_camera as scam
from hil.sensors.sensor_vicon import NeighbourRelay, Vicon, ViconFix
from hil.shadow.shadow_camera import CameraShadow
from hil.world.world_quad import AttitudeCommand, QuadWorld

FArray = npt.NDArray[np.float64]
QUAD_BINARY = REPO / "build" / "node" / "host" / "quad"
SIGNING_TIMESTAMP0 = 10**11  # the harness's first signing timestamp (10 us units)
PARAM_TIMEOUT_S = 10.0
# What the quad node compiles in (firmware/node/quad.c qd_camera_config; the
# field of view's shape and half-angles are parameters, quad_params.wanted).
NODE_CAMERA = {"a": 1e-6, "b": 1e-2, "w": 1e-6}
NODE_DQ = 0.01
NODE_PITCH = 0.02
NODE_MAX_POLYS = quad_params.MAX_POLYS
NODE_MAX_VERTS = quad_params.MAX_VERTS
RULE_PARAMS = quad_params.RULE


def vicon_of(cfg: scam.QuadHilConfig, seed: int) -> Vicon:
    """A run's Vicon, with the [hil] table's injected noise, latency and dropout."""
    return Vicon(noise=cfg.vicon_noise, yaw_noise=cfg.vicon_yaw_noise,
                 latency_ms=cfg.vicon_latency_ms, dropout=cfg.vicon_dropout, seed=seed)


@dataclass(kw_only=True)
class QuadRobot(LinkedRobot):
    """One quad-rotor's harness-side state: its links and flight controller."""

    fc: FlightController
    statustext: list[str] = field(default_factory=list)


class QuadHilRun(Lockstep[QuadRobot]):
    def __init__(self, sc: scam.CameraScenario, out: Path, seed: int, steps: int, *,
                 binary: Path = QUAD_BINARY, faults: Sequence[scen.Fault] = (),
                 udp: Endpoint | Sequence[Endpoint] | None = UDP_DEFAULT, progress: bool = True,
                 extra_args: dict[int, Sequence[str]] | None = None,
                 cost_stride: int = 1, injected: Sequence[str] = (),
                 target: str = "host", can_log: str = CAN_LOG_DEFAULT) -> None:
        self.sc = sc
        self.cfg = sc.hil
        self.out = out
        self.seed = seed
        self.steps = steps
        self.period_ms = sc.period_ms
        self.cost_stride = max(1, cost_stride)
        self.faults = sorted([*sc.hil.faults, *faults], key=lambda f: (f.at_s, f.robot))
        self.progress_on = progress
        self.injected = list(injected)  # the command line's --inject items, for the record
        self._check_node_problem()
        n = sc.n_robots
        # the links check the node program first: no run directory for a missing one
        self._init_links(out, seed, n, binary, extra_args, udp, target, can_log)
        start = sc.start_positions(seed)
        self.world = QuadWorld(pos=start[:, :3].copy(), yaw=start[:, 3].copy(),
                               drag=sc.drag, hover=sc.hover,
                               velocity_noise_std=sc.velocity_noise_std, seed=seed)
        for i in range(n):  # hovering at the start, until the first command lands
            self.world.command(i, AttitudeCommand(thrust=sc.hover, armed=True, t_s=0.0))
        self.vicon = vicon_of(self.cfg, seed)
        self.relay = NeighbourRelay(sc.comm_range, seed)
        self.latest: dict[int, ViconFix] = {}
        self.robots = [QuadRobot(rid=i + 1, bus=EmulatedCanBus(i + 1, self.cfg.can_bitrate,
                                                               loss=self.cfg.can_loss, seed=seed,
                                                               listener=self.can_log),
                                 fc=FlightController(i + 1)) for i in range(n)]
        self.problem = quantise_problem(sc.env, sc.camera, sc.phi, sc.disc, sc.rule)
        self.shadow = CameraShadow()
        self.removals: list[tuple[float, int]] = []
        self.tick_times: list[float] = []
        self.tick_poses: list[FArray] = []
        self.tick_present: list[list[bool]] = []
        self.h_t: list[float] = []
        self.h: list[float] = []
        self.params_set = 0
        self.node_problem: CameraProblem | None = None

    # ------------------------------------------------------------ set-up
    def _check_node_problem(self) -> None:
        """The node compiles the Sec. 6.4 camera, phi and discretisation in."""
        sc = self.sc
        have = {"a": sc.camera.a, "b": sc.camera.b, "w": sc.camera.w}
        for k, v in NODE_CAMERA.items():
            if not math.isclose(have[k], v, rel_tol=1e-9):
                raise HilSetupError(f"{sc.path}: field 'camera.{k}': the quad node compiles "
                                    f"in {v} (Sec. 6.4), the scenario asks for {have[k]}")
        if not sc.phi.is_constant or not math.isclose(sc.phi.constant, 1.0):
            raise HilSetupError(f"{sc.path}: field 'importance.constant': the quad node "
                                "compiles in phi = 1")
        if not (math.isclose(sc.disc.dq, NODE_DQ) and math.isclose(sc.disc.pitch, NODE_PITCH)):
            raise HilSetupError(f"{sc.path}: fields 'controller.dq', 'controller.pitch': the "
                                f"quad node compiles in {NODE_DQ} and {NODE_PITCH} m")
        polys = sc.env.polygons
        if len(polys) > NODE_MAX_POLYS or any(len(p) > NODE_MAX_VERTS for p in polys):
            raise HilSetupError(f"{sc.path}: field 'environment.polygons': the quad node "
                                f"holds {NODE_MAX_POLYS} polygon of up to {NODE_MAX_VERTS} "
                                "vertices")

    def wanted_params(self) -> list[tuple[str, float]]:
        """The PARAM_SETs that configure a node for the scenario, in order
        (hil/scenarios/quad_params.py)."""
        try:
            return quad_params.wanted(self.sc, self.period_ms)
        except params.UnknownParameterError as e:
            raise HilSetupError(f"{self.sc.path}: {e}") from e

    def _configure(self, r: QuadRobot) -> None:
        """PARAM_SET every wanted value, then check each echo."""
        assert r.radio is not None
        want = self.wanted_params()
        for name, v in want:
            self._send(r, self.mod.MAVLink_param_set_message(
                r.rid, 1, name.encode(), v, 9), control=True, signed=True)
        self._send(r, self.mod.MAVLink_param_request_list_message(r.rid, 1), control=True)
        r.radio.flush()
        echoes: dict[str, float] = {}
        deadline = time.monotonic() + PARAM_TIMEOUT_S
        last = {name: i for i, (name, _) in enumerate(want)}
        n_total: int | None = None
        while time.monotonic() < deadline:
            ready, _, _ = select.select([r.radio.master], [], [], 0.2)
            if not ready:
                if not self.sup.alive(r.rid):
                    break
                continue
            answer = r.radio.read()
            self._record(r, answer)
            for m in answer:
                if m.get_type() == "PARAM_VALUE":
                    n_total = int(m.param_count)
                    if m.param_id in last and m.param_id not in echoes:
                        echoes[m.param_id] = float(m.param_value)
            if len(echoes) == len(last) and n_total is not None \
                    and len(r.params) >= n_total:
                break
        for name, v in want:
            if name not in echoes:
                raise HilSetupError(f"robot {r.rid}: no PARAM_VALUE echo of {name} within "
                                    f"{PARAM_TIMEOUT_S} s (not a parameter of this node, or "
                                    "the node is not answering; node output: "
                                    f"{self.sup.output(r.rid).strip()[-300:]!r})")
            got = echoes[name]
            exp = quad_params.echoed(name, v)
            if abs(got - exp) > 1e-6 * max(1.0, abs(exp)) + 1.0 / FX_ONE:
                why = "; ".join(r.statustext[-3:]) or "no STATUSTEXT"
                raise HilSetupError(f"robot {r.rid}: the node refused parameter {name} = {v} "
                                    f"(it holds {got}; {why})")
        self.params_set += len(want)
        self.node_problem = self._problem_from_node(r)

    def _problem_from_node(self, r: QuadRobot) -> CameraProblem:
        """The problem as the node reports it (environment, field of view and
        step rule by PARAM_VALUE; the camera's a, b and w, phi and the
        discretisation compiled in)."""
        p = r.params
        polys = quad_params.polygons(p)
        rule = StepRule(**quad_params.rule_values(p))
        camera = replace(self.sc.camera, fov=quad_params.fov_of(p))
        return quantise_problem(Environment(polys), camera, self.sc.phi, self.sc.disc, rule)

    # ------------------------------------------------------------ nodes
    def _start(self, r: QuadRobot) -> None:
        r.radio = PtyLink(r.rid, loss=self.cfg.radio_loss, bit_error=self.cfg.radio_bit_error,
                          seed=self.seed + 1000 * r.starts)
        r.bus.connect()
        self.sup.start(r.rid, r.radio.slave, r.bus.node_fd, key_file=self.key_file)
        r.radio.close_slave()
        r.bus.release_node_end()
        r.alive = True
        r.starts += 1
        r.params = {}
        self._configure(r)
        if self.shadow.problem is None:
            self.shadow.problem = self.node_problem
        i = r.rid - 1
        self.world.restore(i)
        if self.t_ms > 0:
            # a revived node: its clock to the previous tick, so that this
            # tick's inputs are stamped with the current time; the flight
            # controller holds a hover until its first command
            self._sync_clock(r, self.t_ms - self.cfg.tick_ms)
            self.world.command(i, AttitudeCommand(thrust=self.sc.hover, armed=True,
                                                  t_s=self.t_ms / 1000.0))

    def _sync_clock(self, r: QuadRobot, t_ms: int) -> None:
        assert r.radio is not None
        self._send(r, self.mod.MAVLink_system_time_message(0, t_ms), control=True)
        r.radio.flush()
        deadline = time.monotonic() + ACK_TIMEOUT_S
        while time.monotonic() < deadline:
            ready, _, _ = select.select([r.radio.master], [], [], 0.2)
            if not ready:
                if not self.sup.alive(r.rid):
                    return  # the next tick's poll reports it
                continue
            got = r.radio.read()
            self._record(r, got)
            if any(m.get_type() == "SYSTEM_TIME" and m.time_boot_ms == t_ms for m in got):
                return

    def _down(self, r: QuadRobot) -> None:
        r.alive = False
        self._close_radio(r)
        r.bus.disconnect()
        self.world.remove(r.rid - 1)
        self.removals.append((self.t_ms / 1000.0, r.rid))

    # ------------------------------------------------------------ console requests
    def request_kill(self, robot: int) -> None:
        """The console's kill (hil/lockstep/gcs_bridge.py calls it between ticks): the
        node is killed before this tick's inputs, as a scheduled kill is."""
        self._request(robot, "kill")

    def request_revive(self, robot: int) -> None:
        """The console's revive: the node starts again, configured from the
        scenario before its first step."""
        self._request(robot, "revive")

    def _request(self, robot: int, action: str) -> None:
        if isinstance(robot, bool) or not isinstance(robot, int) \
                or not 1 <= robot <= len(self.robots):
            raise ValueError(f"robot: expected 1..{len(self.robots)}, got {robot!r}")
        r = self.robots[robot - 1]
        if (action == "kill") != r.alive:
            raise ValueError(f"robot {robot} is already {'down' if action == 'kill' else 'up'}")
        self._fault(scen.Fault(robot, action, self.t_ms / 1000.0))
        self.events[-1]["event"] = f"request_{action}"

    # ------------------------------------------------------------ io
    def _received(self, r: QuadRobot, name: str, m: Any) -> None:
        if name == "STATUSTEXT":
            r.statustext.append(str(m.text))

    def _fc(self, t_s: float) -> None:
        """The flight controllers take the commands the buses delivered and
        queue their answers for the next bus tick."""
        for i, r in enumerate(self.robots):
            while True:
                msg = r.bus.recv(timeout=0)
                if msg is None:
                    break
                cmd = r.fc.command(msg, t_s)
                if cmd is None:
                    continue
                if r.alive:
                    self.world.command(i, cmd)
                    for f in r.fc.state(cmd, float(self.world.yaw[i])):
                        r.bus.send(f)

    def _radio_inputs(self, t_ms: int) -> None:
        period = max(1, round(1000.0 / self.cfg.vicon_rate_hz))
        if t_ms % period == 0:
            present = [r.alive for r in self.robots]
            for fx in self.vicon.capture(t_ms, self.world.poses, present):
                self.latest[fx.robot] = fx
                r = self.robots[fx.robot]
                if r.alive:
                    n, e = ned.en_to_ned(fx.x, fx.y)
                    self._send(r, self.mod.MAVLink_att_pos_mocap_message(
                        fx.t_us, ned.quat_from_heading(fx.yaw), n, e, -fx.z))
        rperiod = max(1, round(1000.0 / self.cfg.relay_rate_hz))
        if t_ms % rperiod == 0:
            alive = [r.alive for r in self.robots]
            for rel in self.relay.relay(self.latest, self.world.pos, alive):
                fx = rel.fix
                self._send(self.robots[rel.receiver], self.mod.MAVLink_covctl_nb_pose_message(
                    time_usec=fx.t_us, x=round(fx.x * FX_ONE), y=round(fx.y * FX_ONE),
                    z=round(fx.z * FX_ONE), psi=round(fx.yaw * FX_ONE), id=fx.robot + 1))

    def _tick_nodes(self, t_ms: int) -> None:
        t_s = t_ms / 1000.0
        msgs = self._system_time(t_ms)
        for rid, got in msgs.items():
            for m in got:
                if m.get_type() == "COVCTL_CAM_STEP":
                    self.shadow.feed(rid, m, t_s)

    # ------------------------------------------------------------ run
    def _cost(self, t_s: float) -> None:
        live = [i for i in range(self.world.n) if not self.world.removed[i]]
        st = self.world.poses[live, :self.sc.camera.state_dim]
        h = cost_grid(st, self.sc.env, self.sc.camera.scaled(), self.sc.phi, self.sc.disc.pitch)
        self.h_t.append(t_s)
        self.h.append(h)

    def run(self) -> HilResult:
        tick = self.cfg.tick_ms
        wall0 = time.monotonic()
        end_ms = self.steps * self.period_ms
        prog = Progress("hil-quad", end_ms // tick + 1) if self.progress_on else None
        faults = list(self.faults)
        k = 0
        try:
            for r in self.robots:
                self._start(r)
            while self.t_ms <= end_ms:
                t_ms = self.t_ms
                t_s = t_ms / 1000.0
                while faults and faults[0].at_s * 1000.0 <= t_ms + 1e-9:
                    self._fault(faults.pop(0))
                self.gcs_bridge.poll(self)  # ground-station commands (hil/lockstep/gcs_bridge.py)
                for r in self.robots:
                    if r.alive:
                        r.bus.tick(t_s, tick / 1000.0)
                self._fc(t_s)
                self._radio_inputs(t_ms)
                self._tick_nodes(t_ms)
                if t_ms % (self.period_ms * self.cost_stride) == 0:
                    self._cost(t_s)
                self.tick_times.append(t_s)
                self.tick_poses.append(self.world.poses.copy())
                self.tick_present.append([not x for x in self.world.removed])
                self.world.step(tick / 1000.0, t_s)
                self.t_ms += tick
                k += 1
                if prog is not None:
                    prog(min(k, prog.total), prog.total)
        finally:
            self._close_links()
        return self._finish(time.monotonic() - wall0)

    # ------------------------------------------------------------ record
    def _links(self, elapsed: float) -> dict[str, Any]:
        per_can = []
        tot: dict[str, float] = {}
        for r in self.robots:
            c = r.bus.counters.as_dict()
            per_can.append({"robot": r.rid, **c, "mean_load": r.bus.load(elapsed),
                            "flight_controller": r.fc.counters.as_dict()})
            for k2, v in c.items():
                tot[k2] = max(tot.get(k2, 0.0), v) if k2 == "max_tick_load" else \
                    tot.get(k2, 0) + v
        fc_tot: dict[str, int] = {}
        for r in self.robots:
            for k2, n in r.fc.counters.as_dict().items():
                fc_tot[k2] = fc_tot.get(k2, 0) + n
        return {
            "radio": {"messages_sent_by_type": dict(sorted(self.sent_by_type.items())),
                      "messages_received_by_type": dict(sorted(self.recv_by_type.items())),
                      "dropped_by_type": dict(sorted(self.dropped_by_type.items())),
                      "corrupted_by_type": dict(sorted(self.corrupted_by_type.items())),
                      **self.radio_totals},
            "vicon": {"poses_sent": self.vicon.sent, "poses_dropped": self.vicon.dropped,
                      "rate_hz": self.cfg.vicon_rate_hz,
                      "latency_ms": self.cfg.vicon_latency_ms},
            "neighbour_relay": {"delivered": self.relay.delivered, "lost": self.relay.lost,
                                "comm_range_m": self.sc.comm_range,
                                "rate_hz": self.cfg.relay_rate_hz},
            "can": {"bitrate": self.cfg.can_bitrate, "log": self.can_log_path.name, **tot,
                    "per_robot": per_can},
            "flight_controller": fc_tot,
            "node_reported": [{"robot": k2, **v} for k2, v in
                              sorted(self.node_link_stats.items())],
            "injected": {"radio_loss": self.cfg.radio_loss,
                         "radio_bit_error": self.cfg.radio_bit_error,
                         "can_loss": self.cfg.can_loss, "vicon_dropout": self.cfg.vicon_dropout,
                         "vicon_noise": self.cfg.vicon_noise,
                         "velocity_noise_std": self.sc.velocity_noise_std,
                         "command_line": list(self.injected)},
            "udp": {"endpoint": f"{self.udp_addr[0]}:{self.udp_addr[1]}" if self.udp_addr
                    else None, "datagrams_sent": self.udp_sent, "errors": self.udp_errors},
        }

    def _stages(self) -> list[dict[str, Any]]:
        """H at the end of each stage (just before each removal, and at the
        end) and just after each removal."""
        t = np.array(self.h_t)
        h = np.array(self.h)
        out = []
        start = 0.0
        for t_rm, robot in [*self.removals, (math.inf, 0)]:
            before = np.flatnonzero((t < t_rm - 1e-9) & (t >= start - 1e-9))
            after = np.flatnonzero(t >= t_rm - 1e-9)
            if before.size == 0:
                continue
            st: dict[str, Any] = {"start_s": start, "end_s": float(t[before[-1]]),
                                  "h_start": float(h[before[0]]), "h_end": float(h[before[-1]]),
                                  "h_min": float(h[before].min())}
            if math.isfinite(t_rm):
                st["removed_robot"] = robot
                st["removed_at_s"] = t_rm
                st["h_after_removal"] = float(h[after[0]]) if after.size else None
            out.append(st)
            start = t_rm
        return out

    def _finish(self, wall: float) -> HilResult:
        sim_time = self.tick_times[-1] if self.tick_times else 0.0
        sh = self.shadow.summary()
        unscheduled = [c for c in self.crashes if not c.scheduled]
        poses = np.array(self.tick_poses)
        present = np.array(self.tick_present, dtype=bool)
        final_present = present[-1]
        live_final = poses[-1][final_present]
        h = np.array(self.h)
        cam = self.sc.camera
        dim = cam.state_dim
        metrics: dict[str, Any] = {
            "h_units": "prior units (H / w), float reference on the true poses",
            "h_initial": float(h[0]) if h.size else None,
            "h_final": float(h[-1]) if h.size else None,
            "stages": self._stages(),
            "covered_fraction_initial": float(covered_fraction(poses[0][:, :dim], self.sc.env,
                                                               cam)),
            "covered_fraction_final": float(covered_fraction(live_final[:, :dim], self.sc.env,
                                                             cam)) if live_final.size else 0.0,
            "mean_z_initial_m": float(poses[0][:, 2].mean()),
            "mean_z_final_m": float(live_final[:, 2].mean()) if live_final.size else None,
            "spread_x_initial_m": float(np.ptp(poses[0][:, 0])),
            "spread_x_final_m": float(np.ptp(live_final[:, 0])) if live_final.size else None,
            "yaw_span_rad": yaw_spans(poses, present),
            "wall_time_s": wall,
            "real_time_factor": sim_time / wall if wall > 0 else None,
            "node_steps": len(self.shadow.records),
            "ground_contacts": self.world.ground_contacts,
        }
        summary: dict[str, Any] = {
            "scenario": self.sc.name,
            "algorithm": "camera",
            "thesis_section": self.sc.thesis_section,
            "seed": self.seed,
            "steps": self.steps,
            "target": self.target,
            "sim_time_s": sim_time,
            "tick_ms": self.cfg.tick_ms,
            "environment": {"polygons": self.sc.env.polygons},
            "camera": camera_record(self.sc),
            "importance": {"constant": self.sc.phi.constant},
            "step_rule": {k: getattr(self.sc.rule, k) for k in RULE_PARAMS},
            "robots": [
                {"id": r.rid, "alive": r.alive,
                 "final_pose": self.world.poses[r.rid - 1].tolist(),
                 "final_a_hat": None, "starts": r.starts,
                 "steps": sum(1 for x in self.shadow.records if x.robot == r.rid)}
                for r in self.robots
            ],
            "metrics": metrics,
            "reference_check": {**sh, "passed": bool(sh["passed"])},
            "nodes": {
                "binary": str(self.sup.binary),
                "target": self.target,
                "instructions_per_step": self.instruction_block(self.period_ms),
                "stack": self.stack_block(),
                "params_set": self.params_set,
                "events": self.events,
                "crashes": [c.as_dict() for c in unscheduled],
                "stopped": [c.as_dict() for c in self.crashes if c.scheduled]
                + [c.as_dict() for c in self.sup.reports if c.scheduled],
                "statustext": {r.rid: r.statustext[-10:] for r in self.robots},
            },
            "faults": [f.__dict__ for f in self.faults],
            "removals": [{"t_s": t, "robot": rid} for t, rid in self.removals],
            "links": self._links(sim_time),
        }
        write_summary(self.out, summary)
        self.write_instructions(self.out / "instructions.csv")
        self._series(poses)
        title = f"{self.sc.name}: HIL, {len(self.robots)} nodes, {self.steps} steps, " \
                f"seed {self.seed}"
        fields_of_view(self.sc.env, cam, poses, final_present, self.out / "fov.png", title)
        if h.size:
            cost_over_time(np.array(self.h_t), h, self.removals, self.out / "cost.png",
                           f"{self.sc.name}: coverage cost H (thesis Fig. 6-7)")
        code = 0 if summary["reference_check"]["passed"] and not unscheduled \
            and not overruns(summary) else 1
        return HilResult(summary, self.out, code)

    def _series(self, poses: FArray) -> None:
        write_csv(self.out / "timeseries.csv", {"t_s": np.array(self.h_t),
                                                "h": np.array(self.h)})
        devs = self.shadow.deviations
        if devs:
            write_csv(self.out / "shadow.csv", {
                "robot": np.array([d.robot for d in devs]),
                "step": np.array([d.step for d in devs]),
                "t_s": np.array([d.t_s for d in devs]),
                "cosine_deficit": np.array([d.cosine_deficit for d in devs]),
                "magnitude_rel": np.array([d.magnitude_rel for d in devs]),
                "waypoint_dev_m": np.array([d.waypoint_m for d in devs]),
                "waypoint_yaw_dev_rad": np.array([d.waypoint_yaw_rad for d in devs]),
                "grad_norm": np.array([d.grad_norm for d in devs]),
                "n_nb": np.array([d.n_nb for d in devs]),
                "passed": np.array([d.passed for d in devs], dtype=np.float64),
                "flipped": np.array([d.flipped for d in devs], dtype=np.float64)})
        recs = self.shadow.records
        np.savez_compressed(
            self.out / "timeseries.npz", tick_t_s=np.array(self.tick_times), tick_poses=poses,
            tick_present=np.array(self.tick_present, dtype=bool), h_t_s=np.array(self.h_t),
            h=np.array(self.h),
            step_robot=np.array([x.robot for x in recs], dtype=np.int64),
            step_t_s=np.array([x.t_s for x in recs]),
            step_pose=np.array([x.pose for x in recs]).reshape(-1, 4),
            step_waypoint=np.array([x.waypoint for x in recs]).reshape(-1, 4))


def camera_record(sc: scam.CameraScenario) -> dict[str, Any]:
    """summary.json's camera (SI units): a, b, w, the field of view's shape
    and its half-angles (theta for a circle; theta1, theta2 for a rectangle)."""
    cam = sc.camera
    names = ("theta",) if sc.fov_kind == scam.FOV_CIRCLE else ("theta1", "theta2")
    return {"a": cam.a, "b": cam.b, "w": cam.w, "fov": sc.fov_kind,
            **dict(zip(names, sc.half_angles, strict=True))}


def yaw_spans(poses: FArray, present: npt.NDArray[np.bool_]) -> list[float]:
    """Each robot's yaw range over the run while present (rad; the tick
    poses' yaw unwrapped), 0 for a robot never present."""
    out = []
    for i in range(poses.shape[1]):
        yaw = np.unwrap(poses[present[:, i], i, 3])
        out.append(float(np.ptp(yaw)) if yaw.size else 0.0)
    return out


def print_summary(s: dict[str, Any], out: Path) -> None:
    mt = s["metrics"]
    rc = s["reference_check"]
    ln = s["links"]
    alive = sum(1 for r in s["robots"] if r["alive"])
    print(f"scenario {s['scenario']} (thesis {s['thesis_section']}), seed {s['seed']}, "
          f"{s['steps']} coverage updates, {s['sim_time_s']:.2f} s simulated")
    print(f"  nodes                 {len(s['robots'])} started, {alive} alive at the end, "
          f"{len(s['nodes']['crashes'])} crashed, {len(s['nodes']['events'])} fault events, "
          f"{s['nodes']['params_set']} parameters set")
    print(f"  real-time factor      {mt['real_time_factor']:.1f} x "
          f"(wall {mt['wall_time_s']:.1f} s, target {s['target']})")
    print_instructions(s)
    for k, st in enumerate(mt["stages"]):
        tail = ""
        if "removed_robot" in st:
            tail = f"; robot {st['removed_robot']} removed at {st['removed_at_s']:.0f} s -> " \
                   f"H {st['h_after_removal']:.4f}"
        print(f"  stage {k + 1} H / w         {st['h_start']:.4f} -> {st['h_end']:.4f} "
              f"(t {st['start_s']:.0f}-{st['end_s']:.0f} s){tail}")
    print(f"  covered fraction      {mt['covered_fraction_initial']:.3f} -> "
          f"{mt['covered_fraction_final']:.3f}; mean z {mt['mean_z_initial_m']:.3f} -> "
          f"{mt['mean_z_final_m'] or float('nan'):.3f} m")
    cam = s["camera"]
    angles = " x ".join(f"{math.degrees(cam[k]):.1f}" for k in ("theta", "theta1", "theta2")
                        if k in cam)
    spans = ", ".join(f"{v:.3f}" for v in mt["yaw_span_rad"])
    print(f"  field of view         {cam['fov']} {angles} deg; yaw span per robot {spans} rad")

    def v(key: str) -> float:
        x = rc[key]["value"]
        return float("nan") if x is None else float(x)

    print(f"  shadow check          {rc['steps_compared']} steps of {rc['nodes_compared']} "
          f"nodes; max cosine deficit {v('max_cosine_deficit'):.2e}, magnitude rel "
          f"{v('max_magnitude_rel'):.2e}, waypoint {v('max_waypoint_dev_m') * 1e3:.4f} mm, "
          f"yaw {v('max_waypoint_yaw_dev_rad'):.1e} rad; "
          f"{rc['ambiguous_steps']} matched with a knife-edge sample flipped; "
          f"{rc['failures']} failures -> {'PASSED' if rc['passed'] else 'FAILED'}")
    c = ln["can"]
    fc = ln["flight_controller"]
    print(f"  CAN                   {int(c['to_node'])} frames to nodes, {int(c['from_node'])} "
          f"from, {int(c['dropped'])} dropped, {int(c['bad_from_node'])} bad; FC commands "
          f"{fc['commands']} ({fc['bad']} bad); peak tick load {c['max_tick_load'] * 100:.0f} %")
    vi = ln["vicon"]
    nr = ln["neighbour_relay"]
    print(f"  Vicon / relay         {vi['poses_sent']} poses ({vi['poses_dropped']} dropped); "
          f"{nr['delivered']} neighbour poses ({nr['lost']} lost); UDP "
          f"{ln['udp']['datagrams_sent']} datagrams to {ln['udp']['endpoint']}")
    print_crashes(s)
    print(f"  run directory         {out}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hil.hil_quad",
                                 description="Quad-rotor HIL run: node processes in lockstep")
    add_run_arguments(ap, scenario="quad3-failures", binary=QUAD_BINARY,
                      steps_help="coverage updates",
                      inject_example="vicon_dropout=0.1, radio_loss=0.05, can_loss=0.01")
    args = ap.parse_args(argv)
    try:
        sc = scam.with_hil_overrides(scam.load(args.scenario), args.inject)
    except scen.ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    try:
        o = run_options(args, sc.name, sc.n_robots, sc.seed, sc.steps)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    try:
        run = QuadHilRun(sc, o.out, o.seed, o.steps, binary=o.binary or QUAD_BINARY,
                         faults=args.fault, udp=o.udp, injected=args.inject,
                         progress=not args.no_progress, target=o.target, can_log=o.can_log)
    except (TargetError, FileNotFoundError) as e:
        print(f"error: {sc.name} on target {o.target}: {e}", file=sys.stderr)
        return 2
    try:
        run.gcs_bridge.key = o.gcs_key
        res = run.run()
    except (HilSetupError, FileNotFoundError) as e:
        print(f"error: {e}" + (f" (target {o.target})" if o.target != "host" else ""),
              file=sys.stderr)
        return 2
    print_summary(res.summary, o.out)
    return res.exit_code

if __name__ == "__main__":
    os.environ.setdefault("MAVLINK20", "1")
    sys.exit(main())
