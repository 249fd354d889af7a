"""A CAN bus emulator: one robot's on-board bus, shared by its node process
(through the node HAL's CAN stream transport, a socket carrying
firmware/node/can_stream.h frames) and the emulated boards of the harness
(motor board, IR ring, light sensor), which reach it as a python-can bus.

Each tick the frames waiting on the bus, from either side, go out in
arbitration order (lower identifier first; equal identifiers in queue
order), each taking its real time on the wire at the configured bit rate:
47 bits of a standard data frame plus 8 per data byte plus the stuff bits
of its actual contents.  What does not fit in the tick waits for the next
one, so bus load is real.  Every frame on the wire goes to the run's CAN log
(any python-can Listener, e.g. ``can.ASCWriter``); injected frame loss and
frames the stream decoder rejects are counted.

SocketCAN vcan is not used here (the machines these tests run on have none).
"""

from __future__ import annotations

import contextlib
import os
import socket
import struct
from collections import deque
from dataclasses import dataclass, field
from functools import lru_cache
from itertools import groupby
from typing import Any

import can
import numpy as np

from hil.protocol import can_stream

FROM_NODE = 0
FROM_HARNESS = 1


def _crc15_bitwise(bits: str) -> int:
    """CAN's CRC-15 (polynomial 0x4599, initial 0) over a string of bits."""
    crc = 0
    for ch in bits:
        nxt = (ch == "1") ^ ((crc >> 14) & 1)
        crc = (crc << 1) & 0x7FFF
        if nxt:
            crc ^= 0x4599
    return crc


def _crc15_table() -> list[int]:
    out = []
    for b in range(256):
        crc = b << 7
        for _ in range(8):
            crc = ((crc << 1) ^ 0x4599) & 0x7FFF if crc & 0x4000 else (crc << 1) & 0x7FFF
        out.append(crc)
    return out


_CRC15 = _crc15_table()


