"""The node supervisor (hil/lockstep/supervisor.py) with a stand-in node
program: spawn (the arguments and inherited descriptors a node gets),
scheduled kill, revive (a fresh start and its own output), a crash and a
signal reported with exit status and output, and the end of a run."""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from hil.lockstep.supervisor import NodeReport, Supervisor

# A node stand-in: says which descriptors it got, crashes when asked to,
# else waits to be stopped.
FAKE_NODE = """#!/bin/sh
echo "node $2 up: $*"
echo "env: ${FAKE_NODE_ENV:-none}"
for fd in $(echo "$*" | grep -o 'fd:[0-9]*' | cut -d: -f2); do
  [ -e /proc/$$/fd/$fd ] && echo "has fd $fd" >&2
done
case "$*" in *--crash*) echo "assertion failed: the end" >&2; exit 3;; esac
exec sleep 30
"""


@pytest.fixture
def fake_node(tmp_path: Path) -> Path:
    exe = tmp_path / "fake-node"
    exe.write_text(FAKE_NODE)
    exe.chmod(0o755)
    return exe


@pytest.fixture
def fds() -> Iterator[tuple[int, int]]:
    r, w = os.pipe()
    yield r, w
    os.close(r)
    os.close(w)


def _wait_output(sup: Supervisor, robot: int, text: str) -> str:
    deadline = time.monotonic() + 5.0
    while text not in sup.output(robot) and time.monotonic() < deadline:
        time.sleep(0.01)
    return sup.output(robot)


def _wait_reports(sup: Supervisor, t_s: float) -> list[NodeReport]:
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        reps = sup.poll(t_s)
        if reps:
            return reps
        time.sleep(0.01)
    return []


def test_spawn_kill_revive(tmp_path: Path, fake_node: Path, fds: tuple[int, int]) -> None:
    sup = Supervisor(tmp_path / "run", binary=fake_node)
    sup.start(1, *fds, key_file=tmp_path / "k.key")
    assert sup.alive(1) and not sup.alive(2)
    out = _wait_output(sup, 1, "has fd")
    radio, can_fd = fds
    assert (f"node 1 up: --id 1 --radio fd:{radio} --can fd:{can_fd} --lockstep --armed "
            f"--storage {tmp_path / 'run' / 'nodes' / 'robot1.nv'} --key-file "
            f"{tmp_path / 'k.key'}") in out
    _wait_output(sup, 1, f"has fd {can_fd}")
    assert f"has fd {radio}" in sup.output(1) and f"has fd {can_fd}" in sup.output(1)
    assert sup.poll(0.5) == []  # running: nothing to report

    rep = sup.kill(1, 1.5)
    assert rep is not None and rep.scheduled and rep.signal == "SIGKILL"
    assert (rep.robot, rep.t_s, rep.returncode) == (1, 1.5, -signal.SIGKILL)
    assert "stopped as scheduled" in rep.describe() and not sup.alive(1)
    assert sup.kill(1, 1.6) is None  # already down
    assert sup.poll(2.0) == []  # a scheduled kill is not a crash

    node = sup.start(1, *fds, lockstep=False)
    assert node.starts == 2 and sup.alive(1)
    out = _wait_output(sup, 1, "node 1 up")
    assert "--lockstep" not in out and out.count("node 1 up") == 1  # this start's output only
    log = (tmp_path / "run" / "nodes" / "robot1.stderr").read_text()
    assert log.count("--- start ") == 2
    sup.kill(1, 3.0)
    assert [r.robot for r in sup.reports] == [1, 1]


def test_crash_and_signal_are_reported(tmp_path: Path, fake_node: Path,
                                       fds: tuple[int, int]) -> None:
    sup = Supervisor(tmp_path / "run", binary=fake_node, extra_args={2: ["--crash"]})
    sup.start(1, *fds)
    sup.start(2, *fds)
    (rep,) = _wait_reports(sup, 0.7)
    assert (rep.robot, rep.returncode, rep.signal, rep.scheduled) == (2, 3, "", False)
    assert "assertion failed: the end" in rep.output
    assert "node 2 CRASHED at t = 0.70 s (exit status 3)" in rep.describe()
    assert "assertion failed" in rep.describe()
    assert rep.as_dict()["returncode"] == 3 and not sup.alive(2)

    sup.signal(1, signal.SIGTERM)  # not waited for: the next poll reports it
    (rep1,) = _wait_reports(sup, 0.9)
    assert (rep1.robot, rep1.signal, rep1.scheduled) == (1, "SIGTERM", False)
    assert "signal SIGTERM" in rep1.describe()
    assert sup.reports == [rep, rep1]


def test_start_options(tmp_path: Path, fake_node: Path, fds: tuple[int, int]) -> None:
    """Disarmed, free-running, a storage file of its own, an environment
    variable added (the node tests' sanitizer options)."""
    sup = Supervisor(tmp_path / "run", binary=fake_node, env={"FAKE_NODE_ENV": "set"})
    sup.start(3, *fds, lockstep=False, armed=False, storage=tmp_path / "own.nv")
    out = _wait_output(sup, 3, "env:")
    assert f"--storage {tmp_path / 'own.nv'}" in out and "env: set" in out
    assert "--armed" not in out and "--lockstep" not in out
    sup.kill(3, 0.0)


def test_stop_all_and_missing_binary(tmp_path: Path, fake_node: Path,
                                     fds: tuple[int, int]) -> None:
    with pytest.raises(FileNotFoundError, match="make firmware"):
        Supervisor(tmp_path / "run", binary=tmp_path / "no-such-node")
    sup = Supervisor(tmp_path / "run", binary=fake_node)
    procs = [sup.start(k, *fds).proc for k in (1, 2)]
    procs[0].send_signal(signal.SIGTERM)  # ends on its own (its radio closed, in a run)
    t0 = time.monotonic()
    sup.stop_all()  # robot 2 does not: killed after the 5 s grace
    assert sup.nodes == {} and [p.returncode for p in procs] == [-signal.SIGTERM,
                                                                 -signal.SIGKILL]
    assert time.monotonic() - t0 >= 4.5
