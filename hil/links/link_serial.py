"""One robot's radio serial link: a pty whose slave the node opens, with the
master on the harness side (pyserial over the master fd would add nothing
but a copy, so the harness reads and writes the fd itself).  MAVLink 2 both
ways; every frame sent, dropped by injected loss, or rejected is counted, and
the traffic both ways goes to the run's .tlog.  Frames from the node are
parsed by covwire/mav_fast.py (pymavlink's messages, faster)."""

from __future__ import annotations

import contextlib
import os
import tty
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from covwire import mavlink_dialect
from covwire.mav_fast import FastParser


@dataclass
class SerialCounters:
    sent: int = 0  # frames written to the node
    dropped: int = 0  # frames lost by injected packet loss
    corrupted: int = 0  # frames written with an injected bit error
    received: int = 0  # frames parsed from the node
    bad: int = 0  # bytes/frames from the node the parser rejected

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


@dataclass
class PtyLink:
    """The harness end of a robot's radio link."""

    sysid: int
    loss: float = 0.0
    bit_error: float = 0.0
    seed: int = 0
    counters: SerialCounters = field(default_factory=SerialCounters)
    record: bytearray | None = None  # when set, every byte read from the node is appended

    def __post_init__(self) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.master)
        tty.setraw(self.slave)
        os.set_blocking(self.master, False)
        self.rx = mavlink_dialect.mavlink(255, 190)
        self.parser = FastParser(self.rx, mavlink_dialect.load())
        self.rng = np.random.default_rng([self.seed, self.sysid, 0x5E])
        self.out = bytearray()

    def close_slave(self) -> None:
        """Closes the harness's copy of the slave (after the node has it)."""
        if self.slave >= 0:
            os.close(self.slave)
            self.slave = -1

    def queue(self, buf: bytes, faults: bool = True) -> bytes | None:
        """Queues one frame for the node; returns the bytes as sent (None if
        lost).  ``faults``: whether injected loss and bit errors apply."""
        if not faults:
            self.counters.sent += 1
            self.out += buf
            return buf
        if self.loss > 0.0 and self.rng.random() < self.loss:
            self.counters.dropped += 1
            return None
        if self.bit_error > 0.0 and self.rng.random() < self.bit_error:
            b = bytearray(buf)
            k = int(self.rng.integers(0, len(b)))
            b[k] ^= 1 << int(self.rng.integers(0, 8))
            buf = bytes(b)
            self.counters.corrupted += 1
        self.counters.sent += 1
        self.out += buf
        return buf

    def flush(self) -> None:
        """Writes what is queued (the node reads continuously; a full pty
        buffer is waited out, at most ~1 s per attempt)."""
        import select
        import time

        deadline = time.monotonic() + 10.0
        while self.out:
            if time.monotonic() > deadline:  # a hung node: the tick times out
                self.out.clear()
                return
            try:
                n = os.write(self.master, self.out)
                del self.out[:n]
            except BlockingIOError:
                select.select([], [self.master], [], 1.0)
            except OSError:
                self.out.clear()  # the node is gone; the supervisor reports it
                return

    def read(self) -> list[Any]:
        """Every complete MAVLink message the node sent since the last read."""
        msgs: list[Any] = []
        while True:
            try:
                data = os.read(self.master, 65536)
            except (BlockingIOError, OSError):
                break
            if not data:
                break
            if self.record is not None:
                self.record += data
            for m in self.parser.parse(data):
                if m.get_type() == "BAD_DATA":
                    self.counters.bad += 1
                    continue
                msgs.append(m)
                self.counters.received += 1
        return msgs

    def close(self) -> None:
        with contextlib.suppress(OSError):
            os.close(self.master)
        self.close_slave()
