"""One campaign task on a worker: the run as a subprocess of the project's
own program (hil/hil_run.py, hil/hil_quad.py or hil/demo.py) in its run
directory, and its record (task.json) whether it passed, failed or timed
out.  A worker needs only the project's checkout, venv and build: the task
carries its scenario file's text, so overrides need no shared disk beyond the
run directory.

The run's process dies with the worker that started it (PR_SET_PDEATHSIG),
so a task that Dask reschedules after losing a worker never has two writers.
"""

from __future__ import annotations

import ctypes
import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path
from typing import Any

from hil.campaigns.campaign_file import Task

REPO = Path(__file__).resolve().parents[2]
RECORD = "task.json"
TAIL_LINES = 30  # of the program's output, kept in the record of a failed run


def program(task: Task) -> list[str]:
    """The command line of the task's run (without --out)."""
    algorithm = tomllib.loads(task.scenario_toml).get("algorithm")
    mod = ("hil.demo" if task.mode == "demo" else
           "hil.hil_quad" if algorithm == "camera" else "hil.hil_run")
    cmd = [sys.executable, "-m", mod, "--seed", str(task.seed)]
    if task.steps is not None:
        cmd += ["--steps", str(task.steps)]
    if task.mode == "demo" and not task.reference:
        cmd += ["--no-reference"]
    if task.mode == "hil":
        cmd += ["--udp", "", "--no-progress", "--target", task.target]
        for item in task.variant.inject:
            cmd += ["--inject", item]
        for f in task.variant.faults:
            cmd += ["--fault", f]
    return cmd


def done_record(run_dir: Path, key: str) -> dict[str, Any] | None:
    """The task's record if it completed with this key (a rerun skips it)."""
    try:
        rec = json.loads((run_dir / RECORD).read_text())
    except (OSError, ValueError):
        return None
    if rec.get("key") == key and rec.get("status") == "ok":
        return dict(rec)
    return None


def _die_with_parent() -> None:  # pragma: no cover - runs in the child
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def run(task: Task, out: str, timeout_s: float) -> dict[str, Any]:
    """Runs ``task`` into ``out/runs/<run_name>`` and returns its record:
    coordinates, status ("ok", "failed", "timeout"), error, wall time and the
    summary.json it wrote (when it wrote one)."""
    run_dir = Path(out) / "runs" / task.run_name
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / RECORD).unlink(missing_ok=True)
    scen_file = run_dir / "scenario.toml"
    scen_file.write_text(task.scenario_toml)
    summary_file = run_dir / "summary.json"
    summary_file.unlink(missing_ok=True)
    cmd = [*program(task), "--scenario", str(scen_file), "--out", str(run_dir)]
    t0 = time.monotonic()
    status, error = "ok", ""
    log = run_dir / "output.txt"
    with log.open("w") as fh:
        try:
            proc = subprocess.run(cmd, cwd=REPO, stdout=fh, stderr=subprocess.STDOUT,
                                  timeout=timeout_s, preexec_fn=_die_with_parent,
                                  env={**os.environ, "MAVLINK20": "1"})
            if proc.returncode != 0:
                status = "failed"
                error = f"exit status {proc.returncode}"
        except subprocess.TimeoutExpired:
            status, error = "timeout", f"no result within {timeout_s:g} s"
    wall = time.monotonic() - t0
    summary: dict[str, Any] | None = None
    try:
        summary = json.loads(summary_file.read_text())
    except (OSError, ValueError):
        if status == "ok":
            status, error = "failed", "the run wrote no summary.json"
    if status != "ok":
        tail = log.read_text(errors="replace").splitlines()[-TAIL_LINES:]
        error = error + ("\n" + "\n".join(tail) if tail else "")
    rec = {"key": task.key, "run_name": task.run_name, "scenario": task.scenario,
           "seed": task.seed, "variant": task.variant.name,
           "inject": list(task.variant.inject), "faults": list(task.variant.faults),
           "overrides": {k: v for k, v in task.variant.overrides},
           "mode": task.mode, "target": task.target, "steps": task.steps,
           "status": status, "error": error, "wall_s": wall, "worker_pid": os.getpid(),
           "command": cmd, "summary": summary}
    (run_dir / RECORD).write_text(json.dumps(rec, indent=2, default=str) + "\n")
    return rec
