"""A fast MAVLink 2 receive path for the harness's radio links.

Every frame the nodes send is an unsigned MAVLink 2 frame of a message the
dialect knows; for those, :class:`FastParser` does the framing, the CRC (with
the message's CRC_EXTRA) and the payload decoding itself and builds the very
message object pymavlink's ``MAVLink.decode`` builds (same class, fields,
header, ``_msgbuf``, ``_payload``, ``_crc``).  Anything else (a byte that is
no frame start, a signed frame, unknown incompatibility flags, an unknown
message id, a CRC mismatch) hands the rest of the stream to pymavlink's own
parser (robust parsing, BAD_DATA, signature checks), which keeps it until its
buffer is empty again: the messages and BAD_DATA that come out are
pymavlink's (tests/protocol/test_mav_fast.py holds the two equal, bad frames,
bit errors and signing included).

The CRC is the X.25 one (CRC-16/MCRF4XX, reflected); ``binascii.crc_hqx`` is
its unreflected twin, so the bytes are bit-reversed by a translation table
and the result reversed back, all in C.
"""

from __future__ import annotations

import binascii
import operator
import struct
import sys
from typing import Any

from covwire.mav_parse import parse_all

MARKER_V2 = 0xFD
HEADER_V2 = 10
_REV8 = bytes(int(f"{b:08b}"[::-1], 2) for b in range(256))
_HEADER = struct.Struct("<BBBBBBBHB")


def x25crc(data: bytes | bytearray) -> int:
    """MAVLink's CRC (X.25 / CRC-16/MCRF4XX) of ``data``."""
    c = binascii.crc_hqx(data.translate(_REV8), 0xFFFF)
    return _REV8[c >> 8] | (_REV8[c & 0xFF] << 8)


class _Plan:
    """How to turn one message type's payload into its constructor's
    arguments, precomputed from the generated class (as ``decode`` does)."""

    __slots__ = ("_order", "arrays", "cls", "crc_extra_rev", "size", "unpack")

    def __init__(self, cls: Any) -> None:
        self.cls = cls
        self.size = cls.unpacker.size
        self.unpack = cls.unpacker.unpack
        self.crc_extra_rev = bytes([_REV8[cls.crc_extra]])
        if sum(cls.lengths) == len(cls.lengths):
            self.arrays: list[tuple[int, int]] | None = None
            self._order = list(cls.orders)
        else:
            self.arrays = [(sum(cls.lengths[:o]), cls.lengths[o]) for o in cls.orders]
            self._order = []

    def args(self, t: tuple[Any, ...]) -> list[Any]:
        if self.arrays is None:
            out = [t[o] for o in self._order]
        else:
            out = []
            for tip, n in self.arrays:
                f = t[tip]
                out.append(f if n == 1 or isinstance(f, bytes) else list(t[tip : tip + n]))
        return [e.rstrip(b"\x00") if isinstance(e, bytes) else e for e in out]


class FastParser:
    """Every complete message in a byte stream, as pymavlink's parser would
    give them; ``mav`` is the pymavlink ``MAVLink`` object that parses (and
    counts) whatever is not the fast case."""

    def __init__(self, mav: Any, module: Any) -> None:
        self.mav = mav
        self.module = module
        self.header_cls = module.MAVLink_header
        self.plans = {mid: _Plan(cls) for mid, cls in module.mavlink_map.items()}
        self.buf = bytearray()
        self.slow = False  # pymavlink's parser holds the stream
        self.fast_frames = 0  # messages decoded here (the rest: by pymavlink)

    def parse(self, data: bytes) -> list[Any]:
        if self.slow or self.mav.signing.secret_key is not None:
            # (a receiver with a key must reject unsigned frames: pymavlink's rule)
            if self.buf:
                data = bytes(self.buf) + data
                self.buf = bytearray()
            got = parse_all(self.mav, data)
            self._take_back()
            return got
        buf = self.buf
        buf += data
        out: list[Any] = []
        i = 0
        end = len(buf)
        break_for_more = False
        mav = self.mav
        while i < end:
            if buf[i] != MARKER_V2:
                break  # not the fast case: pymavlink from here
            if end - i < 3:
                break_for_more = True
                break
            if buf[i + 2] != 0:
                break
            mlen = buf[i + 1]
            total = HEADER_V2 + mlen + 2
            if end - i < total:
                break_for_more = True
                break
            _m, _l, incompat, compat, seq, sysid, compid, lo, hi = _HEADER.unpack_from(buf, i)
            msgid = lo | (hi << 16)
            plan = self.plans.get(msgid)
            if plan is None:
                break
            body = buf[i + 1 : i + HEADER_V2 + mlen]
            crc = buf[i + total - 2] | (buf[i + total - 1] << 8)
            c = binascii.crc_hqx(body.translate(_REV8) + plan.crc_extra_rev, 0xFFFF)
            if crc != _REV8[c >> 8] | (_REV8[c & 0xFF] << 8):
                break
            payload = bytes(buf[i + HEADER_V2 : i + HEADER_V2 + mlen])
            if mlen < plan.size:
                payload += bytes(plan.size - mlen)
            m = plan.cls(*plan.args(plan.unpack(payload[: plan.size])))
            frame = buf[i : i + total]
            m._signed = False
            m._msgbuf = frame
            m._payload = frame[6:-2]  # as pymavlink's decode slices it
            m._crc = crc
            m._header = self.header_cls(msgid, incompat, compat, mlen, seq, sysid, compid)
            mav.total_bytes_received += total
            mav.total_packets_received += 1
            out.append(m)
            self.fast_frames += 1
            i += total
        if break_for_more or i == end:
            del buf[:i]
            return out
        rest = bytes(buf[i:])
        self.buf = bytearray()
        out += parse_all(mav, rest)
        self._take_back()
        return out

    def _take_back(self) -> None:
        """Back to the fast path once pymavlink's parser holds nothing but the
        start of a MAVLink 2 frame (its robust parsing has dropped anything
        else already): that partial frame moves here, its state is reset."""
        mav = self.mav
        n = mav.buf_len()
        if n == 0:
            self.slow = False
        elif mav.buf[mav.buf_index] == MARKER_V2 and mav.signing.secret_key is None:
            self.buf = bytearray(mav.buf[mav.buf_index :])
            mav.buf = bytearray()
            mav.buf_index = 0
            mav.total_bytes_received -= n  # counted again when the frame completes
            self.slow = False
        else:
            self.slow = True


