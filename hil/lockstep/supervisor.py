"""Spawns and supervises the node processes of a HIL run: one per robot,
given its radio pty and CAN stream as inherited descriptors, its storage
file and (optionally) a key file.  Kills and restarts nodes on schedule; a
node that exits on its own is reported with its exit status and output
(stderr kept in the run directory), never ignored.

The target says what a node process is: ``host``, the node program's host
build (``make firmware`` -> build/node/host/swarmbot) with those as options;
``cortex-m3``, QEMU running its Cortex-M3 image (build/node/cortex-m3/
swarmbot.elf) on the same descriptors (hil/lockstep/qemu_node.py), whose
instruction counter :meth:`Supervisor.counter` reads.  Nothing above
the supervisor depends on which."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from hil.lockstep import qemu_node
from hil.lockstep.qemu_node import Qmp, TargetError

REPO = Path(__file__).resolve().parents[2]
_QMP_ERRORS = (OSError, TimeoutError, ConnectionError, RuntimeError, ValueError)
NODE_BINARY = REPO / "build" / "node" / "host" / "swarmbot"


@dataclass
class NodeReport:
    """A node that ended: scheduled (killed by the harness) or a crash."""

    robot: int
    t_s: float
    returncode: int
    signal: str
    scheduled: bool
    output: str

    def as_dict(self) -> dict[str, object]:
        return {"robot": self.robot, "t_s": self.t_s, "returncode": self.returncode,
                "signal": self.signal, "scheduled": self.scheduled, "output": self.output}

    def describe(self) -> str:
        how = f"signal {self.signal}" if self.signal else f"exit status {self.returncode}"
        what = "stopped as scheduled" if self.scheduled else "CRASHED"
        tail = "\n    ".join(self.output.strip().splitlines()[-12:]) or "(no output)"
        return f"node {self.robot} {what} at t = {self.t_s:.2f} s ({how}); output:\n    {tail}"


@dataclass
class NodeProcess:
    robot: int
    proc: subprocess.Popen[bytes]
    log_path: Path
    starts: int = 1
    qmp: Qmp | None = None  # cortex-m3: QEMU's monitor
    storage: Path | None = None
    idle_cost: float | None = None  # cortex-m3: instructions per idle SysTick wake-up


@dataclass
class Supervisor:
    rundir: Path
    binary: Path = NODE_BINARY
    extra_args: dict[int, Sequence[str]] = field(default_factory=dict)
    nodes: dict[int, NodeProcess] = field(default_factory=dict)
    reports: list[NodeReport] = field(default_factory=list)
    starts: dict[int, int] = field(default_factory=dict)
    env: dict[str, str] = field(default_factory=dict)  # added to the nodes' environment
    target: str = "host"  # what runs a node: "host" (the binary) or a board under QEMU

    def __post_init__(self) -> None:
        qemu_node.check_target(self.target, self.binary)
        if not self.binary.is_file():
            what = "node binary" if self.target == "host" else f"{self.target} node image"
            raise FileNotFoundError(f"{self.binary}: no {what} (run `make firmware`)")
        if self.target != "host" and (self.env or any(self.extra_args.values())):
            raise TargetError(f"the {self.target} node image takes no command-line options or "
                              "environment (its configuration is its NVRAM): "
                              f"extra arguments {dict(self.extra_args)}, environment "
                              f"{self.env} cannot be given")
        (self.rundir / "nodes").mkdir(parents=True, exist_ok=True)
        self.ticks_addr: int | None = None  # cortex-m3: the HAL's SysTick count
        # cortex-m3: the painted stack region's bottom, top and the paint's address
        self.stack_symbols: tuple[int, int, int] | None = None
        # per robot: the most stack any of its starts used (bytes), read at its end
        self.stack_used: dict[int, int] = {}
        self.nvram_addr: int | None = None  # a board's storage region
        if self.target in qemu_node.BOARDS:
            try:
                self.nvram_addr = qemu_node.elf_symbol(self.binary, qemu_node.NVRAM_SYMBOL)
            except (KeyError, ValueError) as e:
                raise TargetError(f"{self.binary}: no storage region in this {self.target} "
                                  f"node image ({e}; `make firmware` builds the images)") from None
            with contextlib.suppress(KeyError, ValueError, OSError):
                self.ticks_addr = qemu_node.elf_symbol(self.binary, qemu_node.TICKS_SYMBOL)
            with contextlib.suppress(KeyError, ValueError, OSError):
                b, t, p = (qemu_node.elf_symbol(self.binary, n) for n in qemu_node.STACK_SYMBOLS)
                self.stack_symbols = (b, t, p)

    @property
    def counts_instructions(self) -> bool:
        """Whether :meth:`counter` reads the nodes' instruction counters (a
        cortex-m3 image with its symbol table)."""
        return self.target in qemu_node.BOARDS and self.ticks_addr is not None

    def start(self, robot: int, radio_fd: int, can_fd: int,
              key_file: Path | None = None, lockstep: bool = True, armed: bool = True,
              storage: Path | None = None) -> NodeProcess:
        """Starts a node; ``lockstep``: its clock is the harness's SYSTEM_TIME
        (False: the node runs on its own monotonic clock); ``armed``: it
        starts armed; ``storage``: its storage file (default
        ``nodes/robot<N>.nv`` of the run directory)."""
        n = self.starts.get(robot, 0) + 1
        self.starts[robot] = n
        log = self.rundir / "nodes" / f"robot{robot}.stderr"
        storage = storage or self.rundir / "nodes" / f"robot{robot}.nv"
        if self.target in qemu_node.BOARDS:
            return self._start_qemu(robot, n, log, radio_fd, can_fd, key_file, lockstep, armed,
                                    storage)
        args = [str(self.binary), "--id", str(robot), "--radio", f"fd:{radio_fd}",
                "--can", f"fd:{can_fd}", *(["--lockstep"] if lockstep else []),
                *(["--armed"] if armed else []),
                "--storage", str(storage)]
        if key_file is not None:
            args += ["--key-file", str(key_file)]
        args += list(self.extra_args.get(robot, ()))
        env = {k: v for k, v in os.environ.items() if k != "COVCTL_SIGNING_KEY_FILE"}
        env.update(self.env)
        with log.open("ab") as fh:
            fh.write(f"--- start {n}: {' '.join(args)}\n".encode())
            fh.flush()
            proc = subprocess.Popen(args, pass_fds=(radio_fd, can_fd), stdin=subprocess.DEVNULL,
                                    stdout=fh, stderr=fh, env=env)
        node = NodeProcess(robot, proc, log, n)
        self.nodes[robot] = node
        return node

    def _start_qemu(self, robot: int, n: int, log: Path, radio_fd: int, can_fd: int,
                    key_file: Path | None, lockstep: bool, armed: bool,
                    storage: Path) -> NodeProcess:
        """The node's image under QEMU: the boot configuration and key in its
        NVRAM with its storage file (qemu_node.nvram_image), the radio pty
        and CAN stream as UART0 and UART1, QMP on a socket of its own."""
        from covwire import signing

        key = signing.read_private_key_file(key_file) if key_file is not None else None
        stored = storage.read_bytes() if storage.exists() else b""
        boot = self.rundir / "nodes" / f"robot{robot}.boot.nv"  # holds the key: owner only
        fd = os.open(boot, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "wb") as fh:
            fh.write(qemu_node.nvram_image(stored, robot, lockstep=lockstep, armed=armed,
                                           insecure=False, key=key))
        mine, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
        args = qemu_node.qemu_command(self.target, self.binary, boot, radio_fd, can_fd,
                                      theirs.fileno())
        try:
            with log.open("ab") as fh:
                fh.write(f"--- start {n}: {' '.join(args)}\n".encode())
                fh.flush()
                proc = subprocess.Popen(args, pass_fds=(radio_fd, can_fd, theirs.fileno()),
                                        stdin=subprocess.DEVNULL, stdout=fh, stderr=fh)
        finally:
            theirs.close()
        node = NodeProcess(robot, proc, log, n, qmp=Qmp(mine), storage=storage)
        self.nodes[robot] = node
        return node

    def _qmp(self, robot: int) -> Qmp | None:
        """A node's QMP when the node is there to answer (not stopped)."""
        node = self.nodes.get(robot)
        if node is None or node.qmp is None or self.ticks_addr is None \
                or node.proc.poll() is not None or qemu_node.stopped(node.proc.pid):
            return None
        return node.qmp

    def counter(self, robot: int) -> tuple[int, int] | None:
        """(instructions executed, SysTick interrupts taken) by the robot's
        node since it started, for a target that counts them (cortex-m3:
        QEMU's icount and the HAL's tick count), else None; None too when
        the node is stopped (SIGSTOP) or does not answer."""
        qmp = self._qmp(robot)
        if qmp is None or self.ticks_addr is None:
            return None
        try:
            return qmp.reading(self.ticks_addr)
        except _QMP_ERRORS:
            return None

    def idle_costs(self, robots: Sequence[int]) -> dict[int, float]:
        """Instructions per idle SysTick wake-up of each robot's node (the
        interrupt and one idle turn of its event loop; qemu_node.step_count
        takes them out of a count), measured once per node start, all of
        ``robots`` together (they must be idle: no input on the way)."""
        todo = {r: q for r in robots if (q := self._qmp(r)) is not None
                and self.nodes[r].idle_cost is None}
        first: dict[int, tuple[int, int]] = {}
        for r, q in todo.items():
            with contextlib.suppress(*_QMP_ERRORS):
                first[r] = q.reading(self.ticks_addr or 0)
        if first:
            time.sleep(qemu_node.IDLE_CALIBRATION_S)
        for r, a in first.items():
            with contextlib.suppress(*_QMP_ERRORS):
                b = todo[r].reading(self.ticks_addr or 0)
                if b[1] > a[1]:
                    self.nodes[r].idle_cost = (b[0] - a[0]) / (b[1] - a[1])
        return {r: c for r in robots if (n := self.nodes.get(r)) is not None
                and (c := n.idle_cost) is not None}

    @property
    def stack_region_bytes(self) -> int | None:
        """The image's stack region (bytes), for a target that paints it."""
        return None if self.stack_symbols is None else \
            self.stack_symbols[1] - self.stack_symbols[0]

    def _read_stack(self, node: NodeProcess) -> None:
        """cortex-m3: the node's painted stack read back before it ends
        (qemu_node.stack_high_water); not for a node that is stopped
        (SIGSTOP) or does not answer."""
        if node.qmp is None or self.stack_symbols is None or node.proc.poll() is not None \
                or qemu_node.stopped(node.proc.pid):
            return
        bottom, top, paint_at = self.stack_symbols
        try:
            paint = node.qmp.read_word(paint_at)
            region = node.qmp.read_memory(
                bottom, top - bottom, self.rundir / "nodes" / f"robot{node.robot}.stack.bin")
        except _QMP_ERRORS:
            return
        used = qemu_node.stack_high_water(region, paint)
        self.stack_used[node.robot] = max(used, self.stack_used.get(node.robot, 0))

    def _save_storage(self, node: NodeProcess) -> None:
        """cortex-m3: the NVRAM back to the storage file before the node is
        killed (a host node writes its file as it goes); not for a node that
        is stopped (SIGSTOP) or does not answer."""
        if node.qmp is None or node.storage is None or self.nvram_addr is None \
                or node.proc.poll() is not None or qemu_node.stopped(node.proc.pid):
            return
        try:
            nv = node.qmp.save_nvram(self.nvram_addr,
                                     self.rundir / "nodes" / f"robot{node.robot}.save.nv")
        except _QMP_ERRORS:
            return
        fd = os.open(node.storage, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "wb") as fh:
            fh.write(qemu_node.storage_of(nv))

    def output(self, robot: int) -> str:
        node = self.nodes.get(robot)
        if node is None or not node.log_path.exists():
            return ""
        text = node.log_path.read_text(errors="replace")
        marker = f"--- start {node.starts}:"
        k = text.rfind(marker)
        body = text[k:] if k >= 0 else text
        return body.split("\n", 1)[1] if "\n" in body else ""

    def alive(self, robot: int) -> bool:
        node = self.nodes.get(robot)
        return node is not None and node.proc.poll() is None

    def poll(self, t_s: float) -> list[NodeReport]:
        """Nodes that ended on their own since the last poll (crashes)."""
        out = []
        for robot, node in list(self.nodes.items()):
            rc = node.proc.poll()
            if rc is not None:
                out.append(self._ended(robot, t_s, rc, scheduled=False))
        return out

    def _ended(self, robot: int, t_s: float, rc: int, scheduled: bool) -> NodeReport:
        out = self.output(robot)
        node = self.nodes.pop(robot)
        if node.qmp is not None:
            node.qmp.close()
            # QEMU ends cleanly on SIGTERM, SIGINT, SIGHUP, which kill a host node
            by = qemu_node.terminated_by(out) if rc == 0 else None
            rc = -by if by is not None else rc
        sig = signal.Signals(-rc).name if rc < 0 else ""
        rep = NodeReport(robot, t_s, rc, sig, scheduled, out)
        self.reports.append(rep)
        return rep

    def kill(self, robot: int, t_s: float, sig: int = signal.SIGKILL,
             scheduled: bool = True) -> NodeReport | None:
        node = self.nodes.get(robot)
        if node is None:
            return None
        self._read_stack(node)
        if sig == signal.SIGKILL:
            self._save_storage(node)
        with contextlib.suppress(ProcessLookupError):
            node.proc.send_signal(sig)
        try:
            rc = node.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            node.proc.kill()
            rc = node.proc.wait()
        return self._ended(robot, t_s, rc, scheduled)

    def signal(self, robot: int, sig: int) -> None:
        """Sends a signal without waiting (the next poll reports the outcome)."""
        node = self.nodes.get(robot)
        if node is not None:
            with contextlib.suppress(ProcessLookupError):
                node.proc.send_signal(sig)

    def stop_all(self) -> None:
        """Ends every node (the harness closes the radio links first, so they
        exit on their own; stragglers are killed)."""
        for _robot, node in list(self.nodes.items()):
            if node.qmp is not None:  # QEMU does not end with its radio link
                self._read_stack(node)
                node.qmp.close()
                node.proc.kill()
            try:
                node.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                node.proc.kill()
                node.proc.wait()
        self.nodes.clear()
