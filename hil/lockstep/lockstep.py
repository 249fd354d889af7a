"""What the two HIL loops (hil/hil_run.py, SwarmBot; hil/hil_quad.py,
quad-rotor) share: the run's MAVLink identities and signing key, the node
supervisor, the record of the MAVLink traffic (.tlog) and of the CAN
traffic (python-can's ASC, or BLF with ``--can-log blf``), the UDP telemetry endpoints with the
ground-station bridge, and the lockstep exchange with the node processes:
messages to a node, SYSTEM_TIME ticks and their answers, crashed and hung
nodes, scheduled faults.

The harness owns simulated time (as PX4's SITL lockstep does): a tick is
done when every live node has answered its SYSTEM_TIME, so the same seed
gives the same run whatever the machine's load.

The nodes run on a target (``--target``): ``host`` processes or their
``cortex-m3`` images under QEMU (hil/lockstep/qemu_node.py), the same to
everything here but for one thing a target may add: an instruction counter,
read on the idle nodes after the tick before a control step's and after
the step's (:meth:`Lockstep.instruction_block`, instructions.csv).
"""

from __future__ import annotations

import argparse
import math
import select
import signal
import socket
import struct
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Generic, TypeVar

import numpy as np

from covwire import mav_fast, mavlink_dialect, signing
from hil.links.link_can import CAN_LOG_DEFAULT, CAN_LOGS, EmulatedCanBus, open_can_log
from hil.links.link_serial import PtyLink
from hil.lockstep import qemu_node
from hil.lockstep.qemu_node import BOARDS, TARGETS, TargetError, board_image, step_count
from hil.lockstep.supervisor import NodeReport, Supervisor
from hil.scenarios import scenario as scen
from hil.scenarios.scenario_reader import signal_problem

Endpoint = tuple[str, int]
UDP_DEFAULT: Endpoint = ("127.0.0.1", 14550)
TLOG_EPOCH_US = 1_800_000_000 * 1_000_000  # tlog timestamps: a fixed epoch + simulated time
ACK_TIMEOUT_S = 10.0  # a node silent this long (wall time) within a tick is hung
SIGNING_TIMESTAMP0 = 10**11  # the harness's first signing timestamp (10 us units)
#: a node's answers to the harness's clock (SYSTEM_TIME each tick) and
#: configuration markers (TIMESYNC): in the tlog, not telemetry for the UDP
#: endpoints (50 a second per robot that a ground station would have to drop)
LOCKSTEP_ECHOES = frozenset({"SYSTEM_TIME", "TIMESYNC"})
#: sent first of a tick's burst to the UDP endpoints
UDP_FIRST = frozenset({"HEARTBEAT", "STATUSTEXT", "COMMAND_ACK"})
#: a node's report of a control step (the tick it answers is a step's)
STEP_MESSAGES = frozenset({"COVCTL_STEP", "COVCTL_CAM_STEP"})


class HilSetupError(RuntimeError):
    """The run cannot be set up: a node refused a parameter or never
    confirmed it (the message names robot, parameter, wanted and echoed
    value)."""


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


@dataclass(kw_only=True)
class LinkedRobot:
    """One robot's harness-side links and node bookkeeping."""

    rid: int  # robot id = MAVLink system id
    bus: EmulatedCanBus
    radio: PtyLink | None = None
    alive: bool = False
    starts: int = 0
    params: dict[str, float] = field(default_factory=dict)  # the node's PARAM_VALUE echoes


R = TypeVar("R", bound=LinkedRobot)


def endpoints(udp: Endpoint | Sequence[Endpoint] | None) -> list[Endpoint]:
    """One endpoint, several, or none, as a list."""
    if udp is None:
        return []
    if isinstance(udp, tuple) and len(udp) == 2 and isinstance(udp[1], int):
        return [(str(udp[0]), int(udp[1]))]
    return [(str(h), int(pt)) for h, pt in udp]