class _PackPlan:
    """How one message type's fields go on the wire (ordered fields, arrays
    flattened; a char array is one bytes field), precomputed."""

    __slots__ = ("arrays", "crc_extra_rev", "get", "header_cls", "msgid", "pack")

    def __init__(self, cls: Any) -> None:
        self.pack = cls.unpacker.pack
        self.crc_extra_rev = bytes([_REV8[cls.crc_extra]])
        self.msgid = cls.id
        self.header_cls = sys.modules[cls.__module__].MAVLink_header
        types = dict(zip(cls.fieldnames, cls.fieldtypes, strict=True))
        # a char field is packed from its raw bytes (``_NAME_raw``, as the
        # generated pack() does); the attribute of that name is its str
        names = [f"_{name}_raw" if types[name] == "char" else name
                 for name in cls.ordered_fieldnames]
        self.arrays = [n > 1 and types[name] != "char"
                       for name, n in zip(cls.ordered_fieldnames, _wire_lengths(cls),
                                          strict=True)]
        get = operator.attrgetter(*names)
        self.get = get if len(names) > 1 else (lambda m: (get(m),))
        if not any(self.arrays):
            self.arrays = []

    def args(self, msg: Any) -> tuple[Any, ...] | list[Any]:
        vals = self.get(msg)
        if not self.arrays:
            return vals
        out: list[Any] = []
        for v, is_array in zip(vals, self.arrays, strict=True):
            if is_array:
                out.extend(v)
            else:
                out.append(v)
        return out


def _wire_lengths(cls: Any) -> list[int]:
    """Array length (1 for a scalar) of each ordered field."""
    return [max(1, n) for n in cls.array_lengths]


_PACK_PLANS: dict[type, _PackPlan] = {}


def pack(msg: Any, mav: Any) -> bytes:
    """``msg.pack(mav)`` for an unsigned MAVLink 2 sender: the same bytes and
    the same state left on ``msg`` (payload, header, CRC, frame), without
    pymavlink's per-byte CRC; a signing sender goes through pymavlink."""
    if mav.signing.sign_outgoing:
        return bytes(msg.pack(mav))
    cls = type(msg)
    plan = _PACK_PLANS.get(cls)
    if plan is None:
        plan = _PACK_PLANS[cls] = _PackPlan(cls)
    payload = plan.pack(*plan.args(msg))
    plen = len(payload)
    while plen > 1 and payload[plen - 1] == 0:  # MAVLink 2 trims trailing zeros
        plen -= 1
    payload = payload[:plen]
    msgid = plan.msgid
    seq, sysid, compid = mav.seq, mav.srcSystem, mav.srcComponent
    frame = bytearray(_HEADER.pack(MARKER_V2, plen, 0, 0, seq, sysid, compid, msgid & 0xFFFF,
                                   msgid >> 16))
    frame += payload
    c = binascii.crc_hqx(frame[1:].translate(_REV8) + plan.crc_extra_rev, 0xFFFF)
    crc = _REV8[c >> 8] | (_REV8[c & 0xFF] << 8)
    frame.append(crc & 0xFF)
    frame.append(crc >> 8)
    msg._payload = payload
    msg._header = plan.header_cls(msgid, 0, 0, plen, seq, sysid, compid)
    msg._crc = crc
    msg._msgbuf = frame
    return bytes(frame)
