"""Benchmarks of the hardware-in-the-loop harness (``make bench``).

Prints Markdown tables, each with the machine it ran on:

1. Lockstep real-time factor of the SwarmBot HIL (hil/hil_run.py) on
   swarmbot-sim16 and on the same scenario scaled to more robots at the same
   density (the square arena, the basis centres and widths scaled by
   sqrt(N / 16); IR range, rates and everything else as in sim16), with the
   tick loop's wall time split into the harness's own work and the time it
   waits for the nodes' answers (select), and the CPU time of the node
   processes and the shadow check's worker.
2. The same small run on every target side by side: the host build and
   each board's image under QEMU (cortex-m3, arm7tdmi): real-time factor,
   its ratio to the host's, and QEMU's host CPU per emulated instruction.
3. The quad-rotor HIL (hil/hil_quad.py, quad3-failures) when it exists.
4. Log bytes per simulated minute per robot of a swarmbot-sim16 run: the
   CAN log as ASC text and as BLF (python-can's binary, compressed), and
   the MAVLink tlog.
5. Latency, wall time, from an overhead-camera pose leaving the harness
   (written to the node's radio pty) to the node's resulting MOTOR_CMD
   readable on its CAN stream: lockstep (the pose with a SYSTEM_TIME at a
   motor-task instant, one node, and 16 nodes served at once) and
   free-running (the node on its own clock: the command comes at the next
   100 ms motor task, so the latency is mostly the wait for it).

Nothing is asserted; the numbers depend on the machine and its load.
Run from the repository root: ``.venv/bin/python -m tools.bench_hil``.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import math
import os
import platform
import resource
import select
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from covwire import can_db, can_stream, mavlink_dialect, ned, params
from hil.links.link_can import CAN_LOG_DEFAULT, CAN_LOGS, EmulatedCanBus
from hil.links.link_serial import PtyLink
from hil.lockstep.qemu_node import TARGETS, board_image
from hil.lockstep.supervisor import NODE_BINARY, Supervisor
from hil.scenarios import scenario as scen
from tools.bench_common import REPO

ID_MOTOR_CMD = can_db.frame_id("MOTOR_CMD", "swarmbot_motor")
# the node's default motor-task period, from its parameter spec
MOTOR_MS = int(params.spec("swarmbot")["NODE_MOTOR_MS"].default)


# ---------------------------------------------------------------- machine


def machine() -> str:
    """One line: CPU model, cores usable, load average, Python."""
    model = "?"
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    la = os.getloadavg()
    return (f"machine: {model}, {os.cpu_count()} cores ({usable} usable), load average "
            f"{la[0]:.2f} / {la[1]:.2f} / {la[2]:.2f} at the start, Python "
            f"{platform.python_version()}")


def table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


# ---------------------------------------------------------------- scenarios


def scaled_sim16(n: int) -> scen.CoverageScenario:
    """swarmbot-sim16 with ``n`` robots at its density: the arena, the basis
    centres and the basis widths scaled by sqrt(n / 16) about the origin; the
    true a, IR range and every rate as in sim16."""
    sc = scen.load("swarmbot-sim16")
    assert isinstance(sc, scen.CoverageScenario)
    if n == sc.n_robots:
        return sc
    s = math.sqrt(n / sc.n_robots)
    p = replace(sc.params, env=sc.params.env * s, mu=sc.params.mu * s,
                sigma=sc.params.sigma * s)
    return replace(sc, name=f"{sc.name}-scaled{n}", n_robots=n, params=p)


# ---------------------------------------------------------------- RTF


@dataclass
class RtfRow:
    n: int
    steps: int
    sim_s: float
    loop_wall_s: float
    drain_s: float
    total_wall_s: float
    wait_s: float
    harness_cpu_s: float
    child_cpu_s: float
    shadow_ok: bool
    neighbours: float
    note: str = ""
    instructions: int = 0  # a board target: instructions counted in the nodes' step windows

    @property
    def rtf(self) -> float:
        wall = self.loop_wall_s + self.drain_s
        return self.sim_s / wall if wall > 0 else float("nan")


@contextlib.contextmanager
def _patched(obj: Any, name: str, make: Callable[[Any], Any]) -> Iterator[None]:
    """``obj.name`` wrapped by ``make`` for the block (left alone if absent)."""
    if not hasattr(obj, name):
        yield
        return
    old = getattr(obj, name)
    setattr(obj, name, make(old))
    try:
        yield
    finally:
        setattr(obj, name, old)


def time_finish(loop_end: list[float], cpu: list[float]) -> Callable[[Any], Any]:
    def make(f: Any) -> Any:
        def w(self: Any, *a: Any, **k: Any) -> Any:
            if not loop_end:
                loop_end.append(time.perf_counter())
                cpu.append(time.process_time())
            return f(self, *a, **k)
        return w
    return make


def hil_rtf(n: int, steps: int, seed: int, out: Path, target: str = "host",
            can_log: str = CAN_LOG_DEFAULT) -> RtfRow:
    """One lockstep HilRun of the scaled scenario, timed from its first tick
    to the end of its shadow check (the loop, then the worker finishing the
    steps handed to it; node start-up, configuration and the run record
    excluded), with the select() waits in the loop summed; ``target``: what
    runs the nodes (a board's image under QEMU, or the host build);
    ``can_log``: the CAN log's format."""
    from hil import hil_run
    from hil.shadow import shadow as shadow_mod

    sc = scaled_sim16(n)
    ticks: list[float] = []
    waits = [0.0]
    drain = [0.0]
    loop_end: list[float] = []

    def time_drain(f: Any) -> Any:
        # the shadow check's worker finishing what the loop handed it: part of the run
        def w(self: Any, *a: Any, **k: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return f(self, *a, **k)
            finally:
                if ticks and not loop_end:
                    loop_end.append(t0)
                    cpu.append(time.process_time())
                if loop_end:
                    drain[0] += time.perf_counter() - t0
        return w

    cpu: list[float] = []

    def time_ticks(f: Any) -> Any:
        def w(self: Any, *a: Any, **k: Any) -> Any:
            ticks.append(time.perf_counter())
            if len(cpu) == 0:
                cpu.append(time.process_time())
            return f(self, *a, **k)
        return w

    def time_select(f: Any) -> Any:
        def w(*a: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return f(*a)
            finally:
                if ticks:
                    waits[0] += time.perf_counter() - t0
        return w

    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    note = ""
    with _patched(hil_run.HilRun, "_sensors", time_ticks), \
            _patched(select, "select", time_select), \
            _patched(hil_run.HilRun, "_finish", time_finish(loop_end, cpu)), \
            _patched(shadow_mod.ShadowCheck, "_sync", time_drain):
        try:
            binary = NODE_BINARY if target == "host" else board_image(target, "swarmbot")
            res = hil_run.HilRun(sc, out, seed, steps, udp=None, progress=False,
                                 metric_stride=max(1, steps), binary=binary,
                                 target=target, can_log=can_log).run()
        except hil_run.HilSetupError as e:
            return RtfRow(n, steps, 0.0, 0.0, 0.0, time.perf_counter() - t0, 0.0, 0.0, 0.0,
                          False, 0.0, f"not run: {e}")
    total = time.perf_counter() - t0
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    s = res.summary
    t_end = loop_end[0] if loop_end else time.perf_counter()
    sim_s = len(ticks) * sc.hil.tick_ms / 1000.0
    ir = s["links"]["ir"]["sightings"]
    ir_frames = n * sc.hil.ir_rate_hz * max(sim_s, 1e-9)
    if s["nodes"]["crashes"]:
        note = f"{len(s['nodes']['crashes'])} node crash(es)"
    counted = 0
    if (out / "instructions.csv").is_file():
        rows = (out / "instructions.csv").read_text().splitlines()[1:]
        counted = sum(int(r.split(",")[3]) for r in rows)
    return RtfRow(n, steps, sim_s, t_end - ticks[0] if ticks else 0.0, drain[0], total, waits[0],
                  cpu[1] - cpu[0] if len(cpu) > 1 else 0.0,
                  (ru1.ru_utime + ru1.ru_stime) - (ru0.ru_utime + ru0.ru_stime),
                  bool(s["reference_check"]["passed"]), ir / ir_frames, note, counted)


def targets_table(n: int, steps: int, seed: int, work: Path) -> str:
    """The same run on every target (host build, each board's image under
    QEMU), side by side, measured one after the other in this run."""
    rows = []
    host_rtf = float("nan")
    for target in TARGETS:
        r = hil_rtf(n, steps, seed, work / f"target-{target}", target)
        if r.note.startswith("not run"):
            rows.append([target, "-", "-", "-", "-", "-", "-", r.note])
            continue
        if target == "host":
            host_rtf = r.rtf
        per = f"{r.child_cpu_s / r.instructions * 1e9:.0f}" if r.instructions else "-"
        rows.append([target, f"{r.sim_s:.1f}", f"{r.loop_wall_s + r.drain_s:.2f}",
                     f"{r.rtf:.3f}", f"{r.rtf / host_rtf:.3f}", f"{r.child_cpu_s:.2f}",
                     f"{r.instructions:,}" if r.instructions else "-", per,
                     ("shadow passed" if r.shadow_ok else "shadow FAILED")
                     + (f"; {r.note}" if r.note else "")])
    cap = (f"One run per target of sim16 scaled to N = {n} ({steps} control steps, seed "
           f"{seed}), timed as the table above (loop + drain). 'x host': the target's RTF over "
           "the host build's, in this run. 'child CPU s': the node processes (QEMU for a "
           "board) and the shadow-check worker. 'counted instructions': what the nodes "
           "executed in their control-step windows (QEMU's icount, instructions.csv); "
           "'CPU ns / instr.' divides the child CPU by it, an upper bound on QEMU's cost per "
           "emulated instruction (the idle loop's and the configuration's instructions are "
           "not counted, their CPU is).")
    hdr = ["target", "sim s", "wall s", "RTF", "x host", "child CPU s", "counted instructions",
           "CPU ns / instr.", "check"]
    return cap + "\n\n" + table(hdr, rows)


def log_table(steps: int, seed: int, work: Path) -> str:
    """Bytes each log of a swarmbot-sim16 run takes per simulated minute per
    robot: the run once per CAN log format (the runs identical but for the
    log, tests/hil/links/test_can_log.py), the tlog from the first."""
    n = 16
    rows = []
    tlog: tuple[int, float] | None = None
    for fmt in sorted(CAN_LOGS):
        out = work / f"logs-{fmt}"
        r = hil_rtf(n, steps, seed, out, can_log=fmt)
        if r.note.startswith("not run"):
            rows.append([f"CAN log, {fmt.upper()}", CAN_LOGS[fmt], "-", "-", "-", r.note])
            continue
        size = (out / CAN_LOGS[fmt]).stat().st_size
        per = size / (r.sim_s / 60.0) / n
        rows.append([f"CAN log, {fmt.upper()}", CAN_LOGS[fmt], f"{size:,}", f"{per:,.0f}",
                     f"{per * n * 250.0 / 60.0 / 1e6:.1f}", f"{r.rtf:.2f}"])
        if tlog is None:
            tlog = ((out / "mavlink.tlog").stat().st_size, r.sim_s)
    if tlog is not None:
        per = tlog[0] / (tlog[1] / 60.0) / n
        rows.append(["MAVLink tlog", "mavlink.tlog", f"{tlog[0]:,}", f"{per:,.0f}",
                     f"{per * n * 250.0 / 60.0 / 1e6:.1f}", "-"])
    cap = (f"Log bytes of a swarmbot-sim16 run ({n} robots, {steps} control steps, seed {seed}; "
           "the run once per CAN log format, make hil CANLOG=asc|blf) per simulated minute "
           "per robot, and what that comes to for a 250 s run of the 16. ASC: python-can's "
           "text lines; BLF: its binary log, zlib-compressed 128 kB containers. 'RTF': that "
           "run's real-time factor (as the first table), for the writer's cost.")
    hdr = ["log", "file", "bytes", "bytes / sim min / robot", "MB per 250 s sim16 run", "RTF"]
    return cap + "\n\n" + table(hdr, rows)


def rtf_table(robots: Sequence[int], steps16: int, seed: int, work: Path) -> str:
    rows = []
    for n in robots:
        steps = max(min(steps16, 4), round(steps16 * 16 / max(n, 16)))
        r = hil_rtf(n, steps, seed, work / f"rtf{n}")
        if r.note.startswith("not run"):
            rows.append([str(n), str(steps), "-", "-", "-", "-", "-", "-", "-", "-", r.note])
            continue
        per_tick = r.loop_wall_s / max(1, round(r.sim_s * 50)) * 1e3
        py = r.loop_wall_s - r.wait_s
        rows.append([str(n), str(steps), f"{r.sim_s:.1f}", f"{r.loop_wall_s:.2f}",
                     f"{r.drain_s:.2f}", f"{r.rtf:.2f}", f"{per_tick:.2f}",
                     f"{py / r.loop_wall_s * 100:.0f} % / {r.wait_s / r.loop_wall_s * 100:.0f} %",
                     f"{r.harness_cpu_s:.2f}", f"{r.child_cpu_s:.2f}", f"{r.neighbours:.1f}",
                     ("shadow passed" if r.shadow_ok else "shadow FAILED")
                     + (f"; {r.note}" if r.note else "")])
    cap = ("Lockstep real-time factor of the SwarmBot HIL (hil/hil_run.py, 20 ms ticks; "
           "RTF = simulated time / (loop + drain): 'loop' is the wall time from the first tick "
           "to the last, 'drain' the wait for the shadow check's worker to finish the steps "
           "handed to it; node start-up, PARAM_SET configuration and the run record are "
           "excluded; 'ms/tick' is loop time per tick). N = 16 is swarmbot-sim16; "
           "larger N is sim16 built in code at the same density (arena, basis centres and "
           "widths scaled by sqrt(N/16); IR range 1.5 m and all rates as sim16), "
           f"seed {seed}. 'harness / wait': the tick loop's wall time in the harness's own "
           "Python work vs. in select() waiting for the nodes' answers. 'harness CPU': the "
           "harness process's CPU time in the loop (below 'loop' when other processes take "
           "its core). 'child CPU': the "
           "node processes and the shadow-check worker (user + system). 'nb': IR sightings "
           "per robot per IR frame.")
    hdr = ["N", "steps", "sim s", "loop s", "drain s", "RTF", "ms/tick", "harness / wait",
           "harness CPU s", "child CPU s",
           "nb", "check"]
    return cap + "\n\n" + table(hdr, rows)


# ---------------------------------------------------------------- split

SPLIT_PARTS: tuple[tuple[str, str, str, bool], ...] = (
    # (module, Class.method, label, top level of the loop)
    ("hil.hil_run", "HilRun._sensors", "IR ring and light sensor -> CAN frames", True),
    ("hil.links.link_can", "EmulatedCanBus.tick", "CAN buses: arbitration, streams, ASC log", True),
    ("hil.hil_run", "HilRun._node_frames", "node frames: motor board, IR relay", True),
    ("hil.hil_run", "HilRun._tick_nodes", "radio tick (the five rows below and the rest)", True),
    ("hil.hil_run", "HilRun._send", "  MAVLink pack + queue (pose, SYSTEM_TIME)", False),
    ("hil.links.link_serial", "PtyLink.flush", "  pty writes", False),
    ("select", "select", "  waiting for the nodes' answers (select)", False),
    ("hil.links.link_serial", "PtyLink.read", "  pty reads + MAVLink parsing", False),
    ("hil.shadow.shadow", "ShadowCheck.flush", "  shadow check hand-off to its worker", False),
    ("hil.world.world_unicycle", "UnicycleWorld.step", "unicycle world", True),
)


def split_table(steps: int, seed: int, work: Path) -> str:
    """Where a sim16 run's tick loop spends its wall and CPU time."""
    import importlib

    from hil import hil_run

    sc = scaled_sim16(16)
    wall: dict[str, float] = {}
    cpu: dict[str, float] = {}
    calls: dict[str, int] = {}
    state = {"in": False, "t0": 0.0, "c0": 0.0, "t1": 0.0, "c1": 0.0}

    def timed(label: str) -> Callable[[Any], Any]:
        def make(f: Any) -> Any:
            def w(*a: Any, **k: Any) -> Any:
                if label.startswith("IR ring") and not state["in"]:
                    state.update({"in": True, "t0": time.perf_counter(),
                                  "c0": time.process_time()})
                if not state["in"]:
                    return f(*a, **k)
                t0, c0 = time.perf_counter(), time.process_time()
                try:
                    return f(*a, **k)
                finally:
                    wall[label] = wall.get(label, 0.0) + time.perf_counter() - t0
                    cpu[label] = cpu.get(label, 0.0) + time.process_time() - c0
                    calls[label] = calls.get(label, 0) + 1
            return w
        return make

    def finish(f: Any) -> Any:
        def w(self: Any, *a: Any, **k: Any) -> Any:
            if state["in"]:
                state.update({"in": False, "t1": time.perf_counter(), "c1": time.process_time()})
            return f(self, *a, **k)
        return w

    with contextlib.ExitStack() as stack:
        for mod, attr, label, _top in SPLIT_PARTS:
            owner: Any = importlib.import_module(mod)
            *path, name = attr.split(".")
            for part in path:
                owner = getattr(owner, part)
            stack.enter_context(_patched(owner, name, timed(label)))
        stack.enter_context(_patched(hil_run.HilRun, "_finish", finish))
        hil_run.HilRun(sc, work / "split", seed, steps, udp=None, progress=False,
                       metric_stride=max(1, steps)).run()
    loop_w, loop_c = state["t1"] - state["t0"], state["c1"] - state["c0"]
    ticks = max(1, calls.get(SPLIT_PARTS[0][2], 1))
    rows = []
    for _mod, _attr, label, _top in SPLIT_PARTS:
        if label in wall:
            rows.append([label, f"{wall[label]:.3f}", f"{wall[label] / loop_w * 100:.0f} %",
                         f"{cpu[label]:.3f}", f"{wall[label] / ticks * 1e6:.0f}"])
    top_w = sum(wall.get(lb, 0.0) for _m, _a, lb, top in SPLIT_PARTS if top)
    top_c = sum(cpu.get(lb, 0.0) for _m, _a, lb, top in SPLIT_PARTS if top)
    rows.append(["rest of the loop (fault schedule, pose records, ...)",
                 f"{loop_w - top_w:.3f}", f"{(loop_w - top_w) / loop_w * 100:.0f} %",
                 f"{loop_c - top_c:.3f}", f"{(loop_w - top_w) / ticks * 1e6:.0f}"])
    rows.append(["tick loop in all", f"{loop_w:.3f}", "100 %", f"{loop_c:.3f}",
                 f"{loop_w / ticks * 1e6:.0f}"])
    cap = (f"Where the tick loop of a swarmbot-sim16 run ({steps} steps, {ticks} ticks, seed "
           f"{seed}, lockstep, no UDP) spends its time: wall and harness CPU seconds per part "
           "(each part's methods wrapped with timers, which adds ~1 us per call; indented rows "
           "are inside 'radio tick'). The shadow check's reference steps run in its worker "
           "process, on the other core; wall above CPU is time the harness was not running "
           "(waiting, or its core taken by the nodes, the worker or other load).")
    return cap + "\n\n" + table(["part", "wall s", "share", "CPU s", "us/tick"], rows)


# ---------------------------------------------------------------- quad


def quad_table(seed: int, work: Path, steps: int) -> str:
    cap = "Quad-rotor HIL (hil/hil_quad.py) on quad3-failures, lockstep."
    if importlib.util.find_spec("hil.hil_quad") is None:
        return cap + "\n\n" + table(["scenario", "RTF", "note"],
                                    [["quad3-failures", "-", "not available: no hil/hil_quad.py"]])
    out = work / "quad"
    cmd = [sys.executable, "-m", "hil.hil_quad", "--scenario", "quad3-failures", "--out",
           str(out), "--seed", str(seed), "--steps", str(steps), "--no-progress"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=600,
                          stdin=subprocess.DEVNULL, check=False)
    wall = time.perf_counter() - t0
    import json

    try:
        s = json.loads((out / "summary.json").read_text())
        m = s.get("metrics", {})
        rtf = m.get("real_time_factor")
        row = ["quad3-failures", str(steps), f"{s.get('sim_time_s', 0.0):.1f}",
               f"{rtf:.2f}" if isinstance(rtf, (int, float)) else "-", f"{wall:.1f}",
               f"exit {proc.returncode}"]
    except (OSError, ValueError) as e:
        tail = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
        row = ["quad3-failures", str(steps), "-", "-", f"{wall:.1f}",
               f"not available: {e.__class__.__name__}; exit {proc.returncode}: {tail}"]
    return cap + " RTF as hil_quad reports it (its own wall clock).\n\n" + table(
        ["scenario", "steps", "sim s", "RTF", "process wall s", "note"], [row])


# ---------------------------------------------------------------- latency


@dataclass
class Driven:
    """A node the latency bench drives directly (no HilRun)."""

    rid: int
    radio: PtyLink
    bus: EmulatedCanBus
    sock: socket.socket
    dec: can_stream.Decoder


def _start_nodes(n: int, rundir: Path, lockstep: bool,
                 binary: Path = NODE_BINARY) -> tuple[Supervisor, list[Driven]]:
    sup = Supervisor(rundir, binary=binary)
    nodes = []
    for rid in range(1, n + 1):
        radio = PtyLink(rid)
        bus = EmulatedCanBus(rid)
        sup.start(rid, radio.slave, bus.node_fd, lockstep=lockstep)
        radio.close_slave()
        bus.release_node_end()
        assert bus._sock is not None
        nodes.append(Driven(rid, radio, bus, bus._sock, can_stream.Decoder()))
    return sup, nodes


def _stop_nodes(sup: Supervisor, nodes: list[Driven]) -> None:
    for d in nodes:
        d.radio.close()
    sup.stop_all()
    for d in nodes:
        d.bus.shutdown()


def _pose_bytes(mav: Any, mod: Any, t_us: int, x: float, y: float) -> bytes:
    n, e = ned.en_to_ned(x, y)
    return bytes(mod.MAVLink_att_pos_mocap_message(t_us, ned.quat_from_heading(0.3), n, e,
                                                   0.0).pack(mav))


def _wait_motor(nodes: list[Driven], t0: dict[int, float], timeout: float) -> dict[int, float]:
    """Wall latency of each node's next MOTOR_CMD after its t0 (drains the
    radio links too, so that no pty fills)."""
    got: dict[int, float] = {}
    by_fd = {d.sock.fileno(): d for d in nodes}
    radios = {d.radio.master: d for d in nodes}
    deadline = time.perf_counter() + timeout
    while len(got) < len(nodes) and time.perf_counter() < deadline:
        ready, _, _ = select.select([*by_fd, *radios], [], [], 0.5)
        now = time.perf_counter()
        for fd in ready:
            if fd in radios:
                with contextlib.suppress(OSError):
                    os.read(fd, 65536)
                continue
            d = by_fd[fd]
            data = d.sock.recv(65536)
            for f in d.dec.feed(data):
                if f.arbitration_id == ID_MOTOR_CMD and d.rid not in got:
                    got[d.rid] = now - t0[d.rid]
    return got


def latency_lockstep(n: int, samples: int, work: Path) -> list[float]:
    mod = mavlink_dialect.load()
    mav = mavlink_dialect.mavlink(255, 190)
    sup, nodes = _start_nodes(n, work / f"lat-lock{n}", lockstep=True)
    rng = np.random.default_rng(7)
    out: list[float] = []
    try:
        for k in range(samples + 2):
            t_ms = (k + 1) * MOTOR_MS
            t0: dict[int, float] = {}
            for d in nodes:
                buf = _pose_bytes(mav, mod, t_ms * 1000, *rng.uniform(0.2, 2.2, 2)) + bytes(
                    mod.MAVLink_system_time_message(0, t_ms).pack(mav))
                t0[d.rid] = time.perf_counter()
                os.write(d.radio.master, buf)
            got = _wait_motor(nodes, t0, 5.0)
            if k >= 2:  # the first ticks: start-up (time becomes valid)
                out += list(got.values())
    finally:
        _stop_nodes(sup, nodes)
    return out


def latency_free(samples: int, work: Path) -> list[float]:
    mod = mavlink_dialect.load()
    mav = mavlink_dialect.mavlink(255, 190)
    sup, nodes = _start_nodes(1, work / "lat-free", lockstep=False)
    d = nodes[0]
    rng = np.random.default_rng(8)
    out: list[float] = []
    try:
        _wait_motor(nodes, {1: time.perf_counter()}, 5.0)  # running
        for _ in range(samples):
            time.sleep(float(rng.uniform(0.0, MOTOR_MS / 1000.0)))  # a random motor phase
            buf = _pose_bytes(mav, mod, int(time.monotonic() * 1e6), *rng.uniform(0.2, 2.2, 2))
            t0 = {1: time.perf_counter()}
            os.write(d.radio.master, buf)
            got = _wait_motor(nodes, t0, 2.0)
            out += list(got.values())
    finally:
        _stop_nodes(sup, nodes)
    return out


def _pct(v: Sequence[float]) -> list[str]:
    if not v:
        return ["-", "-", "-", "-"]
    a = np.asarray(v) * 1e3
    return [f"{np.median(a):.3f}", f"{np.percentile(a, 90):.3f}", f"{np.percentile(a, 99):.3f}",
            f"{a.max():.3f}"]


def latency_table(samples: int, free_samples: int, work: Path) -> str:
    rows = []
    one = latency_lockstep(1, samples, work)
    rows.append(["lockstep, 1 node", str(len(one)), *_pct(one)])
    many = latency_lockstep(16, max(1, samples // 16), work)
    rows.append(["lockstep, 16 nodes served at once", str(len(many)), *_pct(many)])
    free = latency_free(free_samples, work)
    rows.append(["free-running, 1 node", str(len(free)), *_pct(free)])
    cap = ("Latency (wall ms) from an ATT_POS_MOCAP pose written to a node's radio pty to "
           "that node's next MOTOR_CMD readable on its CAN stream (the host node "
           "build/node/host/swarmbot driven directly through hil/links/link_serial.py and "
           "hil/links/link_can.py, no world, no shadow check). Lockstep: the pose goes with a "
           "SYSTEM_TIME at a motor-task instant (every 100 ms of simulated time), so the "
           "command is computed from that pose at once; with 16 nodes, all 16 ptys are "
           "written and then every node's command awaited (two cores shared). Free-running: "
           "the node keeps its own clock and sends its command at its next 100 ms motor "
           "task, the pose written at a random phase: the latency is mostly that wait "
           "(expected median ~50 ms).")
    return cap + "\n\n" + table(["case", "samples", "median", "p90", "p99", "max"], rows)


# ---------------------------------------------------------------- main


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tools.bench_hil", description=__doc__.split(
        "\n\n")[0])
    ap.add_argument("--robots", type=int, nargs="+", default=[16, 32, 64, 128],
                    help="swarm sizes of the RTF table (default 16 32 64 128)")
    ap.add_argument("--steps", type=int, default=40,
                    help="control steps at N = 16 (scaled down as 16/N above, at least 4)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--latency-samples", type=int, default=300)
    ap.add_argument("--free-samples", type=int, default=100)
    ap.add_argument("--quad-steps", type=int, default=20)
    ap.add_argument("--no-quad", action="store_true")
    ap.add_argument("--no-latency", action="store_true")
    ap.add_argument("--target-robots", type=int, default=4,
                    help="robots of the per-target table (default 4)")
    ap.add_argument("--target-steps", type=int, default=4,
                    help="control steps of the per-target table (default 4)")
    ap.add_argument("--no-targets", action="store_true")
    ap.add_argument("--no-logs", action="store_true")
    ap.add_argument("--work", type=Path, default=None, help="run directories (default: a temp dir)")
    args = ap.parse_args(argv)
    if any(n < 1 for n in args.robots) or args.steps < 1 or args.latency_samples < 1 \
            or args.free_samples < 1 or args.target_robots < 1 or args.target_steps < 1:
        ap.error("--robots, --steps, --latency-samples, --free-samples, --target-robots and "
                 "--target-steps must be >= 1")
    if not NODE_BINARY.is_file():
        print(f"error: {NODE_BINARY}: no node binary (run `make firmware`)", file=sys.stderr)
        return 2
    os.environ.setdefault("MAVLINK20", "1")
    with contextlib.ExitStack() as stack:
        work = args.work or Path(stack.enter_context(tempfile.TemporaryDirectory(
            prefix="bench-hil-")))
        print("# HIL harness benchmark\n")
        print(machine() + "\n")
        t0 = time.perf_counter()
        print("## Lockstep real-time factor\n")
        print(rtf_table(args.robots, args.steps, args.seed, work) + "\n", flush=True)
        print("## Where the tick loop's time goes (N = 16)\n")
        print(split_table(args.steps, args.seed, work) + "\n", flush=True)
        print("## Log sizes\n")
        if args.no_logs:
            print("(skipped: --no-logs)\n")
        else:
            print(log_table(args.steps, args.seed, work) + "\n", flush=True)
        print("## The boards' images\n")
        if args.no_targets:
            print("(skipped: --no-targets)\n")
        else:
            print(targets_table(args.target_robots, args.target_steps, args.seed, work) + "\n",
                  flush=True)
        print("## Quad-rotor HIL\n")
        if args.no_quad:
            print("(skipped: --no-quad)\n")
        else:
            print(quad_table(args.seed, work, args.quad_steps) + "\n", flush=True)
        print("## Pose-to-command latency\n")
        if args.no_latency:
            print("(skipped: --no-latency)\n")
        else:
            print(latency_table(args.latency_samples, args.free_samples, work) + "\n")
        print(f"({time.perf_counter() - t0:.0f} s in all; {machine()})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
