"""libFuzzer on every decoder entry point of the node (radio byte stream,
CAN frames, CAN-over-stream bytes, the herd box's NMEA 0183 GPS bytes)
from generated seed corpora; the executions each target ran without a
crash go to build/reports/fuzz.json."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tests.firmware.build_helpers import BUILD, REPO, describe, make, require_tool

TARGETS = ("radio", "can", "can_stream", "nmea")
REPORT = BUILD / "reports" / "fuzz.json"


def _run(seconds: int) -> dict[str, int]:
    require_tool("clang")
    proc = make("fuzzers")
    assert proc.returncode == 0, describe(proc)
    seeds = BUILD / "fuzz" / "seeds"
    gen = subprocess.run([sys.executable, str(REPO / "tests" / "protocol" / "make_seeds.py"),
                          str(seeds)], cwd=REPO, capture_output=True, text=True,
                         env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"}, check=False)
    assert gen.returncode == 0, gen.stderr
    procs = {}
    for t in TARGETS:
        corpus = BUILD / "fuzz" / f"corpus_{t}"
        corpus.mkdir(parents=True, exist_ok=True)
        procs[t] = subprocess.Popen(
            [str(BUILD / "fuzz" / f"fuzz_{t}"), f"-max_total_time={seconds}",
             "-print_final_stats=1", "-timeout=10", "-rss_limit_mb=1024",
             f"-artifact_prefix={BUILD / 'fuzz'}/crash_{t}_", str(corpus), str(seeds / t)],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    counts: dict[str, int] = {}
    for t, p in procs.items():
        out, _ = p.communicate(timeout=seconds + 120)
        assert p.returncode == 0, f"fuzz_{t} found a problem:\n{out[-4000:]}"
        m = re.search(r"stat::number_of_executed_units:\s*(\d+)", out)
        assert m, out[-2000:]
        counts[t] = int(m.group(1))
    REPORT.parent.mkdir(parents=True, exist_ok=True)
    old = json.loads(REPORT.read_text()) if REPORT.exists() else {}
    old[f"{seconds}s"] = counts
    REPORT.write_text(json.dumps(old, indent=2))
    return counts


def test_fuzz_short() -> None:
    counts = _run(15)
    assert all(c > 1000 for c in counts.values()), counts


@pytest.mark.slow
def test_fuzz_long() -> None:
    counts = _run(600)
    assert all(c > 100000 for c in counts.values()), counts


def test_seed_corpus_is_generated_not_committed() -> None:
    tracked = subprocess.run(["git", "ls-files", "tests/protocol"], cwd=REPO,
                             capture_output=True, text=True, check=False).stdout
    assert "corpus" not in tracked and Path(REPO / "tests" / "protocol" / "make_seeds.py").is_file()
