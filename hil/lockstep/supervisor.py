"""Spawns and supervises the node processes of a HIL run: one SwarmBot host
build (``make firmware`` -> build/node/host/swarmbot) per robot, given its
radio pty and CAN stream as inherited descriptors, its storage file and
(optionally) a key file.  Kills and restarts nodes on schedule; a node that
exits on its own is reported with its exit status and output (stderr kept
in the run directory), never ignored."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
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


@dataclass
class Supervisor:
    rundir: Path
    binary: Path = NODE_BINARY
    extra_args: dict[int, Sequence[str]] = field(default_factory=dict)
    nodes: dict[int, NodeProcess] = field(default_factory=dict)
    reports: list[NodeReport] = field(default_factory=list)
    starts: dict[int, int] = field(default_factory=dict)
    env: dict[str, str] = field(default_factory=dict)  # added to the nodes' environment

    def __post_init__(self) -> None:
        if not self.binary.is_file():
            raise FileNotFoundError(f"{self.binary}: no node binary (run `make firmware`)")
        (self.rundir / "nodes").mkdir(parents=True, exist_ok=True)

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
        args = [str(self.binary), "--id", str(robot), "--radio", f"fd:{radio_fd}",
                "--can", f"fd:{can_fd}", *(["--lockstep"] if lockstep else []),
                *(["--armed"] if armed else []),
                "--storage", str(storage or self.rundir / "nodes" / f"robot{robot}.nv")]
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
        sig = signal.Signals(-rc).name if rc < 0 else ""
        rep = NodeReport(robot, t_s, rc, sig, scheduled, self.output(robot))
        self.reports.append(rep)
        del self.nodes[robot]
        return rep

    def kill(self, robot: int, t_s: float, sig: int = signal.SIGKILL,
             scheduled: bool = True) -> NodeReport | None:
        node = self.nodes.get(robot)
        if node is None:
            return None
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
            try:
                node.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                node.proc.kill()
                node.proc.wait()
        self.nodes.clear()
