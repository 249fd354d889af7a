"""covwire/mav_fast.py gives exactly what pymavlink's parser gives: the
same message objects (class, fields, header, CRC, frame bytes) and the same
BAD_DATA, for every message of the dialect with random contents, through
garbage, bit errors, truncated and signed frames, in random chunks; its CRC
is pymavlink's X.25."""

from __future__ import annotations

import os
from typing import Any

import numpy as np
import pytest
from pymavlink.generator import mavcrc

from covwire import mav_fast, mavlink_dialect, signing
from covwire.mav_fast import FastParser, x25crc
from covwire.mav_parse import parse_all
from hil.links.link_serial import PtyLink

_INT = {"int8_t": (-128, 127), "uint8_t": (0, 255), "int16_t": (-(2**15), 2**15 - 1),
        "uint16_t": (0, 2**16 - 1), "int32_t": (-(2**31), 2**31 - 1), "uint32_t": (0, 2**32 - 1),
        "int64_t": (-(2**63), 2**63 - 1), "uint64_t": (0, 2**64 - 1)}


def _value(rng: np.random.Generator, ftype: str, zero: bool) -> Any:
    if zero:
        return b"" if ftype == "char" else 0
    if ftype == "char":
        return bytes(rng.integers(33, 127, int(rng.integers(0, 4)), dtype=np.uint8))
    if ftype in ("float", "double"):
        return float(np.float32(rng.normal(0.0, 1e3)))
    lo, hi = _INT[ftype]
    return int(rng.integers(lo, hi, endpoint=True, dtype=np.int64 if lo < 0 else np.uint64))


def _random_message(rng: np.random.Generator, mod: Any, cls: Any) -> Any:
    args = []
    # array_lengths follow the wire order (ordered_fieldnames)
    alens = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
    for name, ftype in zip(cls.fieldnames, cls.fieldtypes, strict=True):
        alen = alens[name]
        # zeros (which MAVLink 2 trims from the end of the payload) now and then
        zero = rng.random() < 0.3
        if alen and ftype != "char":
            args.append([_value(rng, ftype, zero) for _ in range(alen)])
        elif ftype == "char":
            v = _value(rng, ftype, zero)
            args.append(v[: alen or 1] if alen else (v[:1] or b"a"))
        else:
            args.append(_value(rng, ftype, zero))
    return cls(*args)


def _stream(seed: int, n: int, faults: bool, sign: bool = False) -> tuple[bytes, int]:
    mod = mavlink_dialect.load()
    rng = np.random.default_rng(seed)
    tx = mavlink_dialect.mavlink(7, 1)
    if sign:
        signing.enable(tx, bytes(range(32)), timestamp=1000)
    classes = list(mod.mavlink_map.values())
    out = bytearray()
    for _ in range(n):
        cls = classes[int(rng.integers(0, len(classes)))]
        buf = bytearray(_random_message(rng, mod, cls).pack(tx))
        if faults:
            r = rng.random()
            if r < 0.05:
                k = int(rng.integers(0, len(buf)))
                buf[k] ^= 1 << int(rng.integers(0, 8))
            elif r < 0.08:
                buf = buf[: int(rng.integers(1, len(buf)))]  # truncated
            elif r < 0.11:
                out += bytes(rng.integers(0, 256, int(rng.integers(1, 6)), dtype=np.uint8))
        out += buf
    return bytes(out), len(classes)


def _view(m: Any) -> tuple[Any, ...]:
    if m.get_type() == "BAD_DATA":
        return ("BAD_DATA", bytes(m.data), m.reason)
    h = m._header
    return (type(m), m.to_dict(), bytes(m.get_msgbuf()),
            None if m._payload is None else bytes(m._payload), m._crc, m._signed,
            (h.msgId, h.incompat_flags, h.compat_flags, h.mlen, h.seq, h.srcSystem,
             h.srcComponent), m.get_fieldnames())


