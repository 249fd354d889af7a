"""A node as its Cortex-M3 image under QEMU (the supervisor's ``cortex-m3``
target): ``qemu-system-arm -M mps2-an385 -icount shift=0`` runs the image
``make firmware`` builds (build/node/cortex-m3/<program>.elf), with the same
two descriptors the host node process gets on its command line:

* UART0 (the radio) is the robot's radio pty: the slave the harness passes
  down, reopened by QEMU as ``/dev/fd/N`` (a ``serial`` chardev);
* UART1 (the CAN stream, can_stream.h framing) is the robot's end of the CAN
  emulator's socket pair (a ``socket`` chardev on the inherited ``fd=N``).

The harness above the supervisor cannot tell the two targets apart: the same
pty, the same socket (QEMU takes a CAN byte only when UART1 is free, so the
emulator's "read by the node" count, TIOCOUTQ, means what it means for the
host node), the same process to poll, signal and kill.

What the host node gets as options (hal_host.c) the image gets from its
non-volatile storage (hal_cm3.c), as a flashing tool would write it: a boot
record (system id, lockstep, armed, insecure) and the signing key, loaded
into the NVRAM region by ``-device loader`` together with the robot's storage
file (the host node's ``--storage``, same layout: signing timestamp and
settings records).  When the harness kills a node on schedule, the NVRAM is
saved back to that file first (QMP ``stop`` and ``pmemsave``), so a revived
node boots with what it had stored, as a host node reopens its file.

QMP (on a third inherited socket) also reads QEMU's instruction counter
(``query-replay``: instructions executed so far, icount), which the lockstep
uses for the instructions per control step (hil/lockstep/lockstep.py).
With ``-icount shift=0`` the count is exact and the node's virtual clock
runs at one instruction per nanosecond; with ``sleep=on`` (QEMU's default)
an idle node's virtual time follows wall time, which does not matter in
lockstep (node time is the harness's SYSTEM_TIME), but it wakes the idle
node on every SysTick (1 kHz) for a turn of its event loop that finds
nothing to do, more of them the longer the harness takes to read the
counter.  So a reading is the pair (icount, SysTick interrupts so far: the
HAL's ``ms_ticks``, read from guest memory at its address in the image's
symbol table), and :func:`step_count` takes the idle turns out at their
cost measured on the idle node (Supervisor.idle_costs).

The stack's high-water mark is measured, not only bounded by the call
graph: the HAL paints the stack region at reset (hal_mcu.c), and when a
node ends the supervisor reads the region back (QMP ``pmemsave``); the
lowest word that no longer holds the paint is the deepest the stack went
(:func:`stack_high_water`).  The region's bounds and the paint come from
the image's symbols (STACK_SYMBOLS).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import select
import shutil
import socket
import struct
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pymavlink.generator.mavcrc import x25crc

REPO = Path(__file__).resolve().parents[2]
QEMU = "qemu-system-arm"
ICOUNT = "shift=0"


@dataclass(frozen=True)
class Board:
    """A target board under QEMU: its machine options and the image of each
    node program built for it."""
    machine: tuple[str, ...]
    images: dict[str, Path]


_NODE_BUILD = REPO / "build" / "node"
#: the board targets (mk/node.mk, mk/quad.mk): the firmware's HAL ports
#: firmware/targets/cortex-m3 and firmware/targets/arm7tdmi
BOARDS = {
    "cortex-m3": Board(("-M", "mps2-an385"), {
        "swarmbot": _NODE_BUILD / "cortex-m3" / "swarmbot.elf",
        "quad": _NODE_BUILD / "cortex-m3" / "quad.elf"}),
    # ARMv4T images run on an ARMv5TE core (hal_vpb.c says why not ti925t)
    "arm7tdmi": Board(("-M", "versatilepb", "-cpu", "arm926", "-audiodev", "none,id=none",
                         "-global", "pl041.audiodev=none"), {
        "swarmbot": _NODE_BUILD / "arm7tdmi" / "swarmbot.elf"}),
}
TARGETS = ("host", *BOARDS)
CM3_IMAGES = BOARDS["cortex-m3"].images
#: the clock of each node program's board, which the instruction counts are
#: set against (CPI 1 assumed): the SwarmBot's 40 MHz ARM, the quad-rotor's
#: 60 MHz ARM module (thesis §5.3, §6.5)
BOARD_HZ = {"swarmbot": 40_000_000, "quad": 60_000_000}
# hal_mcu.c: the NVRAM region (its address the image's symbol) and the records in it
NVRAM_SYMBOL = "nvram"
NVRAM_SIZE = 1024
KEY_OFF = 0x300
KEY_MAGIC = 0x2159454B  # "KEY!"
BOOT_OFF = 0x340
BOOT_MAGIC = 0x544F4F42  # "BOOT"
#: QEMU ends on these cleanly (exit status 0, "terminating on signal N"); a
#: host node is killed by them
_QEMU_TERMINATED = re.compile(r"terminating on signal (\d+)")
QMP_TIMEOUT_S = 10.0
#: the HAL's tick interrupt count (hal_cm3.c, hal_vpb.c), a 32-bit word in RAM
TICKS_SYMBOL = "ms_ticks"
#: hal_mcu.c and the linker script: the stack region [bottom, top) and the word
#: its unused part holds (the symbol's address; the value is in the image)
STACK_SYMBOLS = ("hal_stack_bottom", "hal_stack_top", "hal_stack_paint")
IDLE_CALIBRATION_S = 0.05  # wall time the idle node is watched for idle_cost


class TargetError(RuntimeError):
    """A target cannot run what was asked of it (names what is missing)."""


def store_record(magic: int, data: bytes) -> bytes:
    """A node_store record (node_store.c): magic, length, CRC-16/X.25 over
    magic, length and data; then the data."""
    head = struct.pack("<IH", magic, len(data))
    return head + struct.pack("<H", x25crc(head + data).crc) + data


def nvram_image(storage: bytes, sysid: int, *, lockstep: bool, armed: bool, insecure: bool,
                key: bytes | None) -> bytes:
    """The node's NVRAM: its storage (the host node's storage file, 1 KB:
    records below 0x300) with the boot record and the key written in."""
    if not 1 <= sysid <= 250:
        raise ValueError(f"system id {sysid}: expected 1..250")
    img = bytearray(storage[:NVRAM_SIZE].ljust(NVRAM_SIZE, b"\0"))
    img[KEY_OFF:] = bytes(NVRAM_SIZE - KEY_OFF)
    if key is not None:
        if len(key) != 32:
            raise ValueError("a MAVLink signing key is 32 bytes")
        rec = store_record(KEY_MAGIC, key)
        img[KEY_OFF:KEY_OFF + len(rec)] = rec
    rec = store_record(BOOT_MAGIC, bytes([sysid, int(lockstep), int(armed), int(insecure)]))
    img[BOOT_OFF:BOOT_OFF + len(rec)] = rec
    return bytes(img)


def storage_of(nvram: bytes) -> bytes:
    """The storage file's content from a saved NVRAM: the provisioning
    records (key, boot) left out, as the host node's file never has them."""
    return bytes(nvram[:KEY_OFF]).ljust(NVRAM_SIZE, b"\0")