def parse_endpoints(texts: Sequence[str] | None) -> list[Endpoint]:
    """``--udp`` values (HOST:PORT, repeatable; '' for none; default
    127.0.0.1:14550).  Raises ValueError naming a bad one."""
    out: list[Endpoint] = []
    for text in [f"{UDP_DEFAULT[0]}:{UDP_DEFAULT[1]}"] if texts is None else texts:
        if not text:
            continue
        host, _, port = text.rpartition(":")
        if not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise ValueError(f"--udp {text!r}: expected HOST:PORT")
        out.append((host, int(port)))
    return out


def fault_arg(text: str) -> scen.Fault:
    """A ``--fault ROBOT:kill|revive|signal:AT_S[:SIGNAME]`` argument."""
    parts = text.split(":")
    if len(parts) not in (3, 4) or parts[1] not in scen.FAULT_ACTIONS:
        raise argparse.ArgumentTypeError(f"{text!r}: expected ROBOT:kill|revive|signal:AT_S"
                                         "[:SIGNAME]")
    try:
        robot, at_s = int(parts[0]), float(parts[2])
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected ROBOT:kill|revive|signal:AT_S"
                                         "[:SIGNAME] with an integer ROBOT and a number "
                                         "AT_S") from None
    if not math.isfinite(at_s) or at_s < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: AT_S must be a time >= 0 s, got {at_s}")
    sig = parts[3] if len(parts) == 4 else ""
    problem = signal_problem(parts[1], sig)
    if problem:
        raise argparse.ArgumentTypeError(f"{text!r}: SIGNAME: {problem}")
    return scen.Fault(robot, parts[1], at_s, sig)


