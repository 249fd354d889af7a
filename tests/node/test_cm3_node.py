"""The SwarmBot node image for Cortex-M3 under QEMU (``-M mps2-an385``).

UART0 (radio) and UART1 (CAN, can_stream framing) are Unix-socket chardevs
the test connects to; the boot configuration (system id, lockstep, armed,
insecure) is a node_store record at offset 0x340 of the node's NVRAM,
loaded by ``-device loader`` as a flashing tool would write it (hal_cm3.c).

* Free-running on SysTick: heartbeats at 1 Hz of QEMU virtual time
  (``-icount shift=0,sleep=off``: one instruction = 1 ns, idle time skipped,
  so the run is deterministic and faster than real time), and the node
  answers a TIMESYNC while running.
* Lockstep on the harness's SYSTEM_TIME: a few Algorithm 1 steps with
  poses on the radio and phi and five IR neighbours (range/bearing and
  a-hat frames) on the CAN UART, each step's COVCTL_STEP checked against
  the float reference as tests/node/test_swarmbot_lockstep.py does for the
  host node, and the motor commands read back from the CAN UART.

Skipped when qemu-system-arm is missing, except under CI (fails there).
"""

from __future__ import annotations

import contextlib
import fcntl
import select
import shutil
import socket
import struct
import subprocess
import tempfile
import termios
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pymavlink.generator.mavcrc import x25crc

from covwire import can_db, can_stream, mavlink_dialect
from covwire.mav_parse import parse_all
from hil.problem.qformat import FX_ONE
from hil.reference import coverage as ref
from tests.firmware.build_helpers import REPO, describe, make, require_tool
from tests.node.harness import NodeView, Tick
from tests.node.test_swarmbot_lockstep import A_TRUE, NEIGHBOURS, params

MOTOR_CMD = can_db.frame_id("MOTOR_CMD", "swarmbot_motor")
IR_AHAT_TX = can_db.frame_id("IR_AHAT_TX", "swarmbot_ir")
ELF = REPO / "build" / "node" / "cortex-m3" / "swarmbot.elf"
NVRAM_ADDR = 0x20100000
NVRAM_SIZE = 1024
BOOT_OFF = 0x340
BOOT_MAGIC = 0x544F4F42  # "BOOT"


def nvram_image(sysid: int, *, lockstep: bool, armed: bool, insecure: bool) -> bytes:
    """The node's NVRAM with a boot record (node_store.c format: magic,
    length, CRC-16/X.25 over magic, length and data; then the data)."""
    data = bytes([sysid, int(lockstep), int(armed), int(insecure)])
    head = struct.pack("<IH", BOOT_MAGIC, len(data))
    rec = head + struct.pack("<H", x25crc(head + data).crc) + data
    img = bytearray(NVRAM_SIZE)
    img[BOOT_OFF : BOOT_OFF + len(rec)] = rec
    return bytes(img)


@pytest.fixture(scope="module")
def elf() -> Path:
    require_tool("qemu-system-arm")
    proc = make("node-cm3")
    assert proc.returncode == 0, describe(proc)
    return ELF


def _connect(path: Path, proc: subprocess.Popen[bytes], timeout: float = 10.0) -> socket.socket:
    end = time.monotonic() + timeout
    while True:
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            s.connect(str(path))
            return s
        except OSError:
            s.close()
            if proc.poll() is not None or time.monotonic() > end:
                err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
                raise RuntimeError(f"qemu did not open {path}: {err}") from None
            time.sleep(0.02)


