"""covwire.can_stream.StreamBus: python-can over the can_stream framing.

Round trips through a socket-pair loopback and through the host SwarmBot
node (frames the bus sends are used by the node; frames the node sends
arrive through the bus), receive timeouts, bad frames counted (by the bus
and by the node), software filters, end of stream, and python-can's own
tooling on frames received from the bus: can.Logger writing ASC and BLF
logs that python-can reads back, can.Printer, and a can.Notifier thread.
"""

from __future__ import annotations

import contextlib
import io
import os
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import can
import numpy as np
import pytest

from covwire import can_db
from covwire.can_stream import SYNC, StreamBus, encode
from hil.problem.qformat import FX_ONE
from tests.node.harness import Node

FRAMES = [
    can.Message(arbitration_id=0x100, data=bytes([1, 2, 3, 4, 5, 6, 7, 8]), is_extended_id=False),
    can.Message(arbitration_id=0x7FF, data=b"", is_extended_id=False),
    can.Message(arbitration_id=0x1ABCDE01, data=bytes([0xC5, 0xC5, 0x00]), is_extended_id=True),
    can.Message(arbitration_id=0x300, data=bytes([0xFF] * 6), is_extended_id=False),
]


@contextlib.contextmanager
def loopback() -> Iterator[tuple[StreamBus, StreamBus, socket.socket, socket.socket]]:
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
    bus_a = StreamBus(a.fileno())
    bus_b = StreamBus(b.fileno())
    try:
        yield bus_a, bus_b, a, b
    finally:
        bus_a.shutdown()
        bus_b.shutdown()
        a.close()
        b.close()


def same(m: can.Message, ref: can.Message) -> bool:
    return (m.arbitration_id == ref.arbitration_id and bytes(m.data) == bytes(ref.data)
            and m.is_extended_id == ref.is_extended_id and m.dlc == len(ref.data))


# ---------------------------------------------------------------- loopback


def test_round_trip_loopback() -> None:
    with loopback() as (bus_a, bus_b, _, _):
        for m in FRAMES:
            bus_a.send(m)
        got = [bus_b.recv(timeout=2.0) for _ in FRAMES]
        assert all(g is not None for g in got)
        assert all(same(g, r) for g, r in zip(got, FRAMES, strict=True) if g is not None)
        assert all(g is not None and g.is_rx and g.timestamp > 0 for g in got)
        # and back the other way
        bus_b.send(FRAMES[0])
        back = bus_a.recv(timeout=2.0)
        assert back is not None and same(back, FRAMES[0])
        assert bus_a.decoder.errors == 0 and bus_b.decoder.errors == 0


def test_wire_bytes_are_can_stream_frames() -> None:
    with loopback() as (bus_a, _, _, b):
        bus_a.send(FRAMES[0])
        b.settimeout(2.0)
        raw = b.recv(64)
        assert raw == encode(0x100, bytes(range(1, 9)))
        assert raw[0] == SYNC and raw[1] == 8 and len(raw) == 16


def test_frames_split_across_reads() -> None:
    with loopback() as (_, bus_b, a, _):
        wire = b"".join(encode(m.arbitration_id, bytes(m.data), m.is_extended_id) for m in FRAMES)
        for k in range(0, len(wire), 3):  # three bytes at a time
            a.sendall(wire[k : k + 3])
        got = [bus_b.recv(timeout=2.0) for _ in FRAMES]
        assert all(g is not None and same(g, r) for g, r in zip(got, FRAMES, strict=True))


def test_recv_timeout() -> None:
    with loopback() as (_, bus_b, a, _):
        t0 = time.monotonic()
        assert bus_b.recv(timeout=0.1) is None
        dt = time.monotonic() - t0
        assert dt >= 0.09  # it waited (an upper bound would measure the machine's load)
        # half a frame is not a frame: still a timeout, and the rest completes it
        wire = encode(0x123, b"\x01\x02")
        a.sendall(wire[:5])
        assert bus_b.recv(timeout=0.1) is None
        a.sendall(wire[5:])
        m = bus_b.recv(timeout=2.0)
        assert m is not None and m.arbitration_id == 0x123 and bytes(m.data) == b"\x01\x02"
        # zero timeout: poll
        assert bus_b.recv(timeout=0.0) is None