class Lockstep(Generic[R]):
    """The node side of a HIL run; the SwarmBot and quad-rotor runs add
    their world, sensors, boards and shadow checks."""

    robots: list[R]
    progress_on: bool

    def _init_links(self, out: Path, seed: int, n: int, binary: Path,
                    extra_args: dict[int, Sequence[str]] | None,
                    udp: Endpoint | Sequence[Endpoint] | None, target: str = "host",
                    can_log: str = CAN_LOG_DEFAULT) -> None:
        self.mod = mavlink_dialect.load()
        self.gcs = mavlink_dialect.mavlink(255, 190)
        # commands (PARAM_SET) are signed with the run's key, derived from its
        # seed so that the same seed gives the same bytes on the wire
        self.key = signing.key_from_passphrase(f"covctl hil run {seed}")
        self.key_file = out / "nodes" / "run.key"
        self.gcs_cmd = mavlink_dialect.mavlink(255, 190)
        signing.enable(self.gcs_cmd, self.key, timestamp=SIGNING_TIMESTAMP0)
        self.sup = Supervisor(out, binary=binary, extra_args=dict(extra_args or {}),
                              target=target)  # checks the binary, then makes out/nodes
        self.target = target
        # per robot: instructions of each control step's tick (targets that count)
        self.step_instructions: dict[int, list[int]] = {}
        # (robot, t_ms, instructions, icount difference, SysTick wake-ups, idle cost)
        self.step_counts: list[tuple[int, int, int, int, int, float]] = []
        # robot -> (its node's start, counter reading, idle cost) at the tick before a step's
        self._count_start: dict[int, tuple[int, tuple[int, int], float]] = {}
        signing.write_key_file(self.key_file, self.key)
        for i in range(n):  # a run begins with blank node storage (signing timestamps)
            (out / "nodes" / f"robot{i + 1}.nv").unlink(missing_ok=True)
        self.can_log_path, self.can_log = open_can_log(out, can_log)
        self.tlog = Tlog(out / "mavlink.tlog")
        self.udp_addrs = endpoints(udp)
        self.udp_addr = self.udp_addrs[0] if self.udp_addrs else None
        self.udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM) if self.udp_addrs else None
        from hil.lockstep.gcs_bridge import (
            GcsBridge,  # the same socket takes ground-station commands
        )

        self.gcs_bridge = GcsBridge(self.udp, list(self.udp_addrs))  # key: main's --gcs-key
        self.udp_sent = 0
        self.udp_errors = 0
        self.udp_sent_to: dict[Endpoint, int] = {a: 0 for a in self.udp_addrs}
        self._udp_out: list[tuple[int, int, bytes]] = []  # (priority, order, datagram)
        self.node_link_stats: dict[int, dict[str, Any]] = {}
        self.events: list[dict[str, Any]] = []
        self.crashes: list[NodeReport] = []
        self.t_ms = 0
        self.sent_by_type: dict[str, int] = {}
        self.dropped_by_type: dict[str, int] = {}  # by the injected radio loss
        self.corrupted_by_type: dict[str, int] = {}  # by the injected bit errors
        self.recv_by_type: dict[str, int] = {}
        self.radio_totals: dict[str, int] = {}

    # ------------------------------------------------------------ the nodes
    def _start(self, r: R) -> None:
        raise NotImplementedError

    def _down(self, r: R) -> None:
        raise NotImplementedError

    def _revive(self, r: R) -> None:
        """A scheduled or requested revival (the quad-rotor's _start also
        configures the node; the SwarmBot's adds it)."""
        self._start(r)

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
            self._revive(r)
        elif f.action == "signal" and r.alive:
            ev["signal"] = f.signal
            self.sup.signal(r.rid, int(getattr(signal, f.signal)))
        else:
            ev["ignored"] = "robot already " + ("up" if r.alive else "down")
        self.events.append(ev)

    def _close_radio(self, r: R) -> None:
        if r.radio is not None:
            for k, v in r.radio.counters.as_dict().items():
                self.radio_totals[k] = self.radio_totals.get(k, 0) + v
            r.radio.close()
            r.radio = None

    # ------------------------------------------------------------ radio
    def _send(self, r: R, msg: Any, control: bool = False, signed: bool = False) -> None:
        """One message to a node; injected radio faults spare the harness's
        control messages (SYSTEM_TIME is the simulator's clock, a TIMESYNC
        marker closes a configuration round: neither is the radio's).
        ``signed``: a command (PARAM_SET), signed with the run's key."""
        assert r.radio is not None
        buf = mav_fast.pack(msg, self.gcs_cmd if signed else self.gcs)
        sent = r.radio.queue(buf, faults=not control)
        name = msg.get_type()
        self.sent_by_type[name] = self.sent_by_type.get(name, 0) + 1
        if sent is None:
            self.dropped_by_type[name] = self.dropped_by_type.get(name, 0) + 1
        else:
            if sent != buf:
                self.corrupted_by_type[name] = self.corrupted_by_type.get(name, 0) + 1
            self.tlog.add(self.t_ms * 1000, sent)

    def _record(self, r: R, got: list[Any], flush: bool = True) -> None:
        """A node's messages into the tlog, the counters and the UDP
        endpoints (all but the lockstep's own echoes); its PARAM_VALUE echoes
        and link statistics kept.  ``flush=False``: the UDP datagrams wait
        for :meth:`_udp_flush` (one tick's burst of every node together)."""
        for m in got:
            buf = bytes(m.get_msgbuf())
            self.tlog.add(self.t_ms * 1000, buf)
            name = m.get_type()
            self.recv_by_type[name] = self.recv_by_type.get(name, 0) + 1
            if self.udp is not None and name not in LOCKSTEP_ECHOES:
                self._udp_out.append((0 if name in UDP_FIRST else 1, len(self._udp_out), buf))
            if name == "COVCTL_LINK_STATS":
                self.node_link_stats[r.rid] = {
                    k: v for k, v in m.to_dict().items() if k != "mavpackettype"}
            elif name == "PARAM_VALUE":
                r.params[m.param_id] = float(m.param_value)
            self._received(r, name, m)

        if flush:
            self._udp_flush()

    def _udp_flush(self) -> None:
        """Sends the datagrams waiting, heartbeats and statuses first: a
        ground station that cannot keep up with a tick's burst loses its
        tail in its socket buffer, and must not lose the heartbeats by which
        it tells that a robot is there (MAVProxy missed the last robots'
        vehicles that way)."""
        out, self._udp_out = sorted(self._udp_out), []
        if self.udp is None:
            return
        for _, _, buf in out:
            for addr in self.udp_addrs:
                try:
                    self.udp.sendto(buf, addr)
                    self.udp_sent += 1
                    self.udp_sent_to[addr] += 1
                except OSError:
                    self.udp_errors += 1

    def _received(self, r: R, name: str, m: Any) -> None:
        """One more message of a node, for the run's own bookkeeping."""

    def _collect(self, pending: dict[int, R], done: Callable[[Any], bool],
                 what: str) -> dict[int, list[Any]]:
        """Reads every node of ``pending`` (master fd -> robot) until one of
        its messages satisfies ``done``; crashed nodes are reported, a node
        silent for ACK_TIMEOUT_S is killed as hung.  Records what arrived."""
        msgs: dict[int, list[Any]] = {r.rid: [] for r in pending.values()}
        deadline = time.monotonic() + ACK_TIMEOUT_S
        t_s = self.t_ms / 1000.0
        while pending:
            ready, _, _ = select.select(list(pending), [], [], 0.2)
            for fd in ready:
                r = pending[fd]
                assert r.radio is not None
                got = r.radio.read()
                msgs[r.rid] += got
                if any(done(m) for m in got):
                    del pending[fd]
            for rep in self.sup.poll(t_s):
                self._crashed(rep)
                pending = {fd: x for fd, x in pending.items() if x.rid != rep.robot}
            if pending and time.monotonic() > deadline:
                for x in list(pending.values()):
                    hung = self.sup.kill(x.rid, t_s, scheduled=False)
                    if hung is not None:
                        hung.output += f"\n(harness: {what} at {self.t_ms} ms not answered " \
                                       f"within {ACK_TIMEOUT_S} s; killed)"
                        self._crashed(hung)
                pending = {}
        for rid, got in msgs.items():
            self._record(self.robots[rid - 1], got, flush=False)
        self._udp_flush()
        return msgs

    def _can_read(self) -> None:
        """Waits until every live node has read the CAN bytes of this tick.

        Lockstep needs it: a node stamps each CAN frame with its clock when
        it reads the frame; were SYSTEM_TIME already there, some frames of a
        tick would carry the new time and some the old, depending on how the
        node's process was scheduled, and the run would depend on the load
        of the machine (measured: sim20 runs of one seed differed from
        t = 0.3 s on).  So CAN of tick k is always read at the time of tick
        k - 1, before SYSTEM_TIME(k) is written.  A node that does not read
        within ACK_TIMEOUT_S is caught by the tick's own wait."""
        deadline = time.monotonic() + ACK_TIMEOUT_S
        for r in self.robots:
            # a node that is gone reads 0: the supervisor reports it
            while r.alive and r.bus.unread_by_node() > 0 and time.monotonic() <= deadline:
                time.sleep(0.0001)

    def _system_time(self, t_ms: int) -> dict[int, list[Any]]:
        """SYSTEM_TIME(t_ms) to every live node (after its CAN bytes are
        read) and each node's answer: what it sent until its SYSTEM_TIME
        echo, by robot id."""
        self._can_read()
        pending: dict[int, R] = {}
        for r in self.robots:
            if r.alive and r.radio is not None:
                self._send(r, self.mod.MAVLink_system_time_message(0, t_ms), control=True)
                r.radio.flush()
                pending[r.radio.master] = r
        msgs = self._collect(pending, lambda m: m.get_type() == "SYSTEM_TIME"
                             and m.time_boot_ms == t_ms, "tick")
        if self.sup.counts_instructions:
            self._count_instructions(t_ms, msgs)
        return msgs

    def _count_instructions(self, t_ms: int, msgs: dict[int, list[Any]]) -> None:
        """Reads the counters of the idle nodes (every one has answered the
        tick) after the tick before each control step's and after the
        step's: a step's count is what its node did in between (the step
        tick's CAN frames, pose and SYSTEM_TIME read, the step, its
        telemetry and CAN frames sent), less the idle-loop turns its SysTick
        woke meanwhile (qemu_node.step_count, at the cost measured once per
        node start on the idle node)."""
        period = int(getattr(self, "period_ms", 0))
        tick = int(getattr(getattr(self, "cfg", None), "tick_ms", 0))
        if period <= 0 or tick <= 0:
            return
        alive = [r for r in self.robots if r.alive]
        if (t_ms + tick) % period == 0:
            costs = self.sup.idle_costs([r.rid for r in alive])
            self._count_start = {}
            for r in alive:
                c = self.sup.counter(r.rid)
                if c is not None and r.rid in costs:
                    self._count_start[r.rid] = (r.starts, c, costs[r.rid])
        elif t_ms % period == 0:
            for r in alive:
                start = self._count_start.pop(r.rid, None)
                c1 = self.sup.counter(r.rid)
                if start is None or c1 is None or start[0] != r.starts or not any(
                        m.get_type() in STEP_MESSAGES for m in msgs.get(r.rid, ())):
                    continue
                _, c0, cost = start
                n = step_count(c0, c1, cost)
                self.step_instructions.setdefault(r.rid, []).append(n)
                self.step_counts.append((r.rid, t_ms, n, c1[0] - c0[0], c1[1] - c0[1], cost))

    def write_instructions(self, path: Path) -> None:
        """Every step's count as CSV, for a target that counts them: robot,
        t_s, instructions (the node's work), and what they come from: the
        instruction counter's difference, the SysTick wake-ups in the
        window and the idle cost of one."""
        if not self.sup.counts_instructions:
            return
        path.write_text("robot,t_s,instructions,icount_delta,systick_wakes,idle_cost\n" + "".join(
            f"{r},{t / 1000.0:.3f},{n},{d},{w},{c:.1f}\n"
            for r, t, n, d, w, c in sorted(self.step_counts)))

    def instruction_block(self, period_ms: int) -> dict[str, Any] | None:
        """Instructions per control step, per node, from the target's counter
        (None for a target without one): min, median, max over the steps,
        and their share of the control period on a BOARD_HZ core executing
        one instruction per cycle (counted as :meth:`_count_instructions`
        says)."""
        if not self.sup.counts_instructions:
            return None
        board_hz = self.board_hz
        cycles = board_hz * period_ms / 1000.0
        per = []
        for rid in sorted(self.step_instructions):
            v = np.array(self.step_instructions[rid], dtype=np.int64)
            per.append({"robot": rid, "steps": len(v), "min": int(v.min()),
                        "median": float(np.median(v)), "max": int(v.max()),
                        "period_share": float(np.median(v)) / cycles})
        allv = np.array([n for x in self.step_instructions.values() for n in x], dtype=np.int64)
        costs = [c for *_, c in self.step_counts]
        return {
            "counter": "QEMU icount (-icount shift=0): instructions executed by the node, less "
                       "its idle loop's SysTick wake-ups",
            "window": "the control step's tick: from the node's answer to the tick before to "
                      "its answer to the step's (the tick's CAN frames, pose and SYSTEM_TIME "
                      "read, the step, its telemetry and CAN frames sent)",
            "idle_wakeup_instructions": float(np.median(costs)) if costs else None,
            "board_hz": board_hz, "cpi_assumed": 1, "period_ms": period_ms,
            "per_step": "instructions.csv",
            "min": int(allv.min()) if allv.size else None,
            "median": float(np.median(allv)) if allv.size else None,
            "max": int(allv.max()) if allv.size else None,
            "period_share_median": float(np.median(allv)) / cycles if allv.size else None,
            "period_share_max": float(allv.max()) / cycles if allv.size else None,
            "per_node": per,
            # steps that would not finish within their period on the board: a failure
            "overruns": [{"robot": r, "t_s": t / 1000.0, "instructions": n}
                         for r, t, n, *_ in sorted(self.step_counts) if n > cycles],
        }

    @property
    def board_hz(self) -> int:
        """The clock of the nodes' board (qemu_node.BOARD_HZ, by program)."""
        program = self.sup.binary.stem
        if program not in qemu_node.BOARD_HZ:
            raise ValueError(f"{self.sup.binary}: no board clock known for node program "
                             f"{program!r} (known: {', '.join(sorted(qemu_node.BOARD_HZ))})")
        return qemu_node.BOARD_HZ[program]

    def stack_block(self) -> dict[str, Any] | None:
        """The stack high-water mark of each node, measured by painting
        (Supervisor._read_stack), against its stack region; None for a
        target that does not paint."""
        region = self.sup.stack_region_bytes
        if region is None:
            return None
        used = self.sup.stack_used
        per = [{"robot": r, "high_water_bytes": used[r], "margin_bytes": region - used[r]}
               for r in sorted(used)]
        return {
            "method": "stack region painted at reset (hal_mcu.c), read back through QEMU's "
                      "monitor when the node ends; the lowest changed word is the mark",
            "region_bytes": region,
            "high_water_bytes_max": max((p["high_water_bytes"] for p in per), default=None),
            "margin_bytes_min": min((p["margin_bytes"] for p in per), default=None),
            "per_node": per,
        }

    def _close_links(self) -> None:
        """At the end of a run: radios, nodes, buses and logs closed."""
        for r in self.robots:
            self._close_radio(r)
        self.sup.stop_all()
        for r in self.robots:
            r.bus.shutdown()
        self.can_log.stop()
        self.tlog.close()
        if self.udp is not None:
            self.udp.close()