def elf_symbol(path: Path, name: str) -> int:
    """The address of a symbol of an ELF32 little-endian image (its .symtab),
    e.g. a static variable of the HAL.  KeyError when it has none."""
    data = path.read_bytes()
    if data[:4] != b"\x7fELF" or data[4] != 1 or data[5] != 1:
        raise ValueError(f"{path}: not a 32-bit little-endian ELF image")
    shoff, = struct.unpack_from("<I", data, 0x20)
    shentsize, shnum = struct.unpack_from("<HH", data, 0x2E)
    sections = [struct.unpack_from("<IIIIIIIIII", data, shoff + k * shentsize)
                for k in range(shnum)]
    want = name.encode()
    for sh in sections:
        if sh[1] != 2:  # SHT_SYMTAB
            continue
        strtab = sections[sh[6]]  # sh_link
        for off in range(sh[4], sh[4] + sh[5], 16):  # Elf32_Sym: 16 bytes
            st_name, st_value = struct.unpack_from("<II", data, off)
            at = strtab[4] + st_name
            if data[at:at + len(want) + 1] == want + b"\0":
                return int(st_value)
    raise KeyError(f"{path}: no symbol {name}")


def stack_high_water(region: bytes, paint: int) -> int:
    """Bytes of a painted stack region (its bytes from the bottom up) that
    have been used: from the lowest word that no longer holds ``paint`` to
    the top (0: never touched below the paint; the whole region: the stack
    reached its bottom and may have overflowed)."""
    if len(region) % 4:
        raise ValueError(f"stack region of {len(region)} bytes: not whole words")
    for k, (w,) in enumerate(struct.iter_unpack("<I", region)):
        if w != paint:
            return len(region) - 4 * k
    return 0


def step_count(start: tuple[int, int], end: tuple[int, int], idle_cost: float) -> int:
    """Instructions between two readings (icount, SysTick interrupts) less
    the idle event-loop turns the interrupts between them woke (at
    ``idle_cost`` instructions each): the work the node did."""
    return round((end[0] - start[0]) - (end[1] - start[1]) * idle_cost)


def check_target(target: str, image: Path) -> None:
    """Raises TargetError when ``target`` cannot run ``image`` here."""
    if target not in TARGETS:
        raise TargetError(f"no target {target!r} (expected one of {', '.join(TARGETS)})")
    if target in BOARDS and shutil.which(QEMU) is None:
        raise TargetError(f"{QEMU} not found, which runs the {image.name} image "
                          "(apt-get install qemu-system-arm)")


