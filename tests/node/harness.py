"""One node process on the host driven through the HIL's lockstep core
(hil/lockstep/lockstep.py): spawned and watched by its Supervisor, the radio
a PtyLink, the CAN bus an EmulatedCanBus (every frame delivered when it is
sent: no bus-load model), messages out by ``Lockstep._send`` and ticks
answered through ``Lockstep._collect``, everything recorded in the core's
.tlog.  What is left here is the tests' view: what arrived per call
(:class:`Tick`), the node's inputs by name, and the raw radio bytes and CAN
stream for the tests of malformed input.  A node that crashes or hangs
raises RuntimeError with its exit status and output."""

from __future__ import annotations

import contextlib
import os
import select
import shutil
import socket
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from covwire import can_db, can_stream, ned
from hil.links.link_can import EmulatedCanBus
from hil.links.link_serial import PtyLink
from hil.lockstep.lockstep import LinkedRobot, Lockstep
from hil.lockstep.supervisor import NodeReport
from tests.firmware.build_helpers import REPO, describe, make

NODE_SAN = REPO / "build" / "node" / "host-san" / "swarmbot"
NODE = REPO / "build" / "node" / "host" / "swarmbot"
SANITIZER_ENV = {"ASAN_OPTIONS": "detect_leaks=0:abort_on_error=0",
                 "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1"}
BUS_BITRATE = 1_000_000

_built: set[str] = set()


def build_node(target: str = "node-san") -> Path:
    if target not in _built:
        proc = make(target)
        if proc.returncode != 0:
            raise RuntimeError(describe(proc))
        _built.add(target)
    return NODE_SAN if target == "node-san" else NODE


@dataclass
class Tick:
    """What the node sent while the harness waited."""

    msgs: list[Any] = field(default_factory=list)
    frames: list[can_stream.Frame] = field(default_factory=list)

    def of(self, name: str) -> list[Any]:
        return [m for m in self.msgs if m.get_type() == name]

    def add(self, other: Tick) -> Tick:
        self.msgs += other.msgs
        self.frames += other.frames
        return self


class NodeCrashedError(RuntimeError):
    """The node ended on its own, or hung and was killed."""


class NodeView:
    """The tests' view of a node: its inputs by name and the waits, over a
    transport (``send``, ``can_frame``, ``_read``, ``check_alive``)."""

    sysid: int
    mod: Any
    db: Any

    def send(self, msg: Any, mav: Any = None) -> bytes:
        raise NotImplementedError

    def can_frame(self, frame_id: int, data: bytes) -> None:
        raise NotImplementedError

    def _read(self, timeout: float) -> Tick:
        raise NotImplementedError

    def check_alive(self) -> None:
        raise NotImplementedError

    def can(self, name: str, **signals: Any) -> None:
        m = self.db.get_message_by_name(name)
        self.can_frame(m.frame_id, m.encode(signals))

    def collect(self, seconds: float) -> Tick:
        out = Tick()
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            out.add(self._read(max(0.0, end - time.monotonic())))
        return out

    def wait_for(self, name: str, timeout: float = 5.0) -> Tick:
        out = Tick()
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            t = out.add(self._read(max(0.0, end - time.monotonic())))
            if t.of(name):
                # the CAN frames of this tick were written before the message
                return out.add(self._read(0.01))
            self.check_alive()
        raise TimeoutError(f"node {self.sysid}: no {name} within {timeout} s")

    # ------------------------------------------------------------ inputs
    def pose(self, x: float, y: float, heading: float, t_us: int = 0) -> None:
        n, e = ned.en_to_ned(x, y)
        q = ned.quat_from_heading(heading)
        self.send(self.mod.MAVLink_att_pos_mocap_message(t_us, q, n, e, 0.0))

    def phi(self, value: float, seq: int = 0) -> None:
        self.can("LIGHT_PHI", phi=value, seq=seq, status=0)

    def neighbour(self, sender: int, rng: float, bearing: float, quality: int = 200) -> None:
        self.can("IR_RANGE_BEARING", sender=sender, range=rng, bearing=bearing, seq=0,
                 quality=quality)

    def neighbour_ahat(self, sender: int, epoch: int, a_hat_fx: Sequence[int]) -> None:
        m = self.db.get_message_by_name("IR_AHAT_RX")
        for k, v in enumerate(a_hat_fx):
            raw = m.encode({"sender": sender, "epoch": epoch, "index": k,
                            "m_minus_1": len(a_hat_fx) - 1, "reserved": 0, "value": v},
                           scaling=False)
            self.can_frame(m.frame_id, raw)