# ---------------------------------------------------------------- command line
def add_run_arguments(ap: argparse.ArgumentParser, *, scenario: str, binary: Path,
                      steps_help: str, inject_example: str) -> None:
    """The options both HIL programs take."""
    ap.add_argument("--scenario", default=scenario)
    ap.add_argument("--out", type=Path, default=None, help="run directory (default runs/hil-NAME)")
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--steps", type=int, default=None, help=f"{steps_help} (default: the "
                    "scenario's)")
    ap.add_argument("--target", choices=TARGETS, default="host",
                    help="what runs each node: its host build (default) or its Cortex-M3 image "
                    "under qemu-system-arm -M mps2-an385 -icount shift=0")
    ap.add_argument("--binary", type=Path, default=None,
                    help=f"the node program (default: {binary.name}'s host build for --target "
                    "host, its Cortex-M3 image for cortex-m3)")
    ap.set_defaults(host_binary=binary)
    ap.add_argument("--fault", type=fault_arg, action="append", default=[],
                    help="ROBOT:kill|revive|signal:AT_S[:SIGNAME] (repeatable)")
    ap.add_argument("--udp", action="append", default=None,
                    help="udpout endpoint HOST:PORT for the telemetry, repeatable (default "
                    "127.0.0.1:14550; '' for none)")
    ap.add_argument("--inject", action="append", default=[], metavar="NAME=VALUE",
                    help=f"override a [hil] field of the scenario, e.g. {inject_example} "
                    "(repeatable)")
    ap.add_argument("--gcs-key", type=Path, default=None, metavar="FILE",
                    help="ground-station signing key (64 hex digits): commands on the UDP "
                    "socket signed with it are taken (hil/lockstep/gcs_bridge.py); without it "
                    "none is")
    ap.add_argument("--can-log", choices=sorted(CAN_LOGS), default=CAN_LOG_DEFAULT,
                    help="the CAN log's format: python-can's ASC text (can.asc, the default) "
                    "or its BLF binary, zlib-compressed (can.blf)")
    ap.add_argument("--no-progress", action="store_true")