def test_bad_frames_counted_and_skipped() -> None:
    good = encode(0x210, b"\x11\x22\x33")
    bad_crc = bytearray(encode(0x101, b"\x01\x02\x03\x04"))
    bad_crc[-1] ^= 0xFF
    assert SYNC not in bad_crc[1:]  # so it is rejected once, with no resync inside it
    bad_flags = bytes([SYNC, 0x20, 0, 0, 0, 0]) + b"\x00\x00"  # reserved flag bit
    bad_id = encode(0x10, b"")[:2] + (0x800).to_bytes(4, "little") + b"\x00\x00"
    with loopback() as (_, bus_b, a, _):
        a.sendall(b"\x00\x11\x22" + bytes(bad_crc) + bad_flags + bad_id + good)
        m = bus_b.recv(timeout=2.0)
        assert m is not None and m.arbitration_id == 0x210 and bytes(m.data) == b"\x11\x22\x33"
        assert bus_b.decoder.errors == 3  # noise without a sync byte is skipped, not counted
        assert bus_b.recv(timeout=0.05) is None


def test_software_filters() -> None:
    with loopback() as (bus_a, _, _, b):
        bus_b = StreamBus(b.fileno(), can_filters=[{"can_id": 0x300, "can_mask": 0x7FF,
                                                    "extended": False}])
        for f in FRAMES:
            bus_a.send(f)
        m = bus_b.recv(timeout=2.0)
        assert m is not None and m.arbitration_id == 0x300
        assert bus_b.recv(timeout=0.05) is None


def test_frames_before_end_of_stream_are_delivered() -> None:
    with loopback() as (bus_a, bus_b, a, _):
        bus_a.send(FRAMES[0])
        bus_a.send(FRAMES[1])
        a.shutdown(socket.SHUT_WR)
        got = [bus_b.recv(timeout=2.0) for _ in range(2)]
        assert all(g is not None and same(g, r) for g, r in zip(got, FRAMES[:2], strict=True))
        # then the closed stream is reported (not a busy wait until the timeout)
        with pytest.raises(can.CanOperationError, match="closed"):
            bus_b.recv(timeout=2.0)


def test_end_of_stream_is_reported_at_once() -> None:
    with loopback() as (_, bus_b, a, _):
        a.shutdown(socket.SHUT_WR)
        # recv with no timeout returns (raises) on its own: run it in a thread
        # and wait for it to finish, 10 s at most (a hang would block forever)
        errors: list[BaseException] = []

        def reader() -> None:
            try:
                bus_b.recv(timeout=None)
            except can.CanOperationError as e:
                errors.append(e)

        th = threading.Thread(target=reader, daemon=True)
        th.start()
        th.join(10.0)
        assert not th.is_alive() and len(errors) == 1, errors


def test_pipe_channel() -> None:
    r, w = os.pipe()
    try:
        tx, rx = StreamBus(w), StreamBus(r)
        tx.send(FRAMES[2])
        m = rx.recv(timeout=2.0)
        assert m is not None and same(m, FRAMES[2])
        assert "fd" in rx.channel_info
    finally:
        os.close(r)
        os.close(w)


# ---------------------------------------------------------------- python-can tools


def _received(n: int = len(FRAMES)) -> list[can.Message]:
    with loopback() as (bus_a, bus_b, _, _):
        for m in FRAMES[:n]:
            bus_a.send(m)
        got = [bus_b.recv(timeout=2.0) for _ in range(n)]
    assert all(g is not None for g in got)
    return [g for g in got if g is not None]


