"""tools/bench.py's learning-law section: the benchmark programs' command
lines (the older ones unchanged), the continuous-mode table's formatting on
made-up figures, and bench_coverage's Sec. 4.8 layout against the scenario it
copies (no valgrind or QEMU run: no timed tests)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from hil.reference.coverage_exact import delaunay_neighbours
from hil.scenarios import scenario
from tools import bench
from tools.bench_common import key_values


def test_older_command_lines_are_unchanged() -> None:
    n, pitch, rule, layout = bench.FOCUS
    assert bench.host_tail("lms", None, None) == []
    assert bench.host_tail("gradient", None, None) == ["-", "gradient"]
    assert bench.arm_append(n, pitch, rule, 10, layout, None, "lms", None, None) == "16 20 0 10 0"
    assert (bench.arm_append(n, pitch, rule, 10, layout, None, "instant", None, None)
            == "16 20 0 10 0 1000000 3")
    assert bench.arm_append(n, pitch, rule, 1, "swarm", 0, "lms", None, None) == "16 20 0 1 1 0"


def test_new_arguments_fill_the_defaults_before_them() -> None:
    assert bench.host_tail("lms", 3, None) == ["-", "lms", "3"]
    assert bench.host_tail("lms", None, 16) == ["-", "lms", "-", "16"]
    assert (bench.arm_append(7, 10, "strips", 10, "ch4", None, "lms", None, 16)
            == "7 10 0 10 2 1000000 0 0 16")
    assert (bench.arm_append(16, 20, "strips", 1, "ring", 0, "lms", 3, None)
            == "16 20 0 1 0 0 0 3")


def test_speed_weighting_is_read_from_the_header(tmp_path: Path) -> None:
    h = tmp_path / "coverage.h"
    h.write_text("enum cov_data_weight {\n    COV_DATA_WINDOW = 1,\n};\n")
    assert bench.speed_data_weight(h) is None
    h.write_text("enum cov_data_weight {\n    COV_DATA_WINDOW = 1,\n    COV_DATA_SPEED = 3\n};\n")
    assert bench.speed_data_weight(h) == 3


def _host(insns: float, squares: int = 780, layout: str = "ring") -> bench.HostResult:
    return bench.HostResult(16, 20, "strips", layout, insns, squares, 0.37, 16, 0.02,
                            Path("none"))


def _arm(insns: float) -> bench.ArmResult:
    return bench.ArmResult(insns, 40.0, 780, 0.37, 2000)


def test_law_report_has_the_continuous_rows() -> None:
    laws = [bench.LawResult(law, _host(100_000.0), 10_000.0, _arm(130_000.0), 12_000, 130_000)
            for law in bench.LAWS]
    speed = bench.LawResult("lms", _host(99_000.0), 9_000.0, _arm(128_000.0), 11_000, 128_000, 3)
    cont = [
        bench.ContResult(7, _host(152_000.0, 36, "ch4"), 61_000.0, _arm(218_404.0), 79_656,
                         218_404),
        bench.ContResult(16, _host(345_000.0, 180, "ch4"), 61_000.0, _arm(523_856.0), 79_601,
                         523_856),
    ]
    builds = {"build/host/libcovctl.a": True, "build/cortex-m3/libcovctl.a": True}
    text = bench.law_report([*laws, speed], "", cont, "", builds, 3)
    assert "| lms, data weight speed (3) | 99,000 |" in text
    assert "has no `COV_DATA_SPEED`" not in text
    rows = [ln for ln in text.splitlines() if ln.startswith("| continuous")]
    assert len(rows) == 2
    cells = [c.strip() for c in rows[0].strip("|").split("|")]
    assert cells == ["continuous, 7 x 7 cell grid (Sec. 4.8)", "152,000", "61,000", "40.1 %",
                     "218,404", "79,656", "36.5 %", "54.6 %", "36", "16",
                     "no (COV_WITH_CONTINUOUS=0)"]
    assert "16 x 16: 523,856 instructions, 131.0 % (does NOT fit)" in text
    assert "7 x 7: 218,404 instructions, 54.6 % (fits)" in text
    assert "`build/host/libcovctl.a`, `build/cortex-m3/libcovctl.a`" in text
    # without the speed weighting the text says why its row is missing
    text = bench.law_report(laws, "", cont, "", builds, None)
    assert "data weight speed" not in text and "has no `COV_DATA_SPEED`" in text
    # without QEMU figures the rows stay, with dashes
    bare = [bench.ContResult(c.cell_grid, c.host, c.host_adapt, None, None, None) for c in cont]
    text = bench.continuous_report(bare, "QEMU run failed: x", builds)
    assert "| continuous, 16 x 16 cell grid (largest) | 345,000 | 61,000 | 17.7 % | - |" in text
    assert "Cortex-M3 figures missing: QEMU run failed: x" in text


def _c_positions() -> tuple[np.ndarray, list[int], dict[str, int]]:
    src = bench.BENCH_SRC.read_text()
    body = re.search(r"bench_ch4_um\[BENCH_CH4_ROBOTS\]\[2\] = \{(.*?)\};", src, re.S)
    order = re.search(r"bench_ch4_order\[BENCH_CH4_ROBOTS - 1\] = \{(.*?)\};", src, re.S)
    assert body is not None and order is not None
    um = [int(v) for v in re.findall(r"\d+", body.group(1))]
    defs = {k: int(v) for k, v in re.findall(r"#define (BENCH_CH4_\w+) (\d+)", src)}
    return (np.array(um, dtype=np.float64).reshape(-1, 2) / 1e6,
            [int(v) for v in re.findall(r"\d+", order.group(1))], defs)


def test_ch4_layout_is_the_scenarios_start() -> None:
    pos, order, defs = _c_positions()
    start = scenario.load_coverage("ch4-consensus").start_positions()
    assert pos.shape == start.shape == (defs["BENCH_CH4_ROBOTS"], 2)
    assert np.abs(pos - start).max() <= 0.5e-6
    me = defs["BENCH_CH4_SELF"]
    assert sorted(order) == [r for r in range(len(pos)) if r != me]
    nbrs = delaunay_neighbours(start)[me]
    assert len(nbrs) == defs["BENCH_CH4_DELAUNAY"] == bench.CONT_CASE[0]
    assert sorted(order[: len(nbrs)]) == nbrs
    # the nearest the middle
    assert int(np.argmin(np.linalg.norm(start - 0.5, axis=1))) == me


@pytest.mark.parametrize("grid", bench.CONT_GRIDS)
def test_ch4_layout_runs_the_continuous_step(tmp_path: Path, grid: int) -> None:
    exe = tmp_path / "bench_coverage"
    bench.build_host_bench(exe)
    n, pitch, rule, layout = bench.CONT_CASE
    out = subprocess.run([str(exe), str(n), str(pitch), rule, "1", layout,
                          *bench.host_tail("lms", None, grid)],
                         capture_output=True, text=True, check=True).stdout
    kv = key_values(out)
    assert kv["mode"] == "continuous" and kv["cell_grid"] == str(grid)
    assert kv["n_voronoi"] == str(n) and kv["flags"] == "0x0"
    assert float(kv["cell_area_m2"]) == pytest.approx(0.047, abs=5e-4)
    # the cell grid: at most grid^2 points, most of them inside a 7-gon
    assert grid * grid // 2 < int(kv["grid_squares"]) <= grid * grid
    # a law other than LMS is refused in continuous mode
    bad = subprocess.run([str(exe), str(n), str(pitch), rule, "1", layout, "-", "gradient"],
                         capture_output=True, text=True, check=False)
    assert bad.returncode == 1 and "set-up failed" in bad.stderr