@dataclass(frozen=True)
class RunOptions:
    """What the common options come to for one scenario."""

    seed: int
    steps: int
    udp: list[Endpoint]
    gcs_key: bytes | None
    out: Path
    target: str = "host"
    binary: Path | None = None  # the node program for the target
    can_log: str = CAN_LOG_DEFAULT  # the CAN log's format (CAN_LOGS)


def run_options(args: argparse.Namespace, name: str, n_robots: int, seed: int,
                steps: int) -> RunOptions:
    """The common options checked against the scenario (its name, robot
    count, seed and length as defaults); ValueError names a bad one."""
    for f in args.fault:
        if not 1 <= f.robot <= n_robots:
            raise ValueError(f"--fault robot {f.robot}: expected 1..{n_robots}")
    steps = steps if args.steps is None else args.steps
    if steps < 1:
        raise ValueError("--steps must be >= 1")
    gcs_key = None
    if args.gcs_key is not None:
        try:
            gcs_key = signing.read_private_key_file(args.gcs_key)
        except (OSError, ValueError) as e:
            raise ValueError(f"--gcs-key {args.gcs_key}: {e}") from None
    target = getattr(args, "target", "host")
    binary = args.binary
    if binary is None:
        host = getattr(args, "host_binary", None)
        try:
            binary = host if target == "host" else board_image(target, node_program(host))
        except TargetError as e:
            raise ValueError(f"{name} on target {target}: {e}") from None
    return RunOptions(seed=seed if args.seed is None else args.seed, steps=steps,
                      udp=parse_endpoints(args.udp), gcs_key=gcs_key,
                      out=args.out or Path("runs") / f"hil-{name}", target=target,
                      binary=binary, can_log=getattr(args, "can_log", CAN_LOG_DEFAULT))


