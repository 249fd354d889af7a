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

Speed (the harness handles ~10^5 frames per simulated minute of a 16-robot
swarm): frame lengths by integer arithmetic (:func:`frame_bits`, held equal
to the bit-string definition), python-can's ASC writer fed its own lines
without a ``can.Message`` per frame (:class:`AscLog`), and besides python-can's
``send``/``recv`` the raw ``send_frame``/``recv_frames``.

SocketCAN where present: when a vcan interface is up (``COVCTL_VCAN`` names
it, or the first ``vcan*`` of /sys/class/net that is up) and python-can's
socketcan interface opens it, every frame delivered on a robot's bus is also
sent there (one interface for all robots, or one per robot when the name
holds ``{robot}``, e.g. ``vcan{robot}``), so candump and python-can's tools
see the traffic live.  The emulator stays the bus of record (arbitration,
timing and loss are simulated, the mirror only copies); without SocketCAN
(``COVCTL_VCAN=off``, no vcan, or it does not open) the emulator runs alone,
as on the machines these tests run on.  A name set in ``COVCTL_VCAN`` that
does not open is an error.
"""

from __future__ import annotations

import binascii
import contextlib
import fcntl
import functools
import os
import socket
import struct
import termios
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from itertools import groupby
from pathlib import Path
from typing import Any

import can
import numpy as np
from can.io import blf as _blf

from covwire import can_stream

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


def _stuff_step(state: int, bit: int) -> tuple[int, int]:
    """One bit through the stuffer.  ``state`` is 0 before the first bit, else
    1 + 4 * level + (run - 1) with run (1..4) the equal bits at the end of the
    stuffed stream; returns (new state, stuff bits inserted)."""
    if state and (state - 1) >> 2 == bit:
        run = ((state - 1) & 3) + 2
        if run == 5:  # a stuff bit of the opposite level starts a run of 1
            return 1 + 4 * (1 - bit), 1
        return 1 + 4 * bit + run - 1, 0
    return 1 + 4 * bit, 0


def _stuff_byte_table() -> list[list[tuple[int, int]]]:
    """For every stuffer state and byte: (state after the byte's 8 bits, MSB
    first; stuff bits inserted)."""
    table = []
    for state in range(9):
        row = []
        for byte in range(256):
            st, n = state, 0
            for k in range(7, -1, -1):
                st, d = _stuff_step(st, (byte >> k) & 1)
                n += d
            row.append((st, n))
        table.append(row)
    return table


_STUFF = _stuff_byte_table()


def _stuff_int(value: int, nbits: int) -> int:
    """Stuff bits of the ``nbits``-bit sequence ``value`` (MSB first): the
    leading ``nbits % 8`` bits one by one, then whole bytes by table."""
    state = 0
    total = 0
    head = nbits % 8
    for k in range(nbits - 1, nbits - 1 - head, -1):
        state, d = _stuff_step(state, (value >> k) & 1)
        total += d
    for b in (value & ((1 << (nbits - head)) - 1)).to_bytes((nbits - head) // 8, "big"):
        state, d = _STUFF[state][b]
        total += d
    return total


def _crc15_int(value: int, nbits: int) -> int:
    """CRC-15 of an ``nbits``-bit sequence given as an integer (zero-padded to
    whole bytes in front, which leaves a CRC with initial value 0 unchanged)."""
    crc = 0
    for b in value.to_bytes((nbits + 7) // 8, "big"):
        crc = ((crc << 8) & 0x7FFF) ^ _CRC15[((crc >> 7) ^ b) & 0xFF]
    return crc


@lru_cache(maxsize=65536)
def frame_bits(arbitration_id: int, data: bytes, extended: bool = False) -> int:
    """Bits a classic data frame takes on the wire, stuff bits included,
    interframe space (3 bits) included.  Integer arithmetic on the frame's
    bits (:func:`frame_bits_reference` spells the same count out as a bit
    string; tests hold the two equal)."""
    n = len(data)
    if extended:
        # SOF, base id (11), SRR = 1, IDE = 1, id extension (18), RTR, r1, r0
        v = (((arbitration_id >> 18) & 0x7FF) << 23) | (0b11 << 21) \
            | ((arbitration_id & 0x3FFFF) << 3)
        nb = 35
    else:
        v = (arbitration_id & 0x7FF) << 3  # SOF, id (11), RTR, IDE, r0
        nb = 15
    v = (((v << 4) | n) << (8 * n)) | int.from_bytes(data, "big")
    nb += 4 + 8 * n
    v = (v << 15) | _crc15_int(v, nb)
    nb += 15
    # CRC delimiter, ACK slot + delimiter, EOF (7), interframe space (3)
    return nb + _stuff_int(v, nb) + 1 + 2 + 7 + 3


def frame_bits_reference(arbitration_id: int, data: bytes, extended: bool = False) -> int:
    """:func:`frame_bits` by bit strings, as the frame is drawn in ISO 11898-1."""
    if extended:
        ident = f"{arbitration_id:029b}"
        head = "0" + ident[:11] + "11" + ident[11:] + "000"  # SOF id SRR IDE id RTR r1 r0
    else:
        head = f"0{arbitration_id:011b}000"  # SOF id RTR IDE r0
    bits = head + f"{len(data):04b}" + "".join(f"{b:08b}" for b in data)
    bits += f"{_crc15(bits):015b}"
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


@lru_cache(maxsize=8192)
def _stream_frame(arbitration_id: int, data: bytes, extended: bool) -> bytes:
    """can_stream.encode without its range checks (same bytes; the harness's
    frames are valid by construction)."""
    body = _HEAD.pack(len(data) | (0x10 if extended else 0), arbitration_id) + data
    return b"\xc5" + body + _CRC.pack(binascii.crc_hqx(body, 0xFFFF))


_HEAD = struct.Struct("<BI")
_CRC = struct.Struct("<H")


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


# A frame waiting for the bus: (identifier, queue order, data, extended,
# origin).  Tuples sort by identifier, then queue order (unique): arbitration.
_Pending = tuple[int, int, bytes, bool, int]


class EmulatedCanBus(can.BusABC):
    """One robot's bus.  ``send`` puts a frame from the harness's boards on it,
    ``recv`` returns the frames the node put on it (python-can API);
    ``node_fd`` is the stream the node process is given (``--can fd:N``);
    ``tick`` runs the bus for one tick."""

    def __init__(self, channel: int, bitrate: int = 500_000, loss: float = 0.0, seed: int = 0,
                 listener: can.Listener | None = None,
                 mirror: can.BusABC | str | None = "auto", **kwargs: Any) -> None:
        """``mirror``: a python-can bus that gets a copy of every frame
        delivered, None for none, "auto" for SocketCAN where present
        (:func:`socketcan_mirror`)."""
        self.robot = int(channel)
        if isinstance(mirror, str):
            if mirror != "auto":
                raise ValueError(f"mirror: expected a python-can bus, None or 'auto', got "
                                 f"{mirror!r}")
            mirror = socketcan_mirror(self.robot)
        self.mirror: can.BusABC | None = mirror
        self.mirrored = 0  # frames copied to the mirror (not in the run's counters)
        self.mirror_errors = 0  # copies the mirror refused
        self.bitrate = int(bitrate)
        self.loss = loss
        self.listener = listener
        self._log_frame = _frame_logger(listener)
        self.rng = np.random.default_rng([seed, self.robot, 0xCA4])
        self.counters = CanCounters()
        self.channel_info = f"covctl emulated CAN, robot {self.robot}, {self.bitrate} bit/s" + (
            f", mirrored to {self.mirror.channel_info}" if self.mirror is not None else "")
        self._pending: list[_Pending] = []
        self._order = 0
        # frames from the node, delivered: (time, identifier, data, extended)
        self._rx: deque[tuple[float, int, bytes, bool]] = deque()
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
        self._pending = [p for p in self._pending if p[4] == FROM_HARNESS]

    @property
    def node_fd(self) -> int:
        assert self._node_end is not None
        return self._node_end.fileno()

    def fileno(self) -> int:
        """The harness's end of the node's stream (python-can's ``fileno``:
        readable when the node has written frames)."""
        if self._sock is None:
            raise OSError(f"robot {self.robot}: no node connected")
        return self._sock.fileno()

    def release_node_end(self) -> None:
        """Closes the harness's copy of the node's end (once the node has it)."""
        if self._node_end is not None:
            self._node_end.close()
            self._node_end = None

    def unread_by_node(self) -> int:
        """Bytes the harness has written to the node's stream that the node
        has not read yet (Linux: an AF_UNIX stream's queued data counts
        against the sender until the peer reads it; TIOCOUTQ/SIOCOUTQ).
        0 when no node is connected or the stream is gone."""
        if self._sock is None:
            return 0
        buf = bytearray(4)
        try:
            fcntl.ioctl(self._sock.fileno(), termios.TIOCOUTQ, buf)
        except OSError:
            return 0
        return int(struct.unpack("i", bytes(buf))[0])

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
        self._pending.append((ident, self._order, bytes(data), extended, origin))
        self._order += 1

    # ------------------------------------------------------------ the bus
    def tick(self, t_s: float, dt: float) -> None:
        """Everything the node wrote since the last tick joins the queue;
        then frames go out in arbitration order while the tick lasts."""
        self._collect()
        budget = self.bitrate * dt
        pending = self._pending
        if not pending:
            return
        pending.sort()
        used = 0
        n_sent = 0
        out = bytearray()
        bitrate = self.bitrate
        channel = self.robot
        listener = self.listener
        log_frame = self._log_frame
        mirror = self.mirror
        loss = self.loss
        c = self.counters
        for ident, _order, data, extended, origin in pending:
            nb = frame_bits(ident, data, extended)
            if used + nb > budget and used > 0:
                break
            n_sent += 1
            stamp = t_s + used / bitrate
            used += nb
            if loss > 0.0 and self.rng.random() < loss:
                c.dropped += 1
                continue
            if origin == FROM_NODE:
                if log_frame is not None:
                    log_frame(stamp, channel, ident, data, extended, False)
                elif listener is not None:
                    listener.on_message_received(self._message(stamp, ident, data, extended))
                c.from_node += 1
                self._rx.append((stamp, ident, data, extended))
            else:
                if log_frame is not None:
                    log_frame(stamp, channel, ident, data, extended, True)
                elif listener is not None:
                    listener.on_message_received(can.Message(
                        timestamp=stamp, arbitration_id=ident, is_extended_id=extended,
                        data=data, channel=channel, is_rx=True))
                c.to_node += 1
                out += _stream_frame(ident, data, extended)
            if mirror is not None:
                self._mirror(mirror, ident, data, extended)
        del pending[:n_sent]
        c.delayed += len(pending)
        c.bits += used
        c.max_tick_load = max(c.max_tick_load, used / budget)
        if out and self._sock is not None:
            self._sock.setblocking(True)
            try:
                self._sock.sendall(out)
            except OSError:
                pass  # the node went away; the supervisor reports it
            finally:
                self._sock.setblocking(False)

    def _mirror(self, mirror: can.BusABC, ident: int, data: bytes, extended: bool) -> None:
        try:
            mirror.send(can.Message(arbitration_id=ident, data=data, is_extended_id=extended))
            self.mirrored += 1
        except can.CanError:
            self.mirror_errors += 1  # e.g. a full transmit queue: the copy is lost

    def load(self, elapsed_s: float) -> float:
        """Mean bus load over elapsed_s."""
        return self.counters.bits / (self.bitrate * elapsed_s) if elapsed_s > 0 else 0.0

    # ------------------------------------------------------------ python-can
    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._queue(msg.arbitration_id, bytes(msg.data), msg.is_extended_id, FROM_HARNESS)

    def _message(self, stamp: float, ident: int, data: bytes, extended: bool) -> can.Message:
        """A frame from the node as python-can's message (received by the harness)."""
        return can.Message(timestamp=stamp, arbitration_id=ident, is_extended_id=extended,
                           data=data, channel=self.robot, is_rx=False)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if self._rx:
            return self._message(*self._rx.popleft()), False
        return None, False

    # ------------------------------------------------------------ raw frames
    # The same as send() and recv(), without a can.Message per frame: for a
    # harness loop that handles ~10^5 frames per simulated minute.
    def send_frame(self, ident: int, data: bytes, extended: bool = False) -> None:
        """A frame from the harness's boards (at most 8 data bytes)."""
        self._pending.append((ident, self._order, bytes(data), extended, FROM_HARNESS))
        self._order += 1

    def recv_frames(self) -> list[tuple[int, bytes, bool]]:
        """Every frame from the node delivered so far, oldest first, as
        (identifier, data, extended); they are not given to recv() again."""
        out = [(ident, data, ext) for _t, ident, data, ext in self._rx]
        self._rx.clear()
        return out

    def shutdown(self) -> None:
        self.disconnect()
        if self.mirror is not None:
            with contextlib.suppress(Exception):
                self.mirror.shutdown()
            self.mirror = None
        with contextlib.suppress(Exception):
            super().shutdown()


