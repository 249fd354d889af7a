"""Benchmarks of the Algorithm 2 step and the PID update (bench/bench_camera.c).

Prints Markdown:

1. Instructions per ``cam_step`` on the host (valgrind callgrind,
   ``--toggle-collect=cam_step``) for 1, 3 and 9 neighbours (§6.5 has ten
   robots) at three discretisations (dq, pitch) = (2, 4), (1, 2) [the
   run-time setting] and (0.5, 1) cm, circular field of view and constant
   phi; the rectangle, and phi with three Gaussians, at the run-time
   setting.  With the boundary points and squares each step covered.
2. Instructions per ``pid_update`` (``--toggle-collect=pid_update``).
3. The load on a 40 MHz core: the 1 Hz Algorithm 2 update plus the 33 Hz
   PID, in instructions per second over 40e6, assuming one instruction per
   cycle (CPI 1) and taking host x86-64 instruction counts as a stand-in
   for the Thumb-2 ones (the same C; the Cortex-M3 counts of Algorithm 1 in
   tools/bench.py give the ratio for that core).

``main()`` is the entry point (tools/bench.py calls it); run from the
repository root: ``.venv/bin/python -m tools.bench_camera``.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from tools.bench_common import BUILD, OUT, REPO, key_values, run
from tools.cflags import warn_core

BENCH_SRC = REPO / "bench" / "bench_camera.c"
HOST_BIN = OUT / "bench_camera"
HOST_LIB = BUILD / "host" / "libcovctl.a"

CLOCK_HZ = 40_000_000
WAYPOINT_HZ = 1
PID_HZ = 33
REPS = 5  # measured steps per callgrind run, plus one warm-up (all counted)
PID_REPS = 200

NEIGHBOURS = (1, 3, 9)
DISCRETISATIONS_MM = ((20, 40), (10, 20), (5, 10))  # (dq, pitch) in mm
RUN_TIME = (10, 20)

WARN = warn_core()  # the firmware's warnings (mk/warn-*.flags)






def table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |"]
    lines.append("|" + "|".join(["---"] * 2 + ["---:"] * (len(header) - 2)) + "|")
    lines.extend("| " + " | ".join(r) + " |" for r in rows)
    return "\n".join(lines)


def build() -> None:
    run(["make", "--no-print-directory", "-s", "host"])
    OUT.mkdir(parents=True, exist_ok=True)
    # -z now: no lazy PLT binding inside the first measured call
    run(["gcc", *WARN, f"-I{REPO / 'firmware' / 'include'}", "-O2", "-g",
         "-mgeneral-regs-only", BENCH_SRC, HOST_LIB, "-Wl,-z,now", "-o", HOST_BIN])


def callgrind(function: str, args: Sequence[str], tag: str) -> tuple[float, dict[str, str]]:
    """Instructions per call of ``function`` and the benchmark's key=values."""
    prof = OUT / f"callgrind.camera.{tag}.out"
    proc = run(["valgrind", "--tool=callgrind", f"--toggle-collect={function}",
                f"--callgrind-out-file={prof}", HOST_BIN, *args])
    kv = key_values(proc.stdout)
    m = re.search(r"^(?:summary|totals):\s*(\d+)", prof.read_text(), re.MULTILINE)
    if m is None:
        raise RuntimeError(f"no instruction total in {prof}")
    return int(m.group(1)) / int(kv["calls"]), kv


@dataclass
class CameraCase:
    fov: str
    phi: str
    neighbours: int
    dq_mm: int
    pitch_mm: int
    insns: float = 0.0
    boundary: str = ""
    squares: str = ""

    def measure(self) -> None:
        tag = f"{self.fov}.{self.phi}.{self.neighbours}.{self.dq_mm}.{self.pitch_mm}"
        self.insns, kv = callgrind("cam_step", [
            "camera", str(self.neighbours), str(self.dq_mm), str(self.pitch_mm), str(REPS),
            self.fov, self.phi,
        ], tag)
        if int(kv["sat"]) != 0:
            raise RuntimeError(f"{tag}: the benchmark step saturated")
        self.boundary = f"{kv['n_boundary']} ({kv['n_boundary_in']})"
        self.squares = f"{kv['n_cells']} ({kv['n_cells_in']})"

    def row(self) -> list[str]:
        phi = "1" if self.phi == "const" else "0.3 + 3 Gaussians"
        disc = f"{self.dq_mm / 10:g} / {self.pitch_mm / 10:g}"
        return [self.fov, phi, str(self.neighbours), disc, self.boundary, self.squares,
                f"{round(self.insns):,}"]


def main() -> int:
    """Builds, measures and prints the tables; 0 on success."""
    build()
    cases = [CameraCase("circle", "const", n, dq, p) for dq, p in DISCRETISATIONS_MM
             for n in NEIGHBOURS]
    cases += [CameraCase("rect", "const", n, *RUN_TIME) for n in NEIGHBOURS]
    cases += [CameraCase("circle", "gauss", n, *RUN_TIME) for n in (3, 9)]
    cases += [CameraCase("rect", "gauss", 9, *RUN_TIME)]
    for c in cases:
        c.measure()
    pid_insns, _ = callgrind("pid_update", ["pid", str(PID_REPS)], "pid")

    print("### Algorithm 2 step (`cam_step`), host instructions (callgrind)\n")
    print("Robot at z = 1.2 m (field of view radius 0.84 m, or 0.84 x 0.56 m) over the "
          "§6.5 U-shaped environment, neighbours on a 1.1 m ring, every field of view "
          "overlapping; boundary points and squares of B_i, in Q in brackets.\n")
    print(table(["FOV", "phi", "neighbours", "dq / pitch (cm)", "boundary points (in Q)",
                 "squares (in Q)", "instructions / step"], (c.row() for c in cases)))
    print(f"\n### PID update (`pid_update`)\n\n{round(pid_insns):,} host instructions "
          "per update.\n")

    def worst(fov: str, phi: str) -> float:
        return max(c.insns for c in cases if c.fov == fov and c.phi == phi
                   and (c.dq_mm, c.pitch_mm) == RUN_TIME)

    rows = []
    setups = (("circle", "const"), ("rect", "const"), ("circle", "gauss"), ("rect", "gauss"))
    for fov, phi in setups:
        cam = worst(fov, phi)
        per_s = cam * WAYPOINT_HZ + pid_insns * PID_HZ
        rows.append([fov, "1" if phi == "const" else "Gaussians", f"{round(cam):,}",
                     f"{round(pid_insns * PID_HZ):,}", f"{round(per_s):,}",
                     f"{100 * per_s / CLOCK_HZ:.2f} %"])
    print("### Load on a 40 MHz core (run-time discretisation, 9 neighbours)\n")
    print(table(["FOV", "phi", "Algorithm 2 at 1 Hz (insn/s)", "PID at 33 Hz (insn/s)",
                 "total insn/s", "share of 40 MHz"], rows))
    print("\nCPI 1 assumed (one instruction per cycle), host x86-64 instruction counts "
          "standing in for the target's; the share is instructions per second / 40e6.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
