"""The harness's fast paths give what the plain ones give: the CAN frame
length by integer arithmetic equals the bit-string count, the stream CRC by
the standard library equals the bitwise CRC-16/CCITT-FALSE, the ASC fast
path writes python-can's own lines, and the shadow check in its worker
process gives the in-process results, byte for byte in the run record."""

from __future__ import annotations

import socket
from dataclasses import replace
from pathlib import Path
from typing import Any

import can
import numpy as np
import pytest

from covwire import can_stream
from hil.hil_run import HilResult, HilRun
from hil.links.link_can import AscLog, EmulatedCanBus, frame_bits, frame_bits_reference
from hil.scenarios import scenario as scen
from hil.shadow.shadow import INLINE_ENV, Fields, ShadowCheck, ShadowError
from tests.node.harness import build_node
from tests.support.tally import check_shadow_counts


def _bits_sequential(ident: int, data: bytes, extended: bool) -> int:
    """The frame drawn bit by bit, stuffed by a literal sender: after five
    equal bits one of the opposite level (which counts toward the next run)."""
    if extended:
        idb = [(ident >> k) & 1 for k in range(28, -1, -1)]
        head = [0, *idb[:11], 1, 1, *idb[11:], 0, 0, 0]
    else:
        head = [0, *[(ident >> k) & 1 for k in range(10, -1, -1)], 0, 0, 0]
    bits = head + [(len(data) >> k) & 1 for k in range(3, -1, -1)]
    bits += [(b >> k) & 1 for b in data for k in range(7, -1, -1)]
    crc = 0
    for b in bits:  # CRC-15, polynomial 0x4599
        nxt = b ^ ((crc >> 14) & 1)
        crc = (crc << 1) & 0x7FFF
        if nxt:
            crc ^= 0x4599
    bits += [(crc >> k) & 1 for k in range(14, -1, -1)]
    sent: list[int] = []
    run, last = 0, -1
    for b in bits:
        sent.append(b)
        run = run + 1 if b == last else 1
        last = b
        if run == 5:
            sent.append(1 - b)
            last, run = 1 - b, 1
    return len(sent) + 1 + 2 + 7 + 3  # CRC delimiter, ACK + delimiter, EOF, IFS


def test_frame_bits_equal_a_literal_stuffer() -> None:
    rng = np.random.default_rng(3)
    cases: list[tuple[int, bytes, bool]] = [
        (0, b"", False), (0x7FF, b"", False), (0, bytes(8), False), (0x7FF, b"\xff" * 8, False),
        (0, bytes(8), True), ((1 << 29) - 1, b"\xff" * 8, True), (0x555, b"\x55" * 8, False),
    ]
    for k in range(3000):
        ext = bool(k & 1)
        p1 = (0.5, 0.95, 0.05)[k % 3]
        n = k % 9
        data = bytes(int(v) for v in np.packbits(rng.random(8 * n) < p1))
        ident = int(rng.integers(0, 1 << 29 if ext else 1 << 11))
        cases.append((ident, data, ext))
    for ident, data, ext in cases:
        want = _bits_sequential(ident, data, ext)
        assert frame_bits.__wrapped__(ident, data, ext) == want, (hex(ident), data.hex(), ext)
        assert frame_bits_reference(ident, data, ext) == want
    # 47 bits of overhead + 3 interframe + 64 data bits, at least
    assert frame_bits(0x100, bytes(8)) >= 114


def test_stream_crc_is_ccitt_false() -> None:
    assert can_stream.crc16_fast(b"123456789") == 0x29B1  # the catalogued check value
    rng = np.random.default_rng(4)
    for n in range(64):
        data = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        assert can_stream.crc16_fast(data) == can_stream.crc16(data)


class _PlainAsc(can.ASCWriter):
    """An ASC writer the bus must treat as any listener (overridden hook)."""

    def on_message_received(self, msg: can.Message) -> None:
        super().on_message_received(msg)