VCAN_ENV = "COVCTL_VCAN"
SYSFS_NET = Path("/sys/class/net")
ARPHRD_CAN = 280  # /sys/class/net/*/type of a CAN interface
IFF_UP = 0x1


class SocketCanError(RuntimeError):
    """The SocketCAN interface named in COVCTL_VCAN does not open."""


def vcan_present(sysfs: Path | None = None) -> str | None:
    """The first vcan interface that is up (by name order), from sysfs."""
    sysfs = SYSFS_NET if sysfs is None else sysfs
    try:
        names = sorted(p.name for p in sysfs.iterdir() if p.name.startswith("vcan"))
    except OSError:
        return None
    for name in names:
        try:
            kind = int((sysfs / name / "type").read_text().strip())
            flags = int((sysfs / name / "flags").read_text().strip(), 16)
        except (OSError, ValueError):
            continue
        if kind == ARPHRD_CAN and flags & IFF_UP:
            return name
    return None


def vcan_channel(robot: int, env: dict[str, str] | None = None,
                 sysfs: Path | None = None) -> tuple[str | None, bool]:
    """(interface for a robot's mirror or None, whether it was configured
    explicitly).  ``COVCTL_VCAN``: unset = the first vcan that is up; "off"
    (or empty) = none; a name, ``{robot}`` replaced by the robot id."""
    e = os.environ if env is None else env
    want = e.get(VCAN_ENV)
    if want is None:
        return vcan_present(sysfs), False
    if want.strip().lower() in ("", "off", "none", "0"):
        return None, True
    return want.strip().replace("{robot}", str(robot)), True


