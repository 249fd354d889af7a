"""CAN frames over a byte stream: the format of firmware/node/can_stream.h.

One frame is ``0xC5, flags (dlc | 0x10 if extended), id (4 bytes LE), data,
CRC-16/CCITT-FALSE (LE) over flags..data``.  ``StreamBus`` is a python-can
bus over a connected stream socket or file descriptor, so the harness can
use python-can's tools (loggers, notifiers) on a node's CAN link.
"""

from __future__ import annotations

import binascii
import os
import select
import struct
import time
from dataclasses import dataclass, field
from typing import Any

import can

SYNC = 0xC5
STD_ID_MAX = 0x7FF
EXT_ID_MAX = 0x1FFFFFFF


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE, bit by bit (the definition; :func:`crc16_fast`
    is the one in use)."""
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def crc16_fast(data: bytes) -> int:
    """CRC-16/CCITT-FALSE by the standard library: ``binascii.crc_hqx`` is the
    same polynomial (0x1021), unreflected, without final XOR; the initial
    value 0xFFFF makes it CCITT-FALSE."""
    return binascii.crc_hqx(data, 0xFFFF)


def encode(arbitration_id: int, data: bytes, extended: bool = False) -> bytes:
    """One frame on the wire."""
    if len(data) > 8:
        raise ValueError("classic CAN carries at most 8 bytes")
    if arbitration_id > (EXT_ID_MAX if extended else STD_ID_MAX) or arbitration_id < 0:
        raise ValueError(f"identifier {arbitration_id:#x} out of range")
    body = struct.pack("<BI", len(data) | (0x10 if extended else 0), arbitration_id) + data
    return bytes([SYNC]) + body + struct.pack("<H", crc16_fast(body))


@dataclass
class Frame:
    arbitration_id: int
    data: bytes
    extended: bool = False


@dataclass
class Decoder:
    """Stream decoder with the firmware's resynchronisation rule: a rejected
    frame is rescanned from the byte after its sync byte."""

    buf: bytearray = field(default_factory=bytearray)
    errors: int = 0

    def feed(self, data: bytes) -> list[Frame]:
        self.buf += data
        out: list[Frame] = []
        while self.buf:
            if self.buf[0] != SYNC:
                k = self.buf.find(bytes([SYNC]))
                del self.buf[: len(self.buf) if k < 0 else k]
                continue
            if len(self.buf) < 2:
                break
            flags = self.buf[1]
            dlc = flags & 0x0F
            if flags & 0xE0 or dlc > 8:
                self._reject()
                continue
            if len(self.buf) >= 6:
                ident = struct.unpack_from("<I", self.buf, 2)[0]
                if ident > (EXT_ID_MAX if flags & 0x10 else STD_ID_MAX):
                    self._reject()
                    continue
            need = 8 + dlc
            if len(self.buf) < need:
                break
            body = bytes(self.buf[1 : 6 + dlc])
            if crc16_fast(body) != struct.unpack_from("<H", self.buf, 6 + dlc)[0]:
                self._reject()
                continue
            out.append(Frame(struct.unpack_from("<I", body, 1)[0], body[5:], bool(flags & 0x10)))
            del self.buf[:need]
        return out

    def _reject(self) -> None:
        self.errors += 1
        k = self.buf.find(bytes([SYNC]), 1)
        del self.buf[: len(self.buf) if k < 0 else k]


class StreamBus(can.BusABC):
    """python-can bus over a connected stream (socket or pipe) file descriptor."""

    def __init__(self, channel: int, **kwargs: Any) -> None:
        self.fd = int(channel)
        self.decoder = Decoder()
        self.pending: list[Frame] = []
        self.channel_info = f"can_stream fd {self.fd}"
        super().__init__(channel=channel, **kwargs)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        os.write(self.fd, encode(msg.arbitration_id, bytes(msg.data), msg.is_extended_id))

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        deadline = None if timeout is None else time.monotonic() + timeout
        while not self.pending:
            wait = None if deadline is None else max(0.0, deadline - time.monotonic())
            ready, _, _ = select.select([self.fd], [], [], wait)
            if not ready:
                return None, False
            chunk = os.read(self.fd, 4096)
            if not chunk:
                # python-can's recv() would call us again at once: a closed
                # stream is an error of the interface, not "no frame yet"
                raise can.CanOperationError(f"CAN stream on fd {self.fd} closed by its peer")
            self.pending += self.decoder.feed(chunk)
        f = self.pending.pop(0)
        return (
            can.Message(
                arbitration_id=f.arbitration_id,
                data=f.data,
                is_extended_id=f.extended,
                timestamp=time.time(),
            ),
            False,
        )