def node_program(host_binary: Path | None) -> str:
    """The node program a host binary is (its name: swarmbot, quad)."""
    name = host_binary.name if host_binary is not None else ""
    known = sorted({p for b in BOARDS.values() for p in b.images})
    if name not in known:
        raise ValueError(f"no board image of the node program {name!r} (known: "
                         f"{', '.join(known)})")
    return name


def print_instructions(summary: dict[str, Any]) -> None:
    """The summary's line for the instructions per control step (targets
    that count them)."""
    ins = summary["nodes"].get("instructions_per_step")
    if not ins or ins.get("median") is None:
        return
    print(f"  instructions / step   {ins['min']:,} / {ins['median']:,.0f} / {ins['max']:,} "
          f"(min / median / max); median {ins['period_share_median'] * 100:.2f} % of the "
          f"{ins['period_ms']} ms period at {ins['board_hz'] / 1e6:.0f} MHz, CPI 1 assumed")
    for o in ins["overruns"][:5]:
        print(f"  OVERRUN robot {o['robot']} at {o['t_s']:.2f} s: {o['instructions']:,} "
              f"instructions > the {ins['period_ms']} ms period at {ins['board_hz'] / 1e6:.0f} MHz")
    st = summary["nodes"].get("stack")
    if st and st.get("high_water_bytes_max") is not None:
        print(f"  stack (painted)       {st['high_water_bytes_max']:,} of {st['region_bytes']:,} B "
              f"used at most; margin {st['margin_bytes_min']:,} B")


def overruns(summary: dict[str, Any]) -> list[dict[str, Any]]:
    """The control steps that would overrun their period on the board (a
    failure of the run), from the summary's instruction counts."""
    ins = summary["nodes"].get("instructions_per_step")
    return list(ins["overruns"]) if ins else []


def print_crashes(summary: dict[str, Any]) -> None:
    """The summary's lines for the nodes that crashed."""
    for cr in summary["nodes"]["crashes"]:
        print(f"  CRASH robot {cr['robot']} at {cr['t_s']:.2f} s: "
              f"{cr['signal'] or 'exit ' + str(cr['returncode'])}; "
              f"{(cr['output'].strip().splitlines() or ['(no output)'])[-1]}")