class QemuNode(NodeView):
    """The node's view (tests/node/harness.py) over QEMU: the radio and CAN
    links are the UART sockets, not the lockstep core's pty and bus."""

    def __init__(
        self,
        elf: Path,
        sysid: int = 1,
        *,
        lockstep: bool = True,
        armed: bool = True,
        insecure: bool = True,
        icount: str = "shift=0",
    ) -> None:
        self.sysid = sysid
        self.mod = mavlink_dialect.load()
        self.mav = mavlink_dialect.mavlink(255, 190)
        self.rx = mavlink_dialect.mavlink(255, 190)
        self.db = can_db.swarmbot()
        self.decoder = can_stream.Decoder()
        self.dir = Path(tempfile.mkdtemp(prefix="cm3node"))  # short: sun_path limit
        nv = self.dir / "nv.bin"
        nv.write_bytes(nvram_image(sysid, lockstep=lockstep, armed=armed, insecure=insecure))
        u0, u1 = self.dir / "u0", self.dir / "u1"
        args = [
            "qemu-system-arm", "-M", "mps2-an385", "-nographic", "-monitor", "none",
            "-icount", icount,
            "-kernel", str(elf),
            "-device", f"loader,file={nv},addr={NVRAM_ADDR:#x},force-raw=on",
            "-chardev", f"socket,id=u0,path={u0},server=on,wait=on",
            "-serial", "chardev:u0",
            "-chardev", f"socket,id=u1,path={u1},server=on,wait=on",
            "-serial", "chardev:u1",
        ]
        self.proc = subprocess.Popen(args, stdin=subprocess.DEVNULL,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        try:
            self.radio = _connect(u0, self.proc)
            self.can_h = _connect(u1, self.proc)
        except BaseException:
            self.proc.kill()
            self.proc.wait()
            raise
        self.can_h.setblocking(False)

    def can_drained(self, timeout: float = 10.0) -> None:
        """Waits until QEMU has taken every CAN byte written so far.

        The two UARTs are separate chardevs, so unlike the host node's
        socket pair, bytes written to the CAN socket before a SYSTEM_TIME on
        the radio socket are not necessarily on the node's bus when the
        SYSTEM_TIME arrives.  Lockstep's contract (a tick's CAN frames are
        all on the bus at its SYSTEM_TIME) holds once the CAN socket's send
        queue is empty: QEMU takes a byte only when UART1 is free, and
        the RX interrupt empties UART1 long before the SYSTEM_TIME's 20-odd
        bytes are through UART0.
        """
        end = time.monotonic() + timeout
        while True:
            queued = struct.unpack("i", fcntl.ioctl(self.can_h.fileno(), termios.TIOCOUTQ,
                                                    b"\0" * 4))[0]
            if queued == 0:
                return
            self.check_alive()
            if time.monotonic() > end:
                raise TimeoutError(f"{queued} CAN bytes not taken by the node")
            time.sleep(0.001)

    # ------------------------------------------------------------ transport
    def send(self, msg: Any, mav: Any = None) -> bytes:
        buf = bytes(msg.pack(mav or self.mav))
        self.radio.sendall(buf)
        return buf

    def can_frame(self, frame_id: int, data: bytes) -> None:
        self.can_h.sendall(can_stream.encode(frame_id, data))

    def _read(self, timeout: float) -> Tick:
        out = Tick()
        r, _, _ = select.select([self.radio, self.can_h], [], [], timeout)
        if self.can_h in r:
            with contextlib.suppress(BlockingIOError):
                out.frames += self.decoder.feed(self.can_h.recv(65536))
        if self.radio in r:
            out.msgs += parse_all(self.rx, self.radio.recv(65536))
        return out

    def check_alive(self) -> None:
        if self.proc.poll() is not None:
            err = self.proc.stderr.read().decode(errors="replace") if self.proc.stderr else ""
            raise RuntimeError(f"qemu exited with {self.proc.returncode}:\n{err}")

    def tick(self, t_ms: int, timeout: float = 10.0) -> Tick:
        """SYSTEM_TIME(t_ms), once the node has every CAN byte sent so far;
        everything it sent until its echo (and the tick's CAN frames)."""
        self.can_drained()
        self.send(self.mod.MAVLink_system_time_message(0, t_ms))
        end = time.monotonic() + timeout
        out = Tick()
        while time.monotonic() < end:
            t = self._read(max(0.0, end - time.monotonic()))
            out.add(t)
            if any(m.get_type() == "SYSTEM_TIME" and m.time_boot_ms == t_ms for m in t.msgs):
                return out.add(self._read(0.005))
            self.check_alive()
        raise TimeoutError(f"node {self.sysid}: tick {t_ms} ms not acknowledged")

    def close(self) -> str:
        self.proc.kill()
        self.proc.wait()
        self.radio.close()
        self.can_h.close()
        shutil.rmtree(self.dir, ignore_errors=True)
        return self.proc.stderr.read().decode(errors="replace") if self.proc.stderr else ""

    def __enter__(self) -> QemuNode:
        return self


@contextlib.contextmanager
def qemu_node(elf: Path, **kw: Any) -> Iterator[QemuNode]:
    node = QemuNode(elf, **kw)
    try:
        yield node
    finally:
        node.close()


def test_nvram_image_is_a_node_store_record() -> None:
    img = nvram_image(7, lockstep=True, armed=False, insecure=True)
    magic, length, crc = struct.unpack_from("<IHH", img, BOOT_OFF)
    assert (magic, length) == (BOOT_MAGIC, 4)
    assert img[BOOT_OFF + 8 : BOOT_OFF + 12] == bytes([7, 1, 0, 1])
    assert crc == x25crc(img[BOOT_OFF : BOOT_OFF + 6] + bytes([7, 1, 0, 1])).crc


def test_free_running_heartbeat_at_1hz_virtual_time(elf: Path) -> None:
    """SysTick drives the periodic tasks: HEARTBEAT and LINK_STATS once per
    second of node time, and node time is QEMU's virtual time."""
    with qemu_node(elf, sysid=3, lockstep=False, armed=False,
                   icount="shift=0,sleep=off") as node:
        stats: list[int] = []
        hbs: list[Any] = []
        end = time.monotonic() + 20.0
        while len(stats) < 12 and time.monotonic() < end:
            t = node.collect(0.2)
            hbs += t.of("HEARTBEAT")
            stats += [m.time_usec for m in t.of("COVCTL_LINK_STATS")]
            node.check_alive()
        assert len(stats) >= 12, f"only {len(stats)} LINK_STATS (periodic tasks stalled?)"
        assert len(hbs) >= 11
        assert all(h.get_srcSystem() == 3 and h.type == node.mod.MAV_TYPE_GROUND_ROVER
                   for h in hbs)
        gaps = np.diff(np.array(stats[:12], dtype=np.int64))
        # due at whole seconds; the SysTick wake-up is within 1 ms of it
        assert np.all(np.abs(gaps - 1_000_000) <= 1_500), gaps
        assert stats[-1] > stats[0]


def test_free_running_answers_timesync(elf: Path) -> None:
    """Radio input wakes the node (UART0 RX interrupt) while it free-runs."""
    with qemu_node(elf, lockstep=False, armed=False) as node:
        node.wait_for("HEARTBEAT", timeout=10.0)
        node.wait_for("HEARTBEAT", timeout=10.0)  # node time >= 1 s from here on
        replies: list[Any] = []
        end = time.monotonic() + 10.0
        while not replies and time.monotonic() < end:
            node.send(node.mod.MAVLink_timesync_message(0, 12345))
            replies = [m for m in node.collect(0.5).of("TIMESYNC") if m.ts1 == 12345]
        assert replies, "no TIMESYNC reply"
        assert replies[0].tc1 >= 1_000_000_000  # node time in ns
        # and the periodic tasks keep running after radio input
        node.wait_for("HEARTBEAT", timeout=5.0)


def test_lockstep_steps_match_reference(elf: Path) -> None:
    """Lockstep on SYSTEM_TIME, with IR neighbours over the CAN UART."""
    p = params()
    rs = ref.RobotState.initial(p)
    x, y, h = 0.8, 1.1, 0.3
    hb_ticks: list[int] = []
    with qemu_node(elf, lockstep=True, armed=True) as node:
        node.wait_for("STATUSTEXT", timeout=10.0)
        for s in range(4):
            t_ms = 500 * s
            node.pose(x, y, h, t_us=t_ms * 1000)
            node.phi(float(ref.phi_hat(p, A_TRUE, np.array([x, y]))[0]), seq=s)
            for j, (r, b) in NEIGHBOURS.items():
                node.neighbour(j, r + 0.01 * s, b)
                node.neighbour_ahat(j, s & 0xFF, [int(FX_ONE * (1.0 + 0.1 * j + 0.05 * k))
                                                  for k in range(9)])
            tick = node.tick(t_ms, timeout=15.0)
            steps = tick.of("COVCTL_STEP")
            assert len(steps) == 1, [m.get_type() for m in tick.msgs]
            st = steps[0]
            assert st.rc == 0 and st.step == s + 1 and st.time_usec == t_ms * 1000
            assert st.bad_can == 0 and st.bad_radio == 0
            ahs = {m.id: m for m in tick.of("COVCTL_NB_AHAT")}
            nb_pos: list[list[float]] = []
            nb_ah: list[np.ndarray | None] = []
            for msg in tick.of("COVCTL_STEP_NB"):
                for i in range(msg.count):
                    nb_pos.append([msg.x[i] / FX_ONE, msg.y[i] / FX_ONE])
                    a = ahs.get(msg.id[i]) if msg.flags[i] & 1 else None
                    nb_ah.append(None if a is None else np.array(a.a_hat[:9]) / FX_ONE)
            assert len(nb_pos) == st.n_nb == len(NEIGHBOURS)
            assert all(a is not None for a in nb_ah)
            pos = np.array([st.pos_x, st.pos_y]) / FX_ONE
            r_out = ref.step(p, rs, pos, st.phi / FX_ONE, np.array(nb_pos), nb_ah)
            wp = np.array([st.waypoint_x, st.waypoint_y]) / FX_ONE
            assert float(np.hypot(*(wp - r_out.waypoint))) < 1e-3, (s, wp, r_out.waypoint)
            own = np.array(tick.of("COVCTL_AHAT")[0].a_hat[:9]) / FX_ONE
            assert np.allclose(own, r_out.a_hat, rtol=1e-3, atol=1e-3), (s, own, r_out.a_hat)
            assert st.cell_area / 2.0**32 == pytest.approx(r_out.area, rel=1e-3)
            rs.a_hat = own.copy()
            cmds = [f for f in tick.frames if f.arbitration_id == MOTOR_CMD]
            assert cmds, "no MOTOR_CMD on the CAN UART"
            assert can_db.decode(node.db, MOTOR_CMD, cmds[-1].data)["enable"] == 1
            ahat_tx = [f for f in tick.frames if f.arbitration_id == IR_AHAT_TX]
            assert len(ahat_tx) == 9
            sys_t = tick.of("SYSTEM_TIME")
            assert sys_t[-1].time_boot_ms == t_ms and tick.msgs[-1].get_type() == "SYSTEM_TIME"
            wx, wy = st.waypoint_x / FX_ONE, st.waypoint_y / FX_ONE
            x, y = x + 0.3 * (wx - x), y + 0.3 * (wy - y)
            h += 0.1
            hb_ticks += [t_ms] * len(tick.of("HEARTBEAT"))
        # the heartbeat follows lockstep time: once per simulated second
        hb_ticks += [3000] * len(node.tick(3000).of("HEARTBEAT"))
        assert hb_ticks == [0, 1000, 3000]