@pytest.mark.parametrize("suffix", [".asc", ".blf"])
def test_logger_writes_readable_log(tmp_path: Path, suffix: str) -> None:
    msgs = _received()
    path = tmp_path / f"bus{suffix}"
    with can.Logger(str(path)) as log:
        for m in msgs:
            log(m)
    back = list(can.LogReader(str(path)))
    assert len(back) == len(msgs)
    for b, m in zip(back, msgs, strict=True):
        assert same(b, m), (b, m)
        # ASC stores time relative to the start of the log: compare intervals
        assert b.timestamp - back[0].timestamp == pytest.approx(
            m.timestamp - msgs[0].timestamp, abs=1e-3)


def test_printer_and_notifier(tmp_path: Path) -> None:
    out = io.StringIO()
    printer = can.Printer(file=out)
    for m in _received():
        printer.on_message_received(m)
    text = out.getvalue().splitlines()
    assert len(text) == len(FRAMES)
    assert "100" in text[0] and "01 02 03 04 05 06 07 08" in text[0]
    assert "1abcde01" in text[2].lower()
    # a Notifier thread on the bus feeding a buffered reader and an ASC log
    path = tmp_path / "notified.asc"
    with loopback() as (bus_a, bus_b, _, _):
        reader = can.BufferedReader()
        logger = can.Logger(str(path))
        notifier = can.Notifier(bus_b, [reader, logger], timeout=0.05)
        try:
            for m in FRAMES:
                bus_a.send(m)
            got = [reader.get_message(timeout=2.0) for _ in FRAMES]
        finally:
            notifier.stop()
            logger.stop()
    assert all(g is not None and same(g, r) for g, r in zip(got, FRAMES, strict=True))
    assert len(list(can.LogReader(str(path)))) == len(FRAMES)


# ---------------------------------------------------------------- the node


def test_round_trip_through_node() -> None:
    """Frames sent on the bus reach the node (phi used by its step, a bad
    frame counted); frames the node sends come back through the bus."""
    db = can_db.swarmbot()
    light = db.get_message_by_name("LIGHT_PHI")
    with Node(1) as node:
        bus = StreamBus(node.can_h.fileno())
        node.wait_for("STATUSTEXT")
        node.pose(1.0, 1.2, 0.0, t_us=0)
        bus.send(can.Message(arbitration_id=light.frame_id, is_extended_id=False,
                             data=light.encode({"phi": 3.5, "seq": 1, "status": 0})))
        bad = bytearray(encode(light.frame_id, b"\x00" * light.length))
        bad[-2] ^= 0x5A
        os.write(node.can_h.fileno(), bytes(bad))
        node.send(node.mod.MAVLink_system_time_message(0, 0))
        # the node writes a tick's CAN frames before its SYSTEM_TIME answer
        frames: list[can.Message] = []
        while not any(f.arbitration_id == 0x100 for f in frames):
            m = bus.recv(timeout=10.0)
            assert m is not None, "no MOTOR_CMD from the node"
            frames.append(m)
        tick = node.wait_for("SYSTEM_TIME")
        st = tick.of("COVCTL_STEP")
        assert len(st) == 1
        assert st[0].phi / FX_ONE == pytest.approx(3.5, abs=1e-4)
        assert st[0].bad_can == 1
        ahat = [f for f in frames if f.arbitration_id == 0x220]
        assert len(ahat) == 9
        values = [can_db.decode(db, 0x220, bytes(f.data), scaling=False) for f in ahat]
        assert [v["index"] for v in values] == list(range(9))
        own = tick.of("COVCTL_AHAT")[0]
        assert np.array_equal([v["value"] for v in values], own.a_hat[:9])
        cmd = can_db.decode(db, 0x100, bytes(frames[-1].data))
        assert cmd["enable"] == 1
        assert bus.decoder.errors == 0
        bus.shutdown()
