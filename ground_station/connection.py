"""Connection strings (pymavlink's mavutil / MAVProxy syntax) and tlog replay.

    udpin:0.0.0.0:14550    listen (the default; replies go to the sender)
    udpout:10.0.0.2:14550  send to
    udp:, udpbcast:, tcp:HOST:PORT, tcpin:HOST:PORT
    /dev/ttyUSB0,57600     a serial device with its baud rate (MAVProxy), or
    /dev/ttyUSB0 with --baud
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

NET_SCHEMES = ("udpin", "udpout", "udp", "udpbcast", "tcp", "tcpin")
DEFAULT = "udpin:0.0.0.0:14550"
BAUDS = (9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 921600, 1000000,
         1500000, 2000000)


class ConnectionStringError(ValueError):
    """A connection string, key or replay file is not usable; the text says why."""


@dataclass(frozen=True)
class Endpoint:
    kind: str  # a NET_SCHEMES entry, "serial" or "replay"
    device: str  # what mavutil.mavlink_connection gets
    baud: int = 115200

    def describe(self) -> str:
        if self.kind == "serial":
            return f"{self.device} at {self.baud} baud"
        if self.kind == "replay":
            return f"replay of {self.device}"
        return self.device


def parse(text: str, baud: int | None = None) -> Endpoint:
    """An Endpoint from a connection string, or ConnectionStringError naming
    what is wrong."""
    s = text.strip()
    if not s:
        raise ConnectionStringError("empty connection string (expected e.g. "
                                    f"{DEFAULT!r}, 'tcp:HOST:PORT' or '/dev/ttyUSB0,57600')")
    scheme, sep, rest = s.partition(":")
    if sep and scheme in NET_SCHEMES:
        host, sep2, port = rest.rpartition(":")
        if not sep2 or not host:
            raise ConnectionStringError(f"{text!r}: expected {scheme}:HOST:PORT")
        if not port.isdigit() or not 1 <= int(port) <= 65535:
            raise ConnectionStringError(f"{text!r}: port {port!r} is not 1..65535")
        return Endpoint(scheme, f"{scheme}:{host}:{int(port)}")
    if s.startswith("/") or s.upper().startswith("COM"):
        dev, _, b = s.partition(",")
        rate = baud if baud is not None else 57600
        if b:
            if not b.isdigit():
                raise ConnectionStringError(f"{text!r}: baud {b!r} is not a number")
            rate = int(b)
        if rate not in BAUDS:
            raise ConnectionStringError(f"{text!r}: baud {rate} is not one of "
                                        f"{', '.join(map(str, BAUDS))}")
        if dev.startswith("/") and not os.path.exists(dev):
            raise ConnectionStringError(f"{text!r}: serial device {dev} does not exist")
        return Endpoint("serial", dev, rate)
    raise ConnectionStringError(
        f"{text!r}: not a connection string (expected one of "
        f"{', '.join(x + ':HOST:PORT' for x in NET_SCHEMES)}, or a serial device "
        "such as /dev/ttyUSB0,57600)")


def check_tlog(path: Path) -> Endpoint:
    """A replay endpoint for a .tlog: each record is an 8-byte big-endian
    microsecond timestamp and a MAVLink frame."""
    p = Path(path)
    if not p.is_file():
        raise ConnectionStringError(f"{p}: no such file (expected a .tlog)")
    head = p.read_bytes()[:9] if p.stat().st_size < 1 << 20 else _head(p)
    if len(head) < 9:
        raise ConnectionStringError(f"{p}: not a tlog (too short for one record)")
    ts = int.from_bytes(head[:8], "big")
    if head[8] not in (0xFD, 0xFE) or not 946_684_800 * 10**6 <= ts <= 4_102_444_800 * 10**6:
        raise ConnectionStringError(
            f"{p}: not a tlog (expected an 8-byte big-endian microsecond timestamp "
            "then a MAVLink frame starting 0xFD or 0xFE)")
    return Endpoint("replay", str(p))


def _head(p: Path) -> bytes:
    with p.open("rb") as fh:
        return fh.read(9)


def open_endpoint(ep: Endpoint, source_system: int = 255, source_component: int = 190) -> Any:
    """A pymavlink connection (dialect covctl, MAVLink 2) for an endpoint."""
    from covwire import mavlink_dialect

    os.environ["MAVLINK20"] = "1"
    mavlink_dialect.load()
    from pymavlink import mavutil

    try:
        if ep.kind == "serial":
            conn = mavutil.mavlink_connection(ep.device, baud=ep.baud, dialect="covctl",
                                              source_system=source_system,
                                              source_component=source_component)
        else:
            conn = mavutil.mavlink_connection(ep.device, dialect="covctl",
                                              source_system=source_system,
                                              source_component=source_component)
    except OSError as e:
        raise ConnectionStringError(f"{ep.describe()}: cannot open ({e.strerror or e})") from e
    conn.mav.robust_parsing = True
    return conn


class Replay:
    """Messages of a tlog at ``speed`` times the recorded rate (0: as fast as
    possible); ``next()`` returns (message, recorded time s) or None at the end."""

    def __init__(self, conn: Any, speed: float,
                 clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        self.conn = conn
        self.speed = speed
        self.clock, self.sleep = clock, sleep  # injectable for tests
        self.t0_rec: float | None = None
        self.t0_wall = 0.0

    def next(self) -> tuple[Any, float] | None:
        msg = self.conn.recv_match(blocking=False)
        if msg is None:
            return None
        t = float(getattr(msg, "_timestamp", 0.0) or 0.0)
        if self.t0_rec is None:
            self.t0_rec, self.t0_wall = t, self.clock()
        if self.speed > 0:
            due = self.t0_wall + (t - self.t0_rec) / self.speed
            delay = due - self.clock()
            if delay > 0:
                self.sleep(delay)
        return msg, t
