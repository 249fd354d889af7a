"""Runs one node process on the host over a pty (radio) and a socket pair
(CAN bus, can_stream framing), as the HIL harness will: lockstep ticks,
pymavlink and cantools on the harness side, every radio byte recorded."""

from __future__ import annotations

import contextlib
import os
import select
import socket
import struct
import subprocess
import time
import tty
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from covwire import can_db, can_stream, mavlink_dialect, ned
from covwire.mav_parse import parse_all
from tests.firmware.build_helpers import REPO, describe, make

NODE_SAN = REPO / "build" / "node" / "host-san" / "swarmbot"
NODE = REPO / "build" / "node" / "host" / "swarmbot"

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
    """What the node sent while the harness waited for one tick."""

    msgs: list[Any] = field(default_factory=list)
    frames: list[can_stream.Frame] = field(default_factory=list)

    def of(self, name: str) -> list[Any]:
        return [m for m in self.msgs if m.get_type() == name]


class Node:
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
        self.mod = mavlink_dialect.load()
        self.mav = mavlink_dialect.mavlink(255, 190)
        self.rx = mavlink_dialect.mavlink(255, 190)
        self.db = can_db.swarmbot()
        self.decoder = can_stream.Decoder()
        self.radio_log = bytearray()
        self.tlog: list[tuple[float, bytes]] = []
        master, slave = os.openpty()
        tty.setraw(slave)
        tty.setraw(master)
        self.master = master
        self.can_h, can_n = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
        self.can_h.setblocking(False)
        args = [
            str(binary or build_node()),
            "--id", str(sysid),
            "--radio", f"fd:{slave}",
            "--can", f"fd:{can_n.fileno()}",
        ]
        if lockstep:
            args.append("--lockstep")
        if armed:
            args.append("--armed")
        if insecure:
            args.append("--insecure")
        if storage is not None:
            args += ["--storage", str(storage)]
        if key_file is not None:
            args += ["--key-file", str(key_file)]
        args += list(extra)
        env = {k: v for k, v in os.environ.items() if k != "COVCTL_SIGNING_KEY_FILE"}
        env["ASAN_OPTIONS"] = "detect_leaks=0:abort_on_error=0"
        env["UBSAN_OPTIONS"] = "halt_on_error=1:print_stacktrace=1"
        self.proc = subprocess.Popen(
            args, pass_fds=(slave, can_n.fileno()), stderr=subprocess.PIPE, env=env
        )
        os.close(slave)
        can_n.close()
        self.pending: list[Any] = []

    # ------------------------------------------------------------ io
    def send(self, msg: Any, mav: Any = None) -> bytes:
        buf = bytes(msg.pack(mav or self.mav))
        self.write_radio(buf)
        return buf

    def write_radio(self, buf: bytes) -> None:
        self.tlog.append((time.time(), buf))
        os.write(self.master, buf)

    def can(self, name: str, **signals: Any) -> None:
        m = self.db.get_message_by_name(name)
        self.can_h.sendall(can_stream.encode(m.frame_id, m.encode(signals)))

    def can_raw(self, data: bytes) -> None:
        self.can_h.sendall(data)

    def _read(self, timeout: float) -> Tick:
        out = Tick()
        fds: list[Any] = [self.master, self.can_h]
        r, _, _ = select.select(fds, [], [], timeout)
        if self.can_h in r:
            with contextlib.suppress(BlockingIOError):
                out.frames += self.decoder.feed(self.can_h.recv(65536))
        if self.master in r:
            try:
                data = os.read(self.master, 65536)
            except OSError:
                data = b""
            self.radio_log += data
            now = time.time()
            for m in parse_all(self.rx, data):
                self.tlog.append((now, m.get_msgbuf()))
                out.msgs.append(m)
        return out

    def collect(self, seconds: float) -> Tick:
        out = Tick()
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            t = self._read(max(0.0, end - time.monotonic()))
            out.msgs += t.msgs
            out.frames += t.frames
        return out

    def wait_for(self, name: str, timeout: float = 5.0) -> Tick:
        out = Tick()
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            t = self._read(max(0.0, end - time.monotonic()))
            out.msgs += t.msgs
            out.frames += t.frames
            if any(m.get_type() == name for m in t.msgs):
                # the CAN frames of this tick were written before the ack
                out.frames += self._read(0.01).frames
                return out
            self.check_alive()
        raise TimeoutError(f"node {self.sysid}: no {name} within {timeout} s")

    def tick(self, t_ms: int, timeout: float = 10.0) -> Tick:
        """Advances simulated time to t_ms and returns everything the node sent
        until it acknowledged the tick."""
        self.send(self.mod.MAVLink_system_time_message(0, t_ms))
        end = time.monotonic() + timeout
        out = Tick()
        while time.monotonic() < end:
            t = self._read(max(0.0, end - time.monotonic()))
            out.msgs += t.msgs
            out.frames += t.frames
            acks = [m for m in t.msgs if m.get_type() == "SYSTEM_TIME" and m.time_boot_ms == t_ms]
            if acks:
                out.frames += self._read(0.005).frames
                return out
            self.check_alive()
        raise TimeoutError(f"node {self.sysid}: tick {t_ms} ms not acknowledged")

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
            self.can_h.sendall(can_stream.encode(m.frame_id, raw))

    # ------------------------------------------------------------ life
    def check_alive(self) -> None:
        if self.proc.poll() is not None:
            err = self.proc.stderr.read().decode(errors="replace") if self.proc.stderr else ""
            raise RuntimeError(f"node {self.sysid} exited with {self.proc.returncode}:\n{err}")

    def close(self) -> str:
        """Stops the node (closing its radio link) and returns its stderr."""
        with contextlib.suppress(OSError):
            os.close(self.master)
        try:
            self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.can_h.close()
        return self.proc.stderr.read().decode(errors="replace") if self.proc.stderr else ""

    def __enter__(self) -> Node:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def write_tlog(self, path: Path) -> None:
        """The radio traffic both ways as a .tlog (big-endian us timestamp + packet)."""
        with path.open("wb") as fh:
            for t, buf in self.tlog:
                fh.write(struct.pack(">Q", int(t * 1e6)) + buf)