def socketcan_mirror(robot: int, env: dict[str, str] | None = None,
                     sysfs: Path | None = None) -> can.BusABC | None:
    """python-can's socketcan bus on the robot's vcan, or None (no vcan, or a
    detected one that does not open: the emulator runs alone)."""
    name, explicit = vcan_channel(robot, env, sysfs)
    if name is None:
        return None
    try:
        return can.Bus(interface="socketcan", channel=name, receive_own_messages=False)
    except (OSError, can.CanError, ImportError, NotImplementedError, ValueError) as e:
        if explicit:
            raise SocketCanError(f"{VCAN_ENV}={name}: the SocketCAN interface does not open "
                                 f"({e}); expected a vcan that is up (ip link add dev {name} "
                                 f"type vcan && ip link set up {name}), or {VCAN_ENV}=off") from e
        return None


class AscLog(can.ASCWriter):
    """python-can's ASC writer with a fast path for the emulator's classic
    data frames (:meth:`log_frame`, the same line ``on_message_received``
    writes, without a ``can.Message`` per frame)."""

    def log_frame(self, stamp: float, channel: int, ident: int, data: bytes,
                  extended: bool, is_rx: bool) -> None:
        if not self.header_written:
            self.on_message_received(can.Message(
                timestamp=stamp, arbitration_id=ident, is_extended_id=extended, data=data,
                channel=channel, is_rx=is_rx))
            return
        if stamp >= self.started:
            stamp -= self.started
        line = _asc_frame(ident, data, extended, is_rx)
        self.file.write(f"{stamp: 9.6f} {channel + 1}  {line}\n")