def _both(data: bytes, seed: int,
          key: bytes | None = None) -> tuple[list[Any], list[Any], FastParser]:
    mod = mavlink_dialect.load()
    ref = mavlink_dialect.mavlink(255, 190)
    fast = FastParser(mavlink_dialect.mavlink(255, 190), mod)
    if key is not None:
        for m in (ref, fast.mav):
            m.signing.secret_key = key
            m.signing.timestamp = 1
    rng = np.random.default_rng(seed)
    a: list[Any] = []
    b: list[Any] = []
    i = 0
    while i < len(data):
        k = int(rng.integers(1, 300))
        a += parse_all(ref, data[i : i + k])
        b += fast.parse(data[i : i + k])
        i += k
    return a, b, fast


@pytest.mark.parametrize("faults", [False, True])
def test_fast_parser_gives_pymavlinks_messages(faults: bool) -> None:
    data, n_types = _stream(1 if faults else 2, 1500, faults)
    a, b, fast = _both(data, 3)
    assert len(a) > 1000
    assert fast.fast_frames > (0.5 if faults else 0.99) * len(a)
    assert len({type(m) for m in a}) > n_types // 2
    if faults:
        assert any(m.get_type() == "BAD_DATA" for m in a)
    assert [_view(m) for m in a] == [_view(m) for m in b]


def test_signed_frames_go_through_pymavlink_signature_checks() -> None:
    data, _ = _stream(4, 300, faults=True, sign=True)
    for key in (None, bytes(range(32)), bytes(32)):  # no key, the right key, a wrong key
        a, b, _ = _both(data, 5, key)
        assert [_view(m) for m in a] == [_view(m) for m in b]
        assert len(a) > 250


def test_x25_crc_is_pymavlinks() -> None:
    for n in range(80):
        d = os.urandom(n)
        assert x25crc(d) == mavcrc.x25crc(d).crc
    assert x25crc(b"123456789") == 0x6F91  # CRC-16/MCRF4XX check value


def test_pty_link_read_uses_the_fast_parser_and_counts_bad_frames() -> None:
    mod = mavlink_dialect.load()
    tx = mavlink_dialect.mavlink(3, 1)
    link = PtyLink(3)
    try:
        good = bytes(mod.MAVLink_system_time_message(5, 40).pack(tx))
        bad = bytearray(good)
        bad[-1] ^= 0xFF  # CRC broken
        os.write(link.slave, good + bytes(bad) + good)
        got = link.read()
        assert [(m.get_type(), m.time_boot_ms) for m in got] == [("SYSTEM_TIME", 40)] * 2
        assert link.counters.received == 2 and link.counters.bad == 1
        assert bytes(got[0].get_msgbuf()) == good
    finally:
        link.close()


def test_fast_pack_gives_pymavlinks_bytes_and_state() -> None:
    mod = mavlink_dialect.load()
    rng = np.random.default_rng(9)
    classes = list(mod.mavlink_map.values())
    a = mavlink_dialect.mavlink(9, 3)
    b = mavlink_dialect.mavlink(9, 3)
    for k in range(2000):
        cls = classes[k % len(classes)]
        m1 = _random_message(rng, mod, cls)
        m2 = cls(*[getattr(m1, f"_{f}_raw" if t == "char" else f)
                   for f, t in zip(cls.fieldnames, cls.fieldtypes, strict=True)])
        a.seq = b.seq = k % 256
        want = bytes(m1.pack(a))
        assert mav_fast.pack(m2, b) == want, cls.msgname
        assert (bytes(m2._payload), m2._crc, bytes(m2._msgbuf)) == \
            (bytes(m1._payload), m1._crc, bytes(m1._msgbuf))
        assert m2._header.__dict__ == m1._header.__dict__
    # a signing sender: pymavlink's own path (signature, timestamps)
    signing.enable(a, bytes(range(32)), timestamp=50)
    signing.enable(b, bytes(range(32)), timestamp=50)
    m = mod.MAVLink_system_time_message(1, 2)
    assert mav_fast.pack(m, b) == bytes(mod.MAVLink_system_time_message(1, 2).pack(a))