class Node(NodeView, Lockstep[LinkedRobot]):
    """One node process; close() (or the context manager) stops it."""

    def __init__(
        self,
        sysid: int = 1,
        *,
        lockstep: bool = True,
        armed: bool = True,
        storage: Path | None = None,
        key_file: Path | None = None,
        insecure: bool = False,
        binary: Path | None = None,
        extra: Sequence[str] = (),
    ) -> None:
        self.sysid = sysid
        self.progress_on = False
        self.dir = Path(tempfile.mkdtemp(prefix="covctl-node-"))
        args = [*(["--insecure"] if insecure else []), *extra]
        self._init_links(self.dir, 0, sysid, binary or build_node(), {sysid: args}, None)
        self.sup.env.update(SANITIZER_ENV)
        self.mav = self.gcs  # the harness's (unsigned) identity, 255/190
        self.db = can_db.swarmbot()
        self.radio_log = bytearray()
        bus = EmulatedCanBus(sysid, BUS_BITRATE, mirror=None, listener=self.can_log)
        self.node = LinkedRobot(rid=sysid, bus=bus)
        # the core finds a robot by its id: robots[id - 1]
        self.robots: list[Any] = [None] * (sysid - 1) + [self.node]
        radio = PtyLink(sysid, record=self.radio_log)
        self.sup.start(sysid, radio.slave, bus.node_fd, key_file=key_file, lockstep=lockstep,
                       armed=armed, storage=storage)
        radio.close_slave()
        bus.release_node_end()
        self.node.radio = radio
        self.node.alive = True
        # the raw CAN stream, for frames the bus would not carry (bad CRC, ...)
        self.can_h = socket.socket(fileno=os.dup(bus.fileno()))

    # ------------------------------------------------------------ the core's hooks
    def _start(self, r: LinkedRobot) -> None:
        raise NotImplementedError("one node per Node")

    def _down(self, r: LinkedRobot) -> None:
        r.alive = False

    def _crashed(self, rep: NodeReport) -> None:
        self._down(self.node)
        raise NodeCrashedError(rep.describe())

    # ------------------------------------------------------------ io
    @property
    def radio(self) -> PtyLink:
        assert self.node.radio is not None
        return self.node.radio

    @property
    def bus(self) -> EmulatedCanBus:
        return self.node.bus

    def send(self, msg: Any, mav: Any = None) -> bytes:
        """One message to the node (packed by the harness, or by ``mav``,
        e.g. a signing one)."""
        if mav is None:
            self._send(self.node, msg, control=True)
            self.radio.flush()
            return bytes(msg.get_msgbuf())
        buf = bytes(msg.pack(mav))
        self.write_radio(buf)
        return buf

    def write_radio(self, buf: bytes) -> None:
        """Raw bytes to the node's radio (recorded in the .tlog as sent)."""
        self.radio.queue(buf, faults=False)
        self.tlog.add(self.t_ms * 1000, buf)
        self.radio.flush()

    def _run_bus(self) -> None:
        self.bus.tick(self.t_ms / 1000.0, 1.0)

    def can_frame(self, frame_id: int, data: bytes) -> None:
        self.bus.send_frame(frame_id, data)
        self._run_bus()

    def can_raw(self, data: bytes) -> None:
        self.can_h.sendall(data)

    def _frames(self) -> list[can_stream.Frame]:
        self._run_bus()
        return [can_stream.Frame(i, d, e) for i, d, e in self.bus.recv_frames()]

    def _read(self, timeout: float) -> Tick:
        out = Tick()
        select.select([self.radio.master, self.bus.fileno()], [], [], timeout)
        got = self.radio.read()
        self._record(self.node, got)
        out.msgs += got
        out.frames += self._frames()
        return out

    def tick(self, t_ms: int, timeout: float | None = None) -> Tick:
        """Advances simulated time to t_ms (after the node has read the CAN
        bytes sent so far, as the core's ticks do) and returns everything
        the node sent until it acknowledged the tick."""
        self.t_ms = t_ms
        deadline = time.monotonic() + (timeout or 10.0)
        while self.bus.unread_by_node() > 0 and time.monotonic() < deadline:
            self.check_alive()
            time.sleep(0.0001)
        self._send(self.node, self.mod.MAVLink_system_time_message(0, t_ms), control=True)
        self.radio.flush()
        got = self._collect({self.radio.master: self.node},
                            lambda m: m.get_type() == "SYSTEM_TIME" and m.time_boot_ms == t_ms,
                            "tick")
        return Tick(got[self.sysid], self._frames())

    # ------------------------------------------------------------ life
    def check_alive(self) -> None:
        for rep in self.sup.poll(self.t_ms / 1000.0):
            self._crashed(rep)

    def output(self) -> str:
        log = self.dir / "nodes" / f"robot{self.sysid}.stderr"
        return log.read_text(errors="replace") if log.exists() else ""

    def close(self) -> str:
        """Stops the node (closing its radio link) and returns its output."""
        self._close_radio(self.node)
        self.sup.stop_all()
        self.bus.shutdown()
        with contextlib.suppress(OSError):
            self.can_h.close()
        self.can_log.stop()
        self.tlog.close()
        out = self.output()
        shutil.rmtree(self.dir, ignore_errors=True)
        return out

    def __enter__(self) -> Node:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def write_tlog(self, path: Path) -> None:
        """The radio traffic both ways so far, as the core records it (.tlog:
        big-endian us timestamp + packet)."""
        self.tlog.fh.flush()
        shutil.copyfile(self.dir / "mavlink.tlog", path)
