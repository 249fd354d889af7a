"""SocketCAN where present (hil/links/link_can.py): which vcan the emulator mirrors
onto (from sysfs or COVCTL_VCAN), the fallback to the emulator alone when
there is none or it does not open, and the mirror's copy of every frame
delivered (through python-can's virtual interface here; through a real vcan
only where one is up, which is not the case on the machines CI runs on)."""

from __future__ import annotations

import socket
from pathlib import Path
from typing import Any

import can
import pytest

from covwire import can_stream
from hil.links import link_can
from hil.links.link_can import (
    VCAN_ENV,
    EmulatedCanBus,
    SocketCanError,
    socketcan_mirror,
    vcan_channel,
    vcan_present,
)


def _iface(root: Path, name: str, kind: int, flags: int) -> None:
    d = root / name
    d.mkdir(parents=True)
    (d / "type").write_text(f"{kind}\n")
    (d / "flags").write_text(f"{flags:#x}\n")


@pytest.fixture
def sysfs(tmp_path: Path) -> Path:
    root = tmp_path / "net"
    _iface(root, "eth0", 1, 0x1003)
    _iface(root, "lo", 772, 0x9)
    _iface(root, "vcan0", 280, 0x80)  # down
    _iface(root, "vcan1", 280, 0xC1)  # up
    _iface(root, "vcanx", 1, 0x1)  # named so, but no CAN interface
    return root


def test_first_vcan_that_is_up_is_chosen(sysfs: Path, tmp_path: Path) -> None:
    assert vcan_present(sysfs) == "vcan1"
    (sysfs / "vcan1" / "flags").write_text("0x80\n")
    assert vcan_present(sysfs) is None
    (sysfs / "vcan0" / "type").write_text("not a number\n")
    assert vcan_present(sysfs) is None
    assert vcan_present(tmp_path / "no-such-dir") is None
    empty = tmp_path / "empty"
    empty.mkdir()
    assert vcan_present(empty) is None


def test_channel_from_the_environment(sysfs: Path) -> None:
    assert vcan_channel(3, {}, sysfs) == ("vcan1", False)
    assert vcan_channel(3, {VCAN_ENV: "off"}, sysfs) == (None, True)
    assert vcan_channel(3, {VCAN_ENV: ""}, sysfs) == (None, True)
    assert vcan_channel(3, {VCAN_ENV: "vcan{robot}"}, sysfs) == ("vcan3", True)
    assert vcan_channel(3, {VCAN_ENV: "can7"}, sysfs) == ("can7", True)


def test_socketcan_opened_with_python_can(sysfs: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[dict[str, Any]] = []
    real_bus = can.Bus

    def fake_bus(**kw: Any) -> can.BusABC:
        seen.append(kw)
        return real_bus(interface="virtual", channel="fake-socketcan")

    monkeypatch.setattr(link_can.can, "Bus", fake_bus)
    bus = socketcan_mirror(2, {}, sysfs)
    assert bus is not None
    bus.shutdown()
    assert seen[0]["interface"] == "socketcan" and seen[0]["channel"] == "vcan1"
    assert socketcan_mirror(2, {VCAN_ENV: "off"}, sysfs) is None


def test_a_vcan_that_does_not_open_falls_back_or_is_an_error(
        sysfs: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def no_bus(**kw: Any) -> can.BusABC:
        raise OSError(19, "No such device")

    monkeypatch.setattr(link_can.can, "Bus", no_bus)
    assert socketcan_mirror(1, {}, sysfs) is None  # detected: the emulator alone
    with pytest.raises(SocketCanError, match=r"COVCTL_VCAN=vcan9: .*does not open.*No such"):
        socketcan_mirror(1, {VCAN_ENV: "vcan9"}, sysfs)


def test_without_socketcan_the_emulator_runs_alone(monkeypatch: pytest.MonkeyPatch,
                                                   tmp_path: Path) -> None:
    monkeypatch.delenv(VCAN_ENV, raising=False)
    monkeypatch.setattr(link_can, "SYSFS_NET", tmp_path)  # no interfaces at all
    bus = EmulatedCanBus(1)
    node = socket.socket(fileno=bus.node_fd)
    try:
        assert bus.mirror is None and "mirrored" not in bus.channel_info
        bus.send(can.Message(arbitration_id=0x300, data=bytes(6), is_extended_id=False))
        bus.tick(0.0, 0.02)
        assert [f.arbitration_id for f in can_stream.Decoder().feed(node.recv(4096))] == [0x300]
    finally:
        node.detach()
        bus.shutdown()


def _mirrored(mirror: can.BusABC, receiver: can.BusABC) -> None:
    bus = EmulatedCanBus(2, mirror=mirror, loss=0.0)
    node = socket.socket(fileno=bus.node_fd)
    try:
        assert "mirrored to" in bus.channel_info
        for ident in (0x300, 0x200, 0x101):
            bus.send(can.Message(arbitration_id=ident, data=bytes([ident & 0xFF, 1]),
                                 is_extended_id=False))
        node.sendall(can_stream.encode(0x100, bytes([1, 0, 2, 0, 3, 1])))
        bus.tick(0.0, 0.02)
        got: list[tuple[int, bytes]] = []
        while len(got) < 4 and (m := receiver.recv(1.0)) is not None:
            got.append((m.arbitration_id, bytes(m.data)))
        # every frame delivered, in arbitration order, both directions
        assert got == [(0x100, bytes([1, 0, 2, 0, 3, 1])), (0x101, b"\x01\x01"),
                       (0x200, b"\x00\x01"), (0x300, b"\x00\x01")]
        assert bus.mirrored == 4 and bus.mirror_errors == 0
        assert bus.counters.to_node == 3 and bus.counters.from_node == 1
    finally:
        node.detach()
        bus.shutdown()
        receiver.shutdown()


def test_every_delivered_frame_is_mirrored() -> None:
    _mirrored(can.Bus(interface="virtual", channel="mirror-test"),
              can.Bus(interface="virtual", channel="mirror-test"))


@pytest.mark.skipif(vcan_present() is None, reason="no vcan interface up on this machine")
def test_mirror_on_a_real_vcan() -> None:
    name = vcan_present()
    assert name is not None
    mirror = socketcan_mirror(2, {VCAN_ENV: name})
    assert mirror is not None
    _mirrored(mirror, can.Bus(interface="socketcan", channel=name))