@lru_cache(maxsize=8192)
def _asc_frame(ident: int, data: bytes, extended: bool, is_rx: bool) -> str:
    """An ASC line after its time stamp and channel, as
    ASCWriter.on_message_received writes it for a classic data frame (a
    relayed frame recurs on many channels: cached without the channel)."""
    arb = f"{ident:X}x" if extended else f"{ident:X}"
    return f"{arb:<15} {'Rx' if is_rx else 'Tx':<4} d {len(data):x} {data.hex(' ').upper()}"


class BlfLog(can.BLFWriter):
    """python-can's BLF writer (zlib-compressed containers of binary frame
    objects) with a fast path for the emulator's classic data frames
    (:meth:`log_frame`, the object ``on_message_received`` adds, without a
    ``can.Message`` per frame).  Time stamps are simulated seconds from 0
    (the file's start), to the nanosecond; as they are no Unix times, the
    header's start and stop dates are python-can's zero date, so the same
    run gives the same bytes."""

    def __init__(self, file: str, **kwargs: Any) -> None:
        super().__init__(file, **kwargs)
        self.start_timestamp = 0.0  # not the first frame's: the reader counts from 0

    def log_frame(self, stamp: float, channel: int, ident: int, data: bytes,
                  extended: bool, is_rx: bool) -> None:
        self._add_object(_blf.CAN_MESSAGE, _blf.CAN_MSG_STRUCT.pack(
            channel + 1, 0 if is_rx else _blf.DIR, len(data),
            ident | _blf.CAN_MSG_EXT if extended else ident, data), stamp)