@pytest.mark.parametrize("fast_cls", [AscLog, can.ASCWriter])
def test_asc_fast_path_writes_python_cans_lines(tmp_path: Path, fast_cls: type) -> None:
    rng = np.random.default_rng(5)
    frames = [(int(rng.integers(0, 0x800)), rng.integers(0, 256, k % 9, dtype=np.uint8).tobytes())
              for k in range(200)]
    node_frames = [can_stream.encode(0x100, bytes([k, 0, 2, 0, 3, 1])) for k in range(20)]
    texts = []
    for cls in (fast_cls, _PlainAsc):
        path = tmp_path / f"{cls.__name__}.asc"
        log = cls(str(path))
        bus = EmulatedCanBus(3, listener=log)
        node = socket.socket(fileno=bus.node_fd)
        try:
            for k, (ident, data) in enumerate(frames):
                bus.send(can.Message(arbitration_id=ident, data=data, is_extended_id=False))
                if k % 10 == 0:
                    node.sendall(node_frames[k // 10])
                if k % 7 == 0:
                    bus.tick(0.25 + k * 0.02, 0.02)
            bus.tick(10.0, 1.0)
        finally:
            node.detach()
            bus.shutdown()
            log.stop()
        texts.append(path.read_text().splitlines()[1:])  # line 0: the wall-clock date
    assert len(texts[0]) > 200
    assert texts[0] == texts[1]


def _sim(n: int) -> scen.CoverageScenario:
    sc = scen.load("swarmbot-sim16")
    assert isinstance(sc, scen.CoverageScenario)
    return replace(sc, n_robots=n)


def _run(out: Path, steps: int) -> HilResult:
    return HilRun(_sim(4), out, seed=3, steps=steps, binary=build_node("node-host"),
                  progress=False, metric_stride=2, udp=None).run()


WALL_CLOCK = {"wall_s", "wall_time_s", "real_time_factor", "binary"}


def _stripped(s: Any) -> Any:
    """The summary without what the wall clock (and the binary's path) decide."""
    if isinstance(s, dict):
        return {k: _stripped(v) for k, v in s.items() if k not in WALL_CLOCK}
    if isinstance(s, list):
        return [_stripped(v) for v in s]
    return s


def test_shadow_worker_run_equals_in_process_run(tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(INLINE_ENV, "1")
    inline = _run(tmp_path / "inline", 4)
    monkeypatch.delenv(INLINE_ENV)
    worker = _run(tmp_path / "worker", 4)
    check_shadow_counts(inline.summary, 4 * 4)
    assert _stripped(inline.summary) == _stripped(worker.summary)
    for name in ("mavlink.tlog", "shadow.csv", "timeseries.csv"):
        assert (inline.out / name).read_bytes() == (worker.out / name).read_bytes(), name
    za, zb = np.load(inline.out / "timeseries.npz"), np.load(worker.out / "timeseries.npz")
    assert za.files == zb.files and all(np.array_equal(za[k], zb[k]) for k in za.files)
    asc = [(p / "can.asc").read_text().splitlines()[1:] for p in (inline.out, worker.out)]
    assert asc[0] == asc[1]


def test_shadow_worker_failure_is_reported() -> None:
    sc = ShadowCheck(params=_sim(4).params.quantised(), background=True)
    bad = Fields("COVCTL_STEP", {"step": 1})  # no rc, pos_x, ...: the worker's step fails
    sc.feed(1, [bad], 0.5)
    with pytest.raises(ShadowError, match="AttributeError"):
        sc.summary()


def test_shadow_inline_by_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(INLINE_ENV, "1")
    assert ShadowCheck().background is False
    monkeypatch.setenv(INLINE_ENV, "0")
    assert ShadowCheck().background is True


def test_raw_frames_are_python_cans_frames(tmp_path: Path) -> None:
    """send_frame/recv_frames put on and take off the bus what send/recv do."""
    rng = np.random.default_rng(6)
    frames = [(int(rng.integers(0, 0x800)), rng.integers(0, 256, k % 9, dtype=np.uint8).tobytes())
              for k in range(60)]
    from_node = b"".join(can_stream.encode(0x100 + k, bytes([k, 1])) for k in range(5))
    seen: list[tuple[Any, ...]] = []
    for raw in (False, True):
        log = AscLog(str(tmp_path / f"{raw}.asc"))
        bus = EmulatedCanBus(4, listener=log)
        node = socket.socket(fileno=bus.node_fd)
        try:
            node.sendall(from_node)
            for ident, data in frames:
                if raw:
                    bus.send_frame(ident, data)
                else:
                    bus.send(can.Message(arbitration_id=ident, data=data, is_extended_id=False))
            bus.tick(0.0, 0.5)
            if raw:
                got = bus.recv_frames()
            else:
                got = []
                while (m := bus.recv(0.0)) is not None:
                    got.append((m.arbitration_id, bytes(m.data), m.is_extended_id))
            seen.append((got, node.recv(65536), bus.counters.as_dict()))
        finally:
            node.detach()
            bus.shutdown()
            log.stop()
        seen[-1] += ((tmp_path / f"{raw}.asc").read_text().splitlines()[1:],)
    assert seen[0] == seen[1]
    assert [f[0] for f in seen[0][0]] == [0x100 + k for k in range(5)]
    assert seen[0][2]["to_node"] == 60
