"""The CAN log of a run in python-can's BLF (hil/links/link_can.py:
BlfLog, ``--can-log blf``): its fast path writes the file python-can's own
``on_message_received`` writes; the BLF log of a HIL run, read back with
python-can's BLFReader, holds exactly the frames of the ASC log of the same
run (identifiers, data, channels, directions, order, time stamps to the
us); the same seed gives the same BLF bytes; the format changes nothing
else of the run."""

from __future__ import annotations

import contextlib
import socket
from dataclasses import replace
from pathlib import Path

import can
import numpy as np
import pytest

from covwire import can_stream
from hil.hil_run import HilResult, HilRun
from hil.links.link_can import CAN_LOGS, BlfLog, EmulatedCanBus, open_can_log
from hil.scenarios import scenario as scen
from tests.node.harness import build_node


class _PlainBlf(can.BLFWriter):
    """A BLF writer the bus must treat as any listener (overridden hook):
    python-can's own object for every frame."""

    def on_message_received(self, msg: can.Message) -> None:
        super().on_message_received(msg)

    def __init__(self, file: str) -> None:
        super().__init__(file)
        self.start_timestamp = 0.0  # as BlfLog's: simulated seconds from 0


def _through_bus(log: can.Listener, ticks: int) -> None:
    """``ticks`` 20 ms ticks of one robot's bus, logged by ``log``: each
    tick 11 frames from the harness (every fifth extended), one from the
    node every other tick; what reaches the node read and dropped."""
    rng = np.random.default_rng(8)
    bus = EmulatedCanBus(3, listener=log)
    node = socket.socket(fileno=bus.node_fd)
    node.setblocking(False)
    try:
        for t in range(ticks):
            for k in range(11):
                ext = k % 5 == 0
                bus.send(can.Message(
                    arbitration_id=int(rng.integers(0, 1 << 29 if ext else 1 << 11)),
                    data=rng.integers(0, 256, (t + k) % 9, dtype=np.uint8).tobytes(),
                    is_extended_id=ext))
            if t % 2 == 0:
                node.sendall(can_stream.encode(0x100 + t % 7, bytes([t % 256, 0, 2])))
            bus.tick(0.25 + 0.02 * t, 0.02)
            with contextlib.suppress(BlockingIOError):
                while node.recv(65536):
                    pass
    finally:
        node.detach()
        bus.shutdown()
        log.stop()


def test_blf_fast_path_writes_python_cans_objects(tmp_path: Path) -> None:
    paths = [tmp_path / "fast.blf", tmp_path / "plain.blf"]
    _through_bus(BlfLog(str(paths[0])), 300)
    _through_bus(_PlainBlf(str(paths[1])), 300)
    assert paths[0].read_bytes() == paths[1].read_bytes()
    back = list(can.BLFReader(str(paths[0])))
    assert len(back) == 300 * 11 + 150  # more than one 128 kB container
    ext = [m for m in back if m.is_extended_id]
    assert len(ext) == 300 * 3 and all(m.is_rx for m in ext)
    assert sum(1 for m in back if not m.is_rx) == 150  # the node's, to the harness
    assert {m.channel for m in back} == {3}


def test_unknown_format_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="asc, blf"):
        open_can_log(tmp_path, "csv")


def _run(out: Path, fmt: str) -> HilResult:
    sc = scen.load("swarmbot-sim16")
    assert isinstance(sc, scen.CoverageScenario)
    return HilRun(replace(sc, n_robots=4), out, seed=5, steps=4, binary=build_node("node-host"),
                  progress=False, metric_stride=2, udp=None, can_log=fmt).run()


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, HilResult]:
    base = tmp_path_factory.mktemp("canlog")
    return {name: _run(base / name, fmt)
            for name, fmt in (("asc", "asc"), ("blf", "blf"), ("blf2", "blf"))}


def _frames(path: Path) -> list[tuple[int, bool, bytes, object, bool]]:
    return [(m.arbitration_id, m.is_extended_id, bytes(m.data), m.channel, m.is_rx)
            for m in can.LogReader(str(path))]


def test_blf_holds_the_frames_of_the_asc_log(runs: dict[str, HilResult]) -> None:
    asc, blf = runs["asc"].out, runs["blf"].out
    assert runs["asc"].summary["links"]["can"]["log"] == CAN_LOGS["asc"] == "can.asc"
    assert runs["blf"].summary["links"]["can"]["log"] == CAN_LOGS["blf"] == "can.blf"
    assert not (blf / "can.asc").exists() and not (asc / "can.blf").exists()
    a, b = list(can.ASCReader(str(asc / "can.asc"))), list(can.BLFReader(str(blf / "can.blf")))
    assert len(a) > 500
    assert _frames(asc / "can.asc") == _frames(blf / "can.blf")
    assert {m.channel for m in b} == {1, 2, 3, 4}
    # ASC counts from its first frame (at t = 0 here), BLF from t = 0
    assert b[0].timestamp == pytest.approx(0.0, abs=1e-9)
    ta = np.array([m.timestamp for m in a]) - a[0].timestamp
    tb = np.array([m.timestamp for m in b]) - b[0].timestamp
    assert np.abs(ta - tb).max() < 1e-6
    assert tb[-1] > 1.5  # 4 steps of 0.5 s


def test_the_same_seed_gives_the_same_blf_bytes(runs: dict[str, HilResult]) -> None:
    one, two = (runs[k].out / "can.blf" for k in ("blf", "blf2"))
    assert one.read_bytes() == two.read_bytes()


def test_the_log_format_changes_nothing_else(runs: dict[str, HilResult]) -> None:
    asc, blf = runs["asc"].out, runs["blf"].out
    for name in ("mavlink.tlog", "timeseries.csv", "shadow.csv"):
        assert (asc / name).read_bytes() == (blf / name).read_bytes(), name
    ca, cb = (dict(runs[k].summary["links"]["can"]) for k in ("asc", "blf"))
    ca.pop("log"), cb.pop("log")
    assert ca == cb