def board_image(target: str, program: str) -> Path:
    """The image of node program ``program`` for board ``target``."""
    if target not in BOARDS:
        raise TargetError(f"no board target {target!r} (expected one of {', '.join(BOARDS)})")
    images = BOARDS[target].images
    if program not in images:
        raise TargetError(f"the {target} target has no image of the {program!r} node program "
                          f"(it has: {', '.join(sorted(images))})")
    return images[program]


def qemu_command(target: str, image: Path, nvram: Path, radio_fd: int, can_fd: int,
                 qmp_fd: int) -> list[str]:
    """QEMU running ``image`` on ``target``'s board: the NVRAM file loaded at
    the image's storage region, the radio pty and the CAN stream as its first
    two UARTs, QMP on a socket."""
    return [
        QEMU, *BOARDS[target].machine, "-nographic", "-monitor", "none", "-icount", ICOUNT,
        "-kernel", str(image),
        "-device", f"loader,file={nvram},addr={elf_symbol(image, NVRAM_SYMBOL):#x},force-raw=on",
        "-chardev", f"serial,id=radio,path=/dev/fd/{radio_fd}", "-serial", "chardev:radio",
        "-chardev", f"socket,id=can,fd={can_fd}", "-serial", "chardev:can",
        "-chardev", f"socket,id=qmp,fd={qmp_fd}", "-mon", "chardev=qmp,mode=control",
    ]


def terminated_by(output: str) -> int | None:
    """The signal QEMU says it ended on (SIGTERM, SIGINT, SIGHUP), if any."""
    m = _QEMU_TERMINATED.search(output)
    return int(m.group(1)) if m else None


def stopped(pid: int) -> bool:
    """Whether a process is stopped (SIGSTOP): its QMP does not answer."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] in ("T", "t")


class Qmp:
    """A QEMU's QMP monitor on a connected socket (line-delimited JSON)."""

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self.buf = b""
        self.ready = False

    def _line(self, deadline: float) -> dict[str, Any]:
        while b"\n" not in self.buf:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self.sock], [], [], left)[0]:
                raise TimeoutError("QMP: no answer")
            data = self.sock.recv(65536)
            if not data:
                raise ConnectionError("QMP: QEMU closed the monitor")
            self.buf += data
        line, self.buf = self.buf.split(b"\n", 1)
        return dict(json.loads(line))

    def _handshake(self, deadline: float) -> None:
        while "QMP" not in self._line(deadline):
            pass
        self.ready = True
        self.execute("qmp_capabilities", timeout=max(0.0, deadline - time.monotonic()))

    def execute(self, name: str, arguments: dict[str, Any] | None = None,
                timeout: float = QMP_TIMEOUT_S) -> Any:
        """A command's return value; raises on an error answer or timeout."""
        deadline = time.monotonic() + timeout
        if not self.ready:
            self._handshake(deadline)
        msg: dict[str, Any] = {"execute": name}
        if arguments:
            msg["arguments"] = arguments
        self.sock.sendall(json.dumps(msg).encode() + b"\n")
        while True:
            ans = self._line(deadline)
            if "return" in ans:
                return ans["return"]
            if "error" in ans:
                raise RuntimeError(f"QMP {name}: {ans['error'].get('desc', ans['error'])}")
            # an event: not the answer

    def icount(self) -> int:
        """Instructions the guest has executed (``-icount``)."""
        return int(self.execute("query-replay")["icount"])

    def read_word(self, addr: int) -> int:
        """A 32-bit word of guest memory (the monitor's ``xp``)."""
        text = self.execute("human-monitor-command", {"command-line": f"xp /1wx {addr:#x}"})
        return int(str(text).rsplit(":", 1)[1].split()[0], 16)

    def reading(self, ticks_addr: int) -> tuple[int, int]:
        """(instructions executed, SysTick interrupts taken) so far."""
        ticks = self.read_word(ticks_addr)
        return self.icount(), ticks

    def read_memory(self, addr: int, size: int, path: Path) -> bytes:
        """``size`` bytes of guest memory from ``addr`` (QMP pmemsave to
        ``path``, created owner-only first: RAM can hold the signing key;
        removed after)."""
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        os.close(fd)
        try:
            self.execute("pmemsave", {"val": addr, "size": size, "filename": str(path)})
            return path.read_bytes()
        finally:
            with contextlib.suppress(OSError):
                path.unlink()

    def save_nvram(self, addr: int, path: Path) -> bytes:
        """Stops the guest and returns its NVRAM, at ``addr`` (through ``path``)."""
        self.execute("stop")
        return self.read_memory(addr, NVRAM_SIZE, path)

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.sock.close()