#: the CAN log formats of a run and their file names (``--can-log``)
CAN_LOGS = {"asc": "can.asc", "blf": "can.blf"}
CAN_LOG_DEFAULT = "asc"


def open_can_log(out: Path, fmt: str = CAN_LOG_DEFAULT) -> tuple[Path, can.Listener]:
    """A run's CAN log in ``out``: python-can's ASC writer (text) or BLF
    (:class:`BlfLog`, binary and compressed); its path and the listener."""
    if fmt not in CAN_LOGS:
        raise ValueError(f"CAN log format {fmt!r}: expected one of {', '.join(CAN_LOGS)}")
    path = out / CAN_LOGS[fmt]
    return path, (BlfLog(str(path)) if fmt == "blf" else can.ASCWriter(str(path)))


LogFrame = Callable[[float, int, int, bytes, bool, bool], None]


def _frame_logger(listener: can.Listener | None) -> LogFrame | None:
    """The fast path of a listener that is python-can's own ASC writer (its
    ``on_message_received`` not overridden): AscLog's line writer, which
    uses nothing but the ASCWriter's state; None for any other listener."""
    if isinstance(listener, (AscLog, BlfLog)):
        return listener.log_frame
    if isinstance(listener, can.ASCWriter) and \
            type(listener).on_message_received is can.ASCWriter.on_message_received:
        return functools.partial(AscLog.log_frame, listener)  # type: ignore[arg-type]
    return None


def close_fd(fd: int) -> None:
    with contextlib.suppress(OSError):
        os.close(fd)