def _crc15(bits: str) -> int:
    """The same CRC a byte at a time: leading zero bits leave a CRC with
    initial value 0 unchanged, so the bits are zero-padded to whole bytes."""
    pad = (-len(bits)) % 8
    data = int(bits, 2).to_bytes((len(bits) + pad) // 8, "big")
    crc = 0
    for b in data:
        crc = ((crc << 8) & 0x7FFF) ^ _CRC15[((crc >> 7) ^ b) & 0xFF]
    return crc


@lru_cache(maxsize=65536)
def frame_bits(arbitration_id: int, data: bytes, extended: bool = False) -> int:
    """Bits a classic data frame takes on the wire, stuff bits included,
    interframe space (3 bits) included."""
    if extended:
        ident = f"{arbitration_id:029b}"
        head = "0" + ident[:11] + "11" + ident[11:] + "000"  # SOF id SRR IDE id RTR r1 r0
    else:
        head = f"0{arbitration_id:011b}000"  # SOF id RTR IDE r0
    bits = head + f"{len(data):04b}" + "".join(f"{b:08b}" for b in data)
    bits += f"{_crc15(bits):015b}"
    # CRC delimiter, ACK slot + delimiter, EOF (7), interframe space (3)
    return len(bits) + stuff_bits(bits) + 1 + 2 + 7 + 3


def stuff_bits(bits: str) -> int:
    """Stuff bits a sender inserts into ``bits``: after five equal bits one of
    the opposite level, which counts toward the next run.  Run by run: a run
    of L bits entered with c bits already counted holds 1 + (L - (5 - c)) // 5
    stuff bits when L >= 5 - c; one ending the run carries c = 1 over."""
    if "00000" not in bits and "11111" not in bits:
        return 0
    total = 0
    carry = 0
    for _level, grp in groupby(bits):
        n = sum(1 for _ in grp)
        first = 5 - carry
        if n >= first:
            k = 1 + (n - first) // 5
            total += k
            carry = 1 if (n - first) % 5 == 0 else 0
        else:
            carry = 0
    return total


def _crc16_table() -> list[int]:
    out = []
    for b in range(256):
        crc = b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
        out.append(crc)
    return out


_CRC16 = _crc16_table()


def _stream_frame(arbitration_id: int, data: bytes, extended: bool) -> bytes:
    """can_stream.encode, with a table-driven CRC (same bytes)."""
    body = struct.pack("<BI", len(data) | (0x10 if extended else 0), arbitration_id) + data
    crc = 0xFFFF
    for b in body:
        crc = ((crc << 8) & 0xFFFF) ^ _CRC16[((crc >> 8) ^ b) & 0xFF]
    return bytes([can_stream.SYNC]) + body + struct.pack("<H", crc)


@dataclass
class CanCounters:
    to_node: int = 0  # frames put on the wire toward the node
    from_node: int = 0  # frames the node put on the wire
    dropped: int = 0  # frames lost by injected loss
    bad_from_node: int = 0  # stream frames from the node the decoder rejected
    delayed: int = 0  # frame-ticks spent waiting for the bus
    bits: int = 0  # bits on the wire
    max_tick_load: float = 0.0

    def as_dict(self) -> dict[str, int | float]:
        return dict(self.__dict__)


@dataclass(order=True)
class _Pending:
    arbitration_id: int
    order: int
    data: bytes = field(compare=False)
    extended: bool = field(compare=False)
    origin: int = field(compare=False)


class EmulatedCanBus(can.BusABC):
    """One robot's bus.  ``send`` puts a frame from the harness's boards on it,
    ``recv`` returns the frames the node put on it (python-can API);
    ``node_fd`` is the stream the node process is given (``--can fd:N``);
    ``tick`` runs the bus for one tick."""

    def __init__(self, channel: int, bitrate: int = 500_000, loss: float = 0.0, seed: int = 0,
                 listener: can.Listener | None = None, **kwargs: Any) -> None:
        self.robot = int(channel)
        self.bitrate = int(bitrate)
        self.loss = loss
        self.listener = listener
        self.rng = np.random.default_rng([seed, self.robot, 0xCA4])
        self.counters = CanCounters()
        self.channel_info = f"covctl emulated CAN, robot {self.robot}, {self.bitrate} bit/s"
        self._pending: list[_Pending] = []
        self._order = 0
        self._rx: deque[can.Message] = deque()
        self._sock: socket.socket | None = None
        self._node_end: socket.socket | None = None
        self._decoder = can_stream.Decoder()
        self.connect()
        super().__init__(channel=channel, **kwargs)

    # ------------------------------------------------------------ node side
    def connect(self) -> None:
        """A fresh stream for a (re)started node; anything in flight is lost."""
        self.disconnect()
        self._sock, self._node_end = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
        self._sock.setblocking(False)
        self._decoder = can_stream.Decoder()
        self._pending = [p for p in self._pending if p.origin == FROM_HARNESS]

    @property
    def node_fd(self) -> int:
        assert self._node_end is not None
        return self._node_end.fileno()

    def release_node_end(self) -> None:
        """Closes the harness's copy of the node's end (once the node has it)."""
        if self._node_end is not None:
            self._node_end.close()
            self._node_end = None

    def disconnect(self) -> None:
        for s in (self._sock, self._node_end):
            if s is not None:
                s.close()
        self._sock = self._node_end = None

    def _collect(self) -> None:
        if self._sock is None:
            return
        while True:
            try:
                data = self._sock.recv(65536)
            except (BlockingIOError, OSError):
                break
            if not data:
                break
            before = self._decoder.errors
            for f in self._decoder.feed(data):
                self._queue(f.arbitration_id, f.data, f.extended, FROM_NODE)
            self.counters.bad_from_node += self._decoder.errors - before

    def _queue(self, ident: int, data: bytes, extended: bool, origin: int) -> None:
        self._pending.append(_Pending(ident, self._order, bytes(data), extended, origin))
        self._order += 1

    # ------------------------------------------------------------ the bus
    def tick(self, t_s: float, dt: float) -> None:
        """Everything the node wrote since the last tick joins the queue;
        then frames go out in arbitration order while the tick lasts."""
        self._collect()
        budget = self.bitrate * dt
        used = 0
        self._pending.sort()
        sent: list[_Pending] = []
        out = bytearray()
        for p in self._pending:
            nb = frame_bits(p.arbitration_id, p.data, p.extended)
            if used + nb > budget and used > 0:
                break
            sent.append(p)
            stamp = t_s + used / self.bitrate
            used += nb
            if self.loss > 0.0 and self.rng.random() < self.loss:
                self.counters.dropped += 1
                continue
            msg = can.Message(timestamp=stamp, arbitration_id=p.arbitration_id,
                              is_extended_id=p.extended, data=p.data, channel=self.robot,
                              is_rx=p.origin == FROM_HARNESS)
            if self.listener is not None:
                self.listener.on_message_received(msg)
            if p.origin == FROM_NODE:
                self.counters.from_node += 1
                self._rx.append(msg)
            else:
                self.counters.to_node += 1
                out += _stream_frame(p.arbitration_id, p.data, p.extended)
        del self._pending[: len(sent)]
        self.counters.delayed += len(self._pending)
        self.counters.bits += used
        self.counters.max_tick_load = max(self.counters.max_tick_load, used / budget)
        if out and self._sock is not None:
            self._sock.setblocking(True)
            try:
                self._sock.sendall(bytes(out))
            except OSError:
                pass  # the node went away; the supervisor reports it
            finally:
                self._sock.setblocking(False)

    def load(self, elapsed_s: float) -> float:
        """Mean bus load over elapsed_s."""
        return self.counters.bits / (self.bitrate * elapsed_s) if elapsed_s > 0 else 0.0

    # ------------------------------------------------------------ python-can
    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._queue(msg.arbitration_id, bytes(msg.data), msg.is_extended_id, FROM_HARNESS)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if self._rx:
            return self._rx.popleft(), False
        return None, False

    def shutdown(self) -> None:
        self.disconnect()
        with contextlib.suppress(Exception):
            super().shutdown()


def close_fd(fd: int) -> None:
    with contextlib.suppress(OSError):
        os.close(fd)
