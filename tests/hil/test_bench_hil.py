"""tools/bench_hil.py runs on a tiny case and prints its tables (the numbers
themselves are not asserted: no timed tests); the scaled scenarios keep
sim16's density."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Polygon

from tests.node.harness import build_node
from tools import bench_hil


def test_scaled_scenarios_keep_the_density() -> None:
    base = bench_hil.scaled_sim16(16)
    for n in (32, 64, 128):
        sc = bench_hil.scaled_sim16(n)
        assert sc.n_robots == n
        area = Polygon(sc.params.env).area
        assert n / area == pytest.approx(16 / Polygon(base.params.env).area)
        s = np.sqrt(n / 16)
        assert np.allclose(sc.params.mu, base.params.mu * s)
        assert np.allclose(sc.params.sigma, base.params.sigma * s)
        assert sc.hil.ir_range == base.hil.ir_range
        assert Polygon(sc.params.env).contains(Polygon(np.asarray(sc.start_positions(1))
                                                       ).convex_hull)


def test_bench_prints_its_tables(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                 monkeypatch: pytest.MonkeyPatch) -> None:
    build_node("node-host")
    monkeypatch.setattr(bench_hil.importlib.util, "find_spec", lambda name: None)
    rc = bench_hil.main(["--robots", "2", "--steps", "2", "--latency-samples", "4",
                         "--free-samples", "2", "--target-robots", "1", "--target-steps", "2",
                         "--work", str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 0
    assert re.search(r"machine: .*\d+ cores", out)
    # one RTF row for N = 2 with a number in the RTF column and the shadow check passed
    row = re.search(r"^\| 2 \| 2 \| [\d.]+ \| [\d.]+ \| [\d.]+ \| ([\d.]+) \|.*shadow passed",
                    out, re.M)
    assert row is not None and float(row.group(1)) > 0
    assert re.search(r"^\| tick loop in all \| [\d.]+ \| 100 % \| [\d.]+ \| \d+ \|$", out, re.M)
    assert re.search(r"^\| CAN buses: .* \| [\d.]+ \| \d+ % \|", out, re.M)
    assert "| quad3-failures | - | not available" in out
    # the log sizes of a sim16 run: the CAN log as ASC and BLF (compressed: smaller), the tlog
    sizes = {m.group(1): int(m.group(2).replace(",", "")) for m in re.finditer(
        r"^\| [^|]+ \| (can\.asc|can\.blf|mavlink\.tlog) \| ([\d,]+) \| [\d,]+ \| [\d.]+ \|",
        out, re.M)}
    assert set(sizes) == {"can.asc", "can.blf", "mavlink.tlog"}
    assert 0 < sizes["can.blf"] < sizes["can.asc"] / 4
    # a row per target: the host's ratio to itself is 1, a board's a number with
    # its counted instructions and their cost
    assert re.search(r"^\| host \| [\d.]+ \| [\d.]+ \| [\d.]+ \| 1\.000 \| [\d.]+ \| - \| - \| "
                     r"shadow passed", out, re.M)
    for board in ("cortex-m3", "arm7tdmi"):
        assert re.search(rf"^\| {board} \| [\d.]+ \| [\d.]+ \| [\d.]+ \| [\d.]+ \| [\d.]+ \| "
                         r"[\d,]+ \| \d+ \| shadow passed", out, re.M), board
    for case in ("lockstep, 1 node", "lockstep, 16 nodes served at once", "free-running, 1 node"):
        assert re.search(rf"^\| {case} \| \d+ \| [\d.]+ \| [\d.]+ \| [\d.]+ \| [\d.]+ \|$", out,
                         re.M), case


def test_bench_rejects_bad_arguments(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        bench_hil.main(["--robots", "0"])
    assert "--robots" in capsys.readouterr().err
