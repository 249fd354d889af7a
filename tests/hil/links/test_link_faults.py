"""The injected link faults, measured where they are applied (seeded):
can_loss on a robot's emulated CAN bus (hil/links/link_can.py, both
directions), radio_loss and radio_bit_error on its radio link
(hil/links/link_serial.py, harness to node).

Counts within the binomial bounds (two-sided, 1e-6) of the configured
rate over 20000 frames; what is delivered is exactly what was offered
less the frames counted lost, in order; a bit error is one flipped bit.
"""

from __future__ import annotations

import os
import socket

import numpy as np
import pytest

from covwire import can_stream
from hil.links.link_can import EmulatedCanBus
from hil.links.link_serial import PtyLink
from tests.support.fault_stats import check_rate

N = 20000
PER_TICK = 500  # frames offered per 1 s tick: ~60 kbit of a 1 Mbit/s budget


def _drain(sock: socket.socket, dec: can_stream.Decoder) -> list[can_stream.Frame]:
    out: list[can_stream.Frame] = []
    while True:
        try:
            data = sock.recv(65536)
        except BlockingIOError:
            return out
        if not data:
            return out
        out += dec.feed(data)


def _frame(k: int) -> bytes:
    return k.to_bytes(4, "little") + b"\xa5\x5a"


@pytest.mark.parametrize("loss", [0.01, 0.2])
def test_can_loss_at_the_configured_rate(loss: float) -> None:
    bus = EmulatedCanBus(1, bitrate=1_000_000, loss=loss, seed=21, mirror=None)
    node = socket.socket(fileno=os.dup(bus.node_fd))
    bus.release_node_end()
    node.setblocking(False)
    dec = can_stream.Decoder()
    to_node: list[int] = []
    from_node: list[int] = []
    try:
        for tick in range(N // PER_TICK):
            base = tick * PER_TICK
            for k in range(base, base + PER_TICK):
                bus.send_frame(0x120, _frame(k))  # a board's frame toward the node
            # the node's own frames, one write (8.5 kB) per tick
            node.sendall(b"".join(can_stream.encode(0x230, _frame(k))
                                  for k in range(base, base + PER_TICK)))
            bus.tick(float(tick), 1.0)
            assert bus.counters.delayed == 0  # every frame had its slot
            to_node += [int.from_bytes(f.data[:4], "little") for f in _drain(node, dec)]
            from_node += [int.from_bytes(d[:4], "little") for _i, d, _e in bus.recv_frames()]
    finally:
        node.close()
        bus.shutdown()
    c = bus.counters
    assert len(to_node) == c.to_node and len(from_node) == c.from_node
    assert c.to_node + c.from_node + c.dropped == 2 * N
    # in order, each at most once: the lost ones are simply missing
    assert to_node == sorted(set(to_node)) and from_node == sorted(set(from_node))
    check_rate(N - len(to_node), N, loss, "CAN to the node")
    check_rate(N - len(from_node), N, loss, "CAN from the node")


def _frames(rng: np.random.Generator) -> list[bytes]:
    return [bytes(rng.integers(0, 256, 24, dtype=np.uint8)) for _ in range(N)]


@pytest.mark.parametrize("loss", [0.01, 0.3])
def test_radio_loss_at_the_configured_rate(loss: float) -> None:
    link = PtyLink(1, loss=loss, seed=22)
    try:
        frames = _frames(np.random.default_rng(23))
        sent = [link.queue(f) for f in frames]
        assert all(s is None or s == f for s, f in zip(sent, frames, strict=True))
        lost = sum(s is None for s in sent)
        assert lost == link.counters.dropped and link.counters.sent == N - lost
        assert bytes(link.out) == b"".join(s for s in sent if s is not None)
        check_rate(lost, N, loss, "radio loss")
        # the harness's own (faults=False) frames are never lost
        assert all(link.queue(f, faults=False) == f for f in frames[:200])
    finally:
        link.close()


@pytest.mark.parametrize(("bit_error", "loss"), [(0.01, 0.0), (0.2, 0.0), (0.1, 0.3)])
def test_radio_bit_errors_at_the_configured_rate(bit_error: float, loss: float) -> None:
    """radio_bit_error is per message (scenario.py: "probability that one
    radio message gets a bit flipped"): that fraction of the delivered
    messages differ from the original in exactly one bit, any byte, any
    bit."""
    link = PtyLink(2, loss=loss, bit_error=bit_error, seed=24)
    try:
        frames = _frames(np.random.default_rng(25))
        sent = [link.queue(f) for f in frames]
    finally:
        link.close()
    flipped: list[tuple[int, int]] = []
    delivered = 0
    for s, f in zip(sent, frames, strict=True):
        if s is None:
            continue
        delivered += 1
        diff = np.frombuffer(s, np.uint8) ^ np.frombuffer(f, np.uint8)
        bits = np.unpackbits(diff)
        assert bits.sum() in (0, 1)
        if bits.sum() == 1:
            pos = int(np.flatnonzero(bits)[0])
            flipped.append((pos // 8, 7 - pos % 8))
    assert len(flipped) == link.counters.corrupted
    if loss > 0:
        check_rate(N - delivered, N, loss, "radio loss")
    check_rate(len(flipped), delivered, bit_error, "radio bit errors")
    assert {b for b, _ in flipped} == set(range(24)) and {k for _, k in flipped} == set(range(8))
