"""Behaviour fingerprint of the whole loop: every scenario at its seed, short.

Runs each HIL scenario (and the closed-loop demo) for a few steps at the
scenario's own seed and records the SHA-256 of the run record's
deterministic files: the MAVLink traffic (``mavlink.tlog``), the CAN traffic
(``can.asc`` less its wall-clock ``date`` line, HIL only) and the time series
(``timeseries.csv``).  A change
that is meant to move code, not behaviour, must leave every hash as it was:

    .venv/bin/python -m tools.behaviour_hashes --record tools/behaviour_hashes.json
    ... restructure ...
    .venv/bin/python -m tools.behaviour_hashes --check tools/behaviour_hashes.json

``--check`` exits 1 naming every file whose hash changed.  A change that is
meant to change behaviour (a new learning law, new gains) records a new
baseline in the same commit and says why.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# (kind, scenario, steps): short enough for a few minutes in all, long enough
# that every link, the learning and (quad3) a removal are exercised.
RUNS: tuple[tuple[str, str, int], ...] = (
    ("hil", "swarmbot-sim16", 12),
    ("hil", "swarmbot-light16", 8),
    ("hil", "sim20-consensus", 20),
    ("hil", "sim20-basic", 20),
    ("hil", "quad3-failures", 155),
    ("hil", "quad10-nonconvex", 8),
    ("hil", "quad3-rect", 20),
    ("demo", "swarmbot-sim16", 20),
)
HASHED = ("mavlink.tlog", "can.asc", "timeseries.csv")


def _command(kind: str, scenario: str, steps: int, out: Path) -> list[str]:
    py = sys.executable
    if kind == "demo":
        return [py, "-m", "hil.demo", "--scenario", scenario, "--steps", str(steps),
                "--out", str(out), "--no-reference"]
    toml = (ROOT / "hil" / "scenarios" / f"{scenario}.toml").read_text()
    prog = "hil.hil_quad" if 'algorithm = "camera"' in toml else "hil.hil_run"
    return [py, "-m", prog, "--scenario", scenario, "--steps", str(steps), "--out", str(out),
            "--udp", "", "--no-progress"]


def _content(path: Path) -> bytes:
    """The file's bytes, less what names the wall clock (ASC's ``date`` line)."""
    data = path.read_bytes()
    if path.suffix == ".asc" and data.startswith(b"date "):
        data = data.split(b"\n", 1)[1]
    return data


def fingerprint(only: set[str] | None = None) -> dict[str, str]:
    """{"kind/scenario/file": sha256} for every run of RUNS."""
    hashes: dict[str, str] = {}
    with tempfile.TemporaryDirectory(prefix="covctl-hashes-") as tmp:
        for kind, scenario, steps in RUNS:
            key = f"{kind}/{scenario}"
            if only and key not in only:
                continue
            out = Path(tmp) / f"{kind}-{scenario}"
            cmd = _command(kind, scenario, steps, out)
            print(f"{key}: {steps} steps", file=sys.stderr, flush=True)
            done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=False)
            if done.returncode != 0:
                raise SystemExit(f"{key}: exited {done.returncode}\n{done.stderr[-3000:]}")
            for name in HASHED:
                path = out / name
                if path.exists():
                    hashes[f"{key}/{name}"] = hashlib.sha256(_content(path)).hexdigest()
    return hashes


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    group = ap.add_mutually_exclusive_group(required=True)
    group.add_argument("--record", type=Path, metavar="FILE", help="write the hashes")
    group.add_argument("--check", type=Path, metavar="FILE", help="compare with FILE")
    ap.add_argument("--only", action="append", default=None, metavar="KIND/SCENARIO",
                    help="run only these (e.g. hil/swarmbot-sim16); repeatable")
    args = ap.parse_args(argv)
    hashes = fingerprint(set(args.only) if args.only else None)
    if args.record:
        args.record.write_text(json.dumps(hashes, indent=2, sort_keys=True) + "\n")
        print(f"recorded {len(hashes)} hashes in {args.record}")
        return 0
    want: dict[str, str] = json.loads(args.check.read_text())
    if args.only:
        want = {k: v for k, v in want.items() if k.rsplit("/", 1)[0] in set(args.only)}
    bad = [k for k in sorted(set(want) | set(hashes)) if want.get(k) != hashes.get(k)]
    for k in bad:
        print(f"changed: {k}: {want.get(k, 'absent')} -> {hashes.get(k, 'absent')}")
    print(f"{len(want) - len(bad)} of {len(want)} hashes unchanged")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
