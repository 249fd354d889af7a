"""Benchmarks of the H_alpha step (``make bench``), beside the Voronoi step
and Algorithm 1's step on the same robot and neighbours (bench/bench_halpha.c:
the Sec. 5.3.1 set-up, the robot near the middle of an (n + 1)-robot swarm,
phi = K(q)^T a with the true a, every neighbour heard).

Prints Markdown:

1. Instructions per step at 8 neighbours, 0.02 m: H_alpha at alpha = -1,
   -20 and 1, the potential field (3.16), the Voronoi step with phi known
   (``cov_cell``), Algorithm 1's ``cov_step`` and the adaptive H_alpha step
   of Sec. 4.5 (``halpha_adapt_step``, alpha = -1); host (valgrind callgrind,
   ``--toggle-collect=bench_ha_step*``) and Cortex-M3 (QEMU mps2-an385,
   ``-icount shift=0``, bench/arm/main_halpha.c) when QEMU is there.
2. Sec. 3.3.4's complexity claim on the host: the H_alpha step (alpha = -1)
   against the Voronoi step as the number of neighbours n grows (0.05 m
   grid) and as the grid grows (n = 4), with the instructions per grid
   point and robot.  Nothing is asserted.

Run from the repository root: ``.venv/bin/python -m tools.bench_halpha``.
"""

from __future__ import annotations

import re
import shutil
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from tools.bench import ARM_SRC, build_arm_image, build_host_bench, ensure_libraries, qemu_cmd
from tools.bench_common import OUT, REPO, key_values, run

SRC = REPO / "bench" / "bench_halpha.c"
HOST_BIN = OUT / "bench_halpha"
ARM_ELF = OUT / "arm" / "bench_halpha_cm3.elf"

# bench_halpha.c's KIND numbers
KINDS = {
    "H_alpha, alpha = -1": 0,
    "H_alpha, alpha = -20": 1,
    "H_alpha, alpha = 1 (no powers)": 2,
    "potential field (3.16)": 3,
    "Voronoi step, phi known (cov_cell)": 4,
    "Algorithm 1 step (cov_step)": 5,
    "adaptive H_alpha (Sec. 4.5), alpha = -1": 6,
}
FOCUS = (8, 20)  # neighbours, pitch (mm)
SWEEP_N = (2, 4, 8, 16)  # at SWEEP_N_PITCH
SWEEP_N_PITCH = 50
SWEEP_PITCH = (50, 20, 10)  # at SWEEP_PITCH_N
SWEEP_PITCH_N = 4
REPS = 1  # measured steps (plus one warm-up; both are counted and divided)
ARM_REPS = 1
SWARM = 1  # bench_coverage.c's BENCH_LAYOUT_SWARM


@dataclass
class Count:
    insns: float  # per step
    n_grid: int
    n_points: int


def callgrind(kind: int, neighbours: int, pitch_mm: int, outdir: Path) -> Count:
    prof = outdir / f"callgrind.halpha.{kind}.{neighbours}.{pitch_mm}.out"
    proc = run(["valgrind", "--tool=callgrind", "--toggle-collect=bench_ha_step*",
                f"--callgrind-out-file={prof}", HOST_BIN, str(kind), str(neighbours),
                str(pitch_mm), str(REPS), str(SWARM)])
    kv = key_values(proc.stdout)
    m = re.search(r"^(?:summary|totals):\s*(\d+)", prof.read_text(), re.MULTILINE)
    if m is None:
        raise RuntimeError(f"no instruction total in {prof}")
    return Count(int(m.group(1)) / int(kv["calls"]), int(kv["n_grid"]), int(kv["n_points"]))


def qemu(kind: int, neighbours: int, pitch_mm: int) -> float:
    """Cortex-M3 instructions per step (SysTick under -icount shift=0,
    calibrated on a loop of known length, as tools/bench.py does)."""
    append = f"{neighbours} {pitch_mm} {kind} {ARM_REPS} {SWARM}"
    proc = run(qemu_cmd(["-icount", "shift=0"], append, ARM_ELF), timeout=300)
    kv = key_values(proc.stdout + "\n" + proc.stderr)
    if "step_ticks" not in kv:
        raise RuntimeError(f"Cortex-M3 bench failed: {proc.stdout} {proc.stderr}")
    per_tick = int(kv["calib_insns"]) / int(kv["calib_ticks"])
    return int(kv["step_ticks"]) * per_tick / int(kv["measured"])


def table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def fmt(v: float) -> str:
    return f"{v:,.0f}"


def main(argv: Sequence[str] | None = None) -> int:
    del argv
    ensure_libraries()
    build_host_bench(HOST_BIN, SRC)
    have_qemu = shutil.which("qemu-system-arm") is not None
    if have_qemu:
        build_arm_image(ARM_SRC / "main_halpha.c", ARM_ELF)
    with tempfile.TemporaryDirectory() as tmp:
        outdir = Path(tmp)
        n, pitch = FOCUS
        print(f"## H_alpha step beside Algorithm 1 ({n} neighbours, {pitch / 1000:g} m grid)\n")
        rows = []
        grid_points = 0
        for name, kind in KINDS.items():
            c = callgrind(kind, n, pitch, outdir)
            grid_points = max(grid_points, c.n_grid)
            arm = fmt(qemu(kind, n, pitch)) if have_qemu else "(no QEMU)"
            rows.append([name, fmt(c.insns), arm])
        print(table(["step", "host x86-64 insns", "Cortex-M3 insns"], rows))
        print("\nH_alpha sums over every grid centre of Q "
              f"({grid_points} at this pitch) "
              "with every robot's term; the Voronoi step over its own cell only.\n")

        print("## Sec. 3.3.4: H_alpha (alpha = -1) against the Voronoi step (host insns)\n")
        rows = []
        cases = [(k, SWEEP_N_PITCH) for k in SWEEP_N] + \
            [(SWEEP_PITCH_N, p) for p in SWEEP_PITCH if p != SWEEP_N_PITCH]
        for k, p in cases:
            h = callgrind(0, k, p, outdir)
            v = callgrind(KINDS["Voronoi step, phi known (cov_cell)"], k, p, outdir)
            rows.append([str(k), f"{p / 1000:g}", str(h.n_grid), fmt(h.insns), fmt(v.insns),
                         f"{h.insns / v.insns:.0f}", f"{h.insns / (h.n_grid * (k + 1)):.0f}"])
        print(table(["n", "pitch (m)", "grid points m", "H_alpha", "Voronoi (cov_cell)",
                     "ratio", "H_alpha per point and robot"], rows))
        print("\nThe thesis counts both as O(n m); here the Voronoi step sums only its "
              "cell's squares (about m / (n + 1)) by row prefix sums, while H_alpha pays "
              "a log2 and a 2^x per robot at every grid point.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
