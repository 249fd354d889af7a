"""Benchmarks of the Algorithm 1 step (``make bench``).

Prints Markdown:

1. Instructions per ``cov_step`` on the host (valgrind callgrind,
   ``--toggle-collect=cov_step``) for 4, 8 and 16 neighbours on a ring and 16
   neighbours in a 17-robot swarm, at grid pitches 0.05, 0.02 and 0.01 m, for
   both integration rules; with the cell area and grid squares the step
   covered.  The same steps on Cortex-M3 (QEMU mps2-an385, ``-icount
   shift=0``) when QEMU is available.
2. Where the instructions go for 16 neighbours at 0.02 m (callgrind on the
   host; an instruction trace on Cortex-M3).
3. Instructions per step of each learning law (``cov_config_t.law``) for
   16 neighbours at 0.02 m, host and Cortex-M3, with the share of
   ``cov_learn`` (inclusive) and the Cortex-M3 figure against the target
   (and LMS with the speed data weighting when the core has it); then the
   continuous mode of Sec. 4.8 (``COV_MODE_CONTINUOUS``) on that section's
   set-up, a cell of a 20-robot swarm summed on 7 x 7 and 16 x 16 grids, with
   the Cortex-M3 step as a share of one 0.01 s step at 40 MHz.
4. Code and static RAM of the ARM builds per object (``arm-none-eabi-size``).
5. Worst-case stack depth of ``cov_step`` and ``cov_config_init`` on
   Cortex-M3 from the GCC call-graph files (``-fcallgraph-info=su``) and the
   ``.su`` frame sizes.  Recursion is forbidden: a cycle in the call graph
   makes this program exit non-zero.  Nothing else is asserted.

Run from the repository root: ``.venv/bin/python -m tools.bench``
(``--laws`` prints only the table of the learning laws).
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from tools import bench_camera, bench_herd
from tools.bench_common import BUILD, OUT, REPO, key_values, run
from tools.cflags import warn_core

BENCH_SRC = REPO / "bench" / "bench_coverage.c"
ARM_SRC = REPO / "bench" / "arm"
HOST_BIN = OUT / "bench_coverage"
ARM_ELF = OUT / "arm" / "bench_cm3.elf"
CM3_LIB = BUILD / "cortex-m3" / "libcovctl.a"
ARM7_LIB = BUILD / "arm7tdmi" / "libcovctl.a"
CM3_OBJ = BUILD / "cortex-m3" / "obj"

TARGET_INSNS = 40_000  # the budget for one 16-neighbour 0.02 m step
CLOCK_HZ = 40_000_000  # nominal MCU clock used only for a rough ms figure

# The firmware's warnings (mk/warn-*.flags); the benchmark is integer-only.
WARN = warn_core()
INC = f"-I{REPO / 'firmware' / 'include'}"

NEIGHBOURS = (4, 8, 16)
PITCHES_MM = (50, 20, 10)
RULES = ("strips", "centres")
HOST_REPS = 20  # measured steps per callgrind run (plus one warm-up)
ARM_REPS = 10  # measured steps per QEMU run (after one warm-up)
FOCUS = (16, 20, "strips", "ring")  # the case
# enum cov_law, in its order (the index is the value); LAWS[0] is the default
LAWS = ("lms", "gradient", "least_squares", "instant")
# laws the SwarmBot node's core is built without (mk/node.mk)
NODE_WITHOUT = {"least_squares": "COV_WITH_LEAST_SQUARES=0"}
CALIB_LOOPS = 1_000_000  # bench/arm/main.c's default calibration loop
# bench_coverage.c's layouts; the index is bench/arm/main.c's LAYOUT number
LAYOUTS = ("ring", "swarm", "ch4")
# Sec. 4.8 in continuous mode (layout ch4): robot 7 of ch4-consensus's seed-1
# start with its 7 Delaunay neighbours; the scenario's pitch 0.01 m (the cell
# grid does not use it)
CONT_CASE = (7, 10, "strips", "ch4")
CONT_GRIDS = (7, 16)  # the thesis's 7 x 7 grid and the largest (COV_CELL_GRID_MAX)
CONT_STEP_S = 0.01  # the thesis's fixed step
STEP_CYCLES = round(CLOCK_HZ * CONT_STEP_S)  # 400,000 cycles at 40 MHz
# the phases of a step that sum the cell; the rest of a continuous step is
# its adaptation (F term, consensus, data, the LDL^T solve, the waypoint)
CELL_PHASES = ("cov_cell_geometry", "cov_cell_sums")
# what the SwarmBot node's core is built without (mk/node.mk)
NODE_WITHOUT_CONTINUOUS = "COV_WITH_CONTINUOUS=0"
COVERAGE_H = REPO / "firmware" / "include" / "covctl" / "coverage.h"


# ---------------------------------------------------------------- helpers






def fmt_int(v: float) -> str:
    return f"{round(v):,}"


def target_ratio(insns: float) -> float:
    """Instructions per step as a multiple of TARGET_INSNS."""
    return insns / TARGET_INSNS


def target_verdict(insns: float) -> str:
    return "fits" if insns <= TARGET_INSNS else "does NOT fit"


def step_share(insns: float) -> float:
    """Instructions per step as a percentage of one 0.01 s step at 40 MHz
    (STEP_CYCLES, one cycle per instruction assumed)."""
    return 100 * insns / STEP_CYCLES


def speed_data_weight(header: Path = COVERAGE_H) -> int | None:
    """enum cov_data_weight's COV_DATA_SPEED in the core's header, or None
    when this core has no such weighting."""
    m = re.search(r"\bCOV_DATA_SPEED\s*=\s*(\d+)", header.read_text())
    return int(m.group(1)) if m else None


def host_tail(law: str, data_weight: int | None, cell_grid: int | None) -> list[str]:
    """bench_coverage's arguments after LAYOUT (RADIUS_MM, LAW, DATA_WEIGHT,
    CELL_GRID; ``-`` for a default): none when all are the defaults, so that
    the older command lines stay as they were."""
    tail = [
        "-",
        law,
        "-" if data_weight is None else str(data_weight),
        "-" if cell_grid is None else str(cell_grid),
    ]
    while tail[-1] == "-":
        tail.pop()
    return [] if tail == ["-", LAWS[0]] else tail


def arm_append(
    neighbours: int,
    pitch_mm: int,
    rule: str,
    reps: int,
    layout: str,
    calib: int | None,
    law: str,
    data_weight: int | None,
    cell_grid: int | None,
) -> str:
    """bench/arm/main.c's command line: the five set-up numbers, then
    CALIB_LOOPS, LAW, DATA_WEIGHT and CELL_GRID up to the last one given
    (None: not given; a missing one before a given one is its default)."""
    vals = [neighbours, pitch_mm, RULES.index(rule), reps, LAYOUTS.index(layout)]
    tail = [calib, LAWS.index(law) if law != LAWS[0] else None, data_weight, cell_grid]
    defaults = [CALIB_LOOPS, 0, 0, 0]
    while tail and tail[-1] is None:
        tail.pop()
    vals += [d if v is None else v for v, d in zip(tail, defaults, strict=False)]
    return " ".join(str(v) for v in vals)


_NUMERIC = re.compile(r"^[-+]?[\d,.]+( %)?$")


def table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    """A Markdown table; columns holding only numbers are right-aligned."""
    body = [list(r) for r in rows]
    align = [
        "---:" if body and all(_NUMERIC.match(r[k]) or r[k] == "-" for r in body) else "---"
        for k in range(len(header))
    ]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(align) + "|"]
    lines.extend("| " + " | ".join(r) + " |" for r in body)
    return "\n".join(lines)


# ---------------------------------------------------------------- builds


def ensure_libraries() -> None:
    """The host and ARM core libraries, built by the Makefile's own rules."""
    run(
        [
            "make",
            "--no-print-directory",
            "-s",
            "host",
            str(CM3_LIB.relative_to(REPO)),
            str(ARM7_LIB.relative_to(REPO)),
        ]
    )


def build_host_bench(out: Path = HOST_BIN, src: Path = BENCH_SRC) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    # -z now: no lazy PLT binding (dynamic-linker work) inside the first step
    run(
        [
            "gcc",
            *WARN,
            INC,
            "-O2",
            "-g",
            "-mgeneral-regs-only",
            src,
            BUILD / "host" / "libcovctl.a",
            "-Wl,-z,now",
            "-o",
            out,
        ]
    )


def build_arm_image(main: Path = ARM_SRC / "main.c", elf: Path = ARM_ELF) -> None:
    """Bare-metal Cortex-M3 image for QEMU mps2-an385 linking the M3 core."""
    elf.parent.mkdir(parents=True, exist_ok=True)
    run(
        [
            "arm-none-eabi-gcc",
            *WARN,
            INC,
            "-mcpu=cortex-m3",
            "-mthumb",
            "-mfloat-abi=soft",
            "-O2",
            "-g",
            "-ffunction-sections",
            "-fdata-sections",
            "-nostartfiles",
            "--specs=nano.specs",
            "-T",
            ARM_SRC / "mps2_an385.ld",
            "-Wl,--gc-sections",
            ARM_SRC / "startup.c",
            main,
            CM3_LIB,
            "-lgcc",
            "-lc",
            "-o",
            elf,
        ]
    )


# ---------------------------------------------------------------- host (callgrind)


@dataclass
class HostResult:
    neighbours: int
    pitch_mm: int
    rule: str
    layout: str
    insns_per_step: float
    grid_squares: int
    cell_area: float
    n_voronoi: int
    pitch_used: float
    profile: Path


def callgrind(
    neighbours: int,
    pitch_mm: int,
    rule: str,
    layout: str,
    outdir: Path,
    law: str = LAWS[0],
    data_weight: int | None = None,
    cell_grid: int | None = None,
) -> HostResult:
    prof = (
        outdir / f"callgrind.{neighbours}.{pitch_mm}.{rule}.{layout}.{law}.{data_weight}."
        f"{cell_grid}.out"
    )
    # the defaults are the program's defaults: their command line is unchanged
    law_args = host_tail(law, data_weight, cell_grid)
    proc = run(
        [
            "valgrind",
            "--tool=callgrind",
            "--toggle-collect=cov_step",
            f"--callgrind-out-file={prof}",
            HOST_BIN,
            str(neighbours),
            str(pitch_mm),
            rule,
            str(HOST_REPS),
            layout,
            *law_args,
        ]
    )
    kv = key_values(proc.stdout)
    text = prof.read_text()
    m = re.search(r"^(?:summary|totals):\s*(\d+)", text, re.MULTILINE)
    if m is None:
        raise RuntimeError(f"no instruction total in {prof}")
    calls = int(kv["calls"])  # callgrind collects every cov_step call, warm-up included
    return HostResult(
        neighbours=neighbours,
        pitch_mm=pitch_mm,
        rule=rule,
        layout=layout,
        insns_per_step=int(m.group(1)) / calls,
        grid_squares=int(kv["grid_squares"]),
        cell_area=float(kv["cell_area_m2"]),
        n_voronoi=int(kv["n_voronoi"]),
        pitch_used=float(kv["pitch_used_m"]),
        profile=prof,
    )


_ANNOTATE = re.compile(r"^\s*([\d,]+)\s+\(\s*([\d.]+)%\)\s+(.+?)\s*(?:\[.*\])?\s*$")


def annotate(prof: Path, inclusive: bool) -> list[tuple[str, int, float]]:
    """(function, Ir, percent) rows of callgrind_annotate."""
    proc = run(
        [
            "callgrind_annotate",
            f"--inclusive={'yes' if inclusive else 'no'}",
            "--threshold=100",
            "--auto=no",
            str(prof.resolve()),
        ],
        cwd=prof.resolve().parent,
    )
    rows: list[tuple[str, int, float]] = []
    seen: set[str] = set()
    for line in proc.stdout.splitlines():
        m = _ANNOTATE.match(line)
        if m is None or "PROGRAM TOTALS" in line or "=>" in line:
            continue
        where = m.group(3)
        name = where.rsplit(":", 1)[-1] if ":" in where else where
        # only the core's own functions (the toggle makes callers show 100 %)
        if "firmware/src/" not in where and not name.startswith(("mem", "__mem")):
            continue
        if name in seen:
            continue
        seen.add(name)
        rows.append((name, int(m.group(1).replace(",", "")), float(m.group(2))))
    return rows


_CALLER = re.compile(r"^\s*([\d,]+)\s+\(\s*([\d.]+)%\)\s+<\s+(\S+)\s+\(([\d,]+)x\)")


def callers(prof: Path, function: str) -> list[tuple[str, int, int]]:
    """(caller, Ir, calls) of one function, from callgrind_annotate --tree=caller."""
    # run away from the repository: with the sources resolvable from the
    # working directory, callgrind_annotate 3.19 drops the caller lines
    proc = run(
        [
            "callgrind_annotate",
            "--tree=caller",
            "--threshold=100",
            "--auto=no",
            str(prof.resolve()),
        ],
        cwd=prof.resolve().parent,
    )
    block: list[tuple[str, int, int]] = []
    for line in proc.stdout.splitlines():
        m = _CALLER.match(line)
        if m is not None:
            name = m.group(3).rsplit(":", 1)[-1]
            block.append((name, int(m.group(1).replace(",", "")), int(m.group(4).replace(",", ""))))
            continue
        if "*  " in line and line.split("*  ", 1)[1].split(" ")[0].endswith(f":{function}"):
            return block
        if not line.strip():
            block = []
    return []


# ---------------------------------------------------------------- Cortex-M3 (QEMU)


@dataclass
class ArmResult:
    insns_per_step: float
    insns_per_tick: float
    grid_squares: int
    cell_area: float
    stack_used: int


def qemu_cmd(extra: Sequence[str], append: str, elf: Path = ARM_ELF) -> list[str]:
    return [
        "qemu-system-arm",
        "-M",
        "mps2-an385",
        "-nographic",
        "-monitor",
        "none",
        "-serial",
        "none",
        *extra,
        "-semihosting-config",
        "enable=on,target=native",
        "-kernel",
        str(elf),
        "-append",
        append,
    ]


def qemu_step(
    neighbours: int,
    pitch_mm: int,
    rule: str,
    layout: str,
    law: str = LAWS[0],
    data_weight: int | None = None,
    cell_grid: int | None = None,
) -> ArmResult:
    """Instructions per step with -icount shift=0 (1 ns of virtual time per
    instruction), read from SysTick and calibrated on a loop of known length."""
    append = arm_append(
        neighbours, pitch_mm, rule, ARM_REPS, layout, None, law, data_weight, cell_grid
    )
    proc = run(qemu_cmd(["-icount", "shift=0"], append), timeout=300)
    kv = key_values(proc.stdout + "\n" + proc.stderr)
    per_tick = int(kv["calib_insns"]) / int(kv["calib_ticks"])
    return ArmResult(
        insns_per_step=int(kv["step_ticks"]) * per_tick / int(kv["measured"]),
        insns_per_tick=per_tick,
        grid_squares=int(kv["grid_squares"]),
        cell_area=int(kv["cell_area2_q32"]) / 2**33,
        stack_used=int(kv["stack_used_by_steps"]),
    )


DIV_HELPERS = ("__aeabi_ldivmod", "__aeabi_uldivmod")


def qemu_profile(
    neighbours: int,
    pitch_mm: int,
    rule: str,
    layout: str,
    law: str = LAWS[0],
    data_weight: int | None = None,
    cell_grid: int | None = None,
    inclusive: Sequence[str] = ("cov_learn",),
    back_in: Sequence[str] = ("cov_step",),
) -> tuple[Counter[str], Counter[str], int]:
    """Instructions per function over one measured step, from an exec trace
    with one guest instruction per translation block; the calls of the
    64-bit division helpers by calling function; and the inclusive count of
    the functions ``inclusive`` (by default ``cov_learn``: from an entry into
    one of them until the trace is back in one of ``back_in``, which they
    never call)."""
    append = arm_append(neighbours, pitch_mm, rule, 1, layout, 0, law, data_weight, cell_grid)
    with tempfile.TemporaryDirectory(dir=OUT) as tmp:
        log = Path(tmp) / "exec.log"
        trace = ["-d", "exec,nochain", "-D", str(log)]
        try:
            run(qemu_cmd(["-accel", "tcg,one-insn-per-tb=on", *trace], append), timeout=300)
        except RuntimeError:
            run(qemu_cmd(["-singlestep", *trace], append), timeout=300)
        counts: Counter[str] = Counter()
        div_callers: Counter[str] = Counter()
        inside = False
        in_learn = False
        learn = 0
        prev = ""
        with log.open() as fh:
            for line in fh:
                if not line.startswith("Trace"):
                    continue
                name = line.rsplit(None, 1)[-1]
                if name == "bench_mark_begin":
                    inside = True
                    continue
                if name == "bench_mark_end":
                    break
                if inside:
                    counts[name] += 1
                    if name in inclusive:
                        in_learn = True
                    elif name in back_in:
                        in_learn = False
                    learn += in_learn
                    if (
                        name in DIV_HELPERS
                        and prev != name
                        and prev not in DIV_HELPERS
                        and prev != "__udivmoddi4"
                    ):
                        div_callers[prev] += 1
                prev = name
    return counts, div_callers, learn


# ---------------------------------------------------------------- learning laws


@dataclass
class LawResult:
    law: str
    host: HostResult
    host_learn: float | None  # inclusive cov_learn instructions per step (callgrind)
    arm: ArmResult | None
    arm_learn: int | None  # inclusive cov_learn instructions of one traced step
    arm_traced: int | None  # all instructions of that traced step
    data_weight: int | None = None  # enum cov_data_weight when not the default

    @property
    def label(self) -> str:
        if self.data_weight is not None:
            return f"{self.law}, data weight speed ({self.data_weight})"
        return f"{self.law} (default)" if self.law == LAWS[0] else self.law


@dataclass
class ContResult:
    """The continuous step on CONT_CASE with one cell grid."""

    cell_grid: int
    host: HostResult
    host_adapt: float | None  # cov_step minus CELL_PHASES, inclusive, per step (callgrind)
    arm: ArmResult | None
    arm_adapt: int | None  # the same in one traced step
    arm_traced: int | None  # all instructions of that traced step


def measure_laws(
    outdir: Path,
    have_qemu: bool,
    host_default: HostResult | None = None,
    arm_default: ArmResult | None = None,
) -> tuple[list[LawResult], str]:
    """Every law at FOCUS, host and (when have_qemu) Cortex-M3; the default
    law's step counts are taken from host_default / arm_default when given
    (the main table's runs).  Returns the results and a QEMU error, if any."""
    results: list[LawResult] = []
    arm_error = ""
    calls = HOST_REPS + 1
    speed = speed_data_weight()
    cases: list[tuple[str, int | None]] = [(law, None) for law in LAWS]
    if speed is not None:
        cases.append((LAWS[0], speed))
    for law, weight in cases:
        default = law == LAWS[0] and weight is None
        h = host_default if default and host_default is not None else None
        h = h or callgrind(*FOCUS, outdir, law=law, data_weight=weight)
        inc = {n: ir for n, ir, _ in annotate(h.profile, inclusive=True)}
        host_learn = inc["cov_learn"] / calls if "cov_learn" in inc else None
        a: ArmResult | None = None
        arm_learn: int | None = None
        arm_traced: int | None = None
        if have_qemu:
            try:
                a = arm_default if default and arm_default is not None else None
                a = a or qemu_step(*FOCUS, law=law, data_weight=weight)
                prof, _, arm_learn = qemu_profile(*FOCUS, law=law, data_weight=weight)
                arm_traced = sum(prof.values())
            except (RuntimeError, KeyError, ValueError, OSError, subprocess.TimeoutExpired) as exc:
                arm_error = f"QEMU run failed: {exc}"
                have_qemu = False
        results.append(LawResult(law, h, host_learn, a, arm_learn, arm_traced, weight))
    return results, arm_error


def measure_continuous(outdir: Path, have_qemu: bool) -> tuple[list[ContResult], str]:
    """The continuous step at CONT_CASE for each of CONT_GRIDS, host and
    (when have_qemu) Cortex-M3.  Returns the results and a QEMU error, if any."""
    results: list[ContResult] = []
    arm_error = ""
    calls = HOST_REPS + 1
    for grid in CONT_GRIDS:
        h = callgrind(*CONT_CASE, outdir, cell_grid=grid)
        inc = {n: ir for n, ir, _ in annotate(h.profile, inclusive=True)}
        host_adapt = (
            (inc["cov_step"] - sum(inc[n] for n in CELL_PHASES)) / calls
            if all(n in inc for n in ("cov_step", *CELL_PHASES))
            else None
        )
        a: ArmResult | None = None
        arm_adapt: int | None = None
        arm_traced: int | None = None
        if have_qemu:
            try:
                a = qemu_step(*CONT_CASE, cell_grid=grid)
                prof, _, cells = qemu_profile(
                    *CONT_CASE,
                    cell_grid=grid,
                    inclusive=CELL_PHASES,
                    back_in=("cov_step_continuous", "cov_step"),
                )
                arm_traced = sum(prof.values())
                arm_adapt = arm_traced - cells
            except (RuntimeError, KeyError, ValueError, OSError, subprocess.TimeoutExpired) as exc:
                arm_error = f"QEMU run failed: {exc}"
                have_qemu = False
        results.append(ContResult(grid, h, host_adapt, a, arm_adapt, arm_traced))
    return results, arm_error


def continuous_builds() -> dict[str, bool]:
    """Whether the benchmarks' core libraries have the continuous step
    (``cov_step_continuous`` defined), by library path."""
    out: dict[str, bool] = {}
    for lib, nm in ((BUILD / "host" / "libcovctl.a", "nm"), (CM3_LIB, "arm-none-eabi-nm")):
        try:
            syms = run([nm, "--defined-only", str(lib)]).stdout
        except (RuntimeError, OSError):
            continue
        defined = re.search(r" T cov_step_continuous$", syms, re.MULTILINE) is not None
        out[str(lib.relative_to(REPO))] = defined
    return out


def _share(part: float | None, whole: float | None) -> tuple[str, str]:
    if part is None or not whole:
        return "-", "-"
    return fmt_int(part), f"{100 * part / whole:.1f} %"


def law_report(
    results: Sequence[LawResult],
    arm_error: str,
    cont: Sequence[ContResult] = (),
    cont_error: str = "",
    builds: dict[str, bool] | None = None,
    speed: int | None = None,
) -> str:
    """The learning-law section: a table and what it means for the target,
    then the continuous mode's table (when ``cont`` has results).  ``speed``:
    COV_DATA_SPEED of the core, None when it has none (said in the text);
    ``builds``: continuous_builds()."""
    share = _share
    rows = []
    for r in results:
        row = [r.label]
        row += [fmt_int(r.host.insns_per_step), *share(r.host_learn, r.host.insns_per_step)]
        if r.arm is not None:
            a = r.arm.insns_per_step
            row += [
                fmt_int(a),
                *share(r.arm_learn, r.arm_traced),
                f"{target_ratio(a):.1f}",
                target_verdict(a),
            ]
        else:
            row += ["-"] * 5
        row.append(f"no ({NODE_WITHOUT[r.law]})" if r.law in NODE_WITHOUT else "yes")
        rows.append(row)
    header = [
        "law",
        "instructions per step (host)",
        "`cov_learn` (host)",
        "share (host)",
        "instructions per step (Cortex-M3)",
        "`cov_learn` (Cortex-M3)",
        "share (Cortex-M3)",
        "x target",
        f"{TARGET_INSNS:,} target",
        "in the SwarmBot node",
    ]
    lines = [
        f"## Instructions per step by learning law: {FOCUS[0]} neighbours, "
        f"{FOCUS[1] / 1000:.2f} m, {FOCUS[2]}, {FOCUS[3]}\n",
        "The main table's set-up with `cov_config_t.law` set (default data weighting).  "
        "`cov_learn`: its inclusive instructions per step (callgrind on the host; on "
        "Cortex-M3 an exec trace of one step, from its entry until back in `cov_step`); "
        "share: of the whole step.  x target and the verdict: the Cortex-M3 step against "
        f"the {TARGET_INSNS:,}-instruction budget of one {FOCUS[0]}-neighbour "
        f"{FOCUS[1] / 1000:.2f} m step (the summary's).\n",
        table(header, rows),
        "",
    ]
    base = results[0].arm if results else None
    if base is not None:
        deltas = [
            f"{r.label} {100 * (r.arm.insns_per_step / base.insns_per_step - 1):+.1f} %"
            for r in results[1:]
            if r.arm is not None
        ]
        fits = [
            r.label for r in results if r.arm is not None and r.arm.insns_per_step <= TARGET_INSNS
        ]
        lines.append(
            f"Cortex-M3 step against {results[0].law}: {', '.join(deltas)}.  "
            + (
                f"Within the {TARGET_INSNS:,}-instruction target: {', '.join(fits)}."
                if fits
                else f"No law brings the step within the {TARGET_INSNS:,}-instruction target."
            )
            + "\n"
        )
    if speed is None:
        lines.append(
            "No row for LMS with the speed data weighting (`data_weight` = 3): this core's "
            "`covctl/coverage.h` has no `COV_DATA_SPEED`.\n"
        )
    if arm_error:
        lines.append(f"Cortex-M3 figures missing: {arm_error}\n")
    if cont:
        lines.append(continuous_report(cont, cont_error, builds or {}))
    return "\n".join(lines)


def continuous_report(
    results: Sequence[ContResult], arm_error: str, builds: dict[str, bool]
) -> str:
    """The continuous mode's table (CONT_CASE, one row per cell grid) and its
    Cortex-M3 cost against one 0.01 s step at 40 MHz."""
    rows = []
    for r in results:
        row = [
            f"continuous, {r.cell_grid} x {r.cell_grid} cell grid"
            + (" (Sec. 4.8)" if r.cell_grid == 7 else " (largest)" if r.cell_grid == 16 else ""),
            fmt_int(r.host.insns_per_step),
            *_share(r.host_adapt, r.host.insns_per_step),
        ]
        if r.arm is not None:
            a = r.arm.insns_per_step
            row += [fmt_int(a), *_share(r.arm_adapt, r.arm_traced), f"{step_share(a):.1f} %"]
        else:
            row += ["-"] * 4
        row += [str(r.host.grid_squares), str(r.host.n_voronoi), f"no ({NODE_WITHOUT_CONTINUOUS})"]
        rows.append(row)
    header = [
        "mode",
        "instructions per step (host)",
        "adaptation (host)",
        "share (host)",
        "instructions per step (Cortex-M3)",
        "adaptation (Cortex-M3)",
        "share (Cortex-M3)",
        f"of one {CONT_STEP_S} s step at {CLOCK_HZ // 1_000_000} MHz",
        "cell points",
        "Voronoi nbrs",
        "in the SwarmBot node",
    ]
    area = results[0].host.cell_area if results else 0.0
    n_vor = results[0].host.n_voronoi if results else 0
    have = [f"`{lib}`" for lib, yes in builds.items() if yes]
    lacking = [f"`{lib}`" for lib, yes in builds.items() if not yes]
    lines = [
        f"### The continuous mode (Sec. 4.8, `COV_MODE_CONTINUOUS`): {CONT_CASE[0]} neighbours, "
        f"cell grids {' and '.join(f'{g} x {g}' for g in CONT_GRIDS)}\n",
        "Not the set-up above but the thesis's Sec. 4.8 one "
        "(hil/scenarios/ch4-consensus.toml): the unit square, 3 x 3 Gaussians (sigma 0.18 m), "
        "k_gain 3, gamma 100, zeta 50 with edge-length weights, a_min 0.1, dt 0.01 s, "
        "forget_shift 12.  The robot is robot 7 of that scenario's seed-1 start of 20 robots, "
        f"(0.311, 0.455) m, the nearest the middle, with its {CONT_CASE[0]} Delaunay neighbours "
        f"({n_vor} of them bound its cell, of {area:.3f} m^2; the mean is 0.05), each "
        "sending its a-hat; the cell is summed at the n x n midpoints of its bounding box "
        "(cell points: those inside).  Adaptation: the step less its two cell phases "
        "(`cov_cell_geometry`, `cov_cell_sums`, inclusive), i.e. the F term, the consensus "
        "and data terms, the 9 x 9 LDL^T solve, the projection and the waypoint (the mode "
        "does not call `cov_learn`); share: of the whole step (on Cortex-M3 an exec trace "
        "of one step).\n",
        table(header, rows),
        "",
    ]
    arm = [r for r in results if r.arm is not None]
    if arm:
        parts = [
            f"{r.cell_grid} x {r.cell_grid}: {fmt_int(r.arm.insns_per_step)} instructions, "
            f"{step_share(r.arm.insns_per_step):.1f} % "
            f"({'fits' if r.arm.insns_per_step <= STEP_CYCLES else 'does NOT fit'})"
            for r in arm
            if r.arm is not None
        ]
        lines.append(
            f"Cortex-M3 step against one {CONT_STEP_S} s step at {CLOCK_HZ // 1_000_000} MHz "
            f"({STEP_CYCLES:,} cycles if one instruction took one cycle; not a timing claim: "
            f"flash wait states and multi-cycle 64-bit operations make the real figure "
            f"larger): {'; '.join(parts)}."
            + (
                f"  From {arm[0].cell_grid} x {arm[0].cell_grid} to {arm[-1].cell_grid} x "
                f"{arm[-1].cell_grid} ({arm[0].host.grid_squares} to "
                f"{arm[-1].host.grid_squares} cell points) the step grows "
                f"{arm[-1].arm.insns_per_step / arm[0].arm.insns_per_step:.2f} x."
                if len(arm) > 1 and arm[0].arm is not None and arm[-1].arm is not None
                else ""
            )
            + "\n"
        )
    lines.append(
        "Built with the continuous mode (`COV_WITH_CONTINUOUS` 1, the default): "
        + (", ".join(have) if have else "none of the benchmark libraries")
        + (f"; without it: {', '.join(lacking)}" if lacking else "")
        + f".  The SwarmBot node's core (mk/node.mk) is built with {NODE_WITHOUT_CONTINUOUS} "
        "and refuses the mode (`COV_ERR_MODE`).\n"
    )
    if arm_error:
        lines.append(f"Cortex-M3 figures missing: {arm_error}\n")
    return "\n".join(lines)


# ---------------------------------------------------------------- ARM sizes


@dataclass
class Size:
    text: int
    data: int
    bss: int


def arm_sizes(lib: Path) -> dict[str, Size]:
    proc = run(["arm-none-eabi-size", "-t", str(lib)])
    out: dict[str, Size] = {}
    for line in proc.stdout.splitlines()[1:]:
        parts = line.split()
        if len(parts) < 6 or not parts[0].isdigit():
            continue
        name = "total" if parts[5] == "(TOTALS)" else parts[5]
        out[name] = Size(int(parts[0]), int(parts[1]), int(parts[2]))
    return out


def size_cells(sz: Size | None) -> list[str]:
    return ["-", "-", "-"] if sz is None else [str(sz.text), str(sz.data), str(sz.bss)]


# ---------------------------------------------------------------- stack depth


@dataclass
class Node:
    name: str
    frame: int | None = None  # bytes, None when unknown
    qualifier: str = ""  # static / dynamic / dynamic,bounded / external ...
    source: str = ""
    calls: set[str] = field(default_factory=set)


_CI_NODE = re.compile(r'^node:\s*\{\s*title:\s*"([^"]+)"\s*label:\s*"([^"]*)"')
_CI_EDGE = re.compile(r'^edge:\s*\{\s*sourcename:\s*"([^"]+)"\s*targetname:\s*"([^"]+)"')
_SIZE = re.compile(r"(\d+) bytes \(([^)]*)\)")


def load_call_graph(objdir: Path) -> dict[str, Node]:
    """Nodes and edges of every .ci file, frame sizes from the .su file of
    the same object (a static inline function of a header has one source
    location but a copy, and a frame, per object)."""
    nodes: dict[str, Node] = {}
    for path in sorted(objdir.glob("*.ci")):
        su: dict[str, tuple[int, str]] = {}
        su_path = path.with_suffix(".su")
        for line in su_path.read_text().splitlines() if su_path.exists() else []:
            loc_name, size, qual = line.split("\t")
            su[loc_name] = (int(size), qual)  # file:line:col:name (a clone shares the location)
        for line in path.read_text().splitlines():
            m = _CI_NODE.match(line)
            if m is not None:
                title, label = m.group(1), m.group(2)
                parts = label.split("\\n")
                shown = title if parts[0].startswith("__builtin_") else parts[0]
                node = nodes.setdefault(title, Node(name=shown))
                sm = _SIZE.search(label)
                if sm is not None:
                    loc = parts[1] if len(parts) > 1 else ""
                    node.name = shown
                    node.source = loc
                    frame, qual = int(sm.group(1)), sm.group(2)
                    key = f"{loc}:{parts[0]}"
                    if key in su:
                        if su[key][0] != frame:
                            raise RuntimeError(f"{title}: .ci says {frame}, .su {su[key][0]}")
                        frame, qual = su[key]
                    node.frame, node.qualifier = frame, qual
                continue
            m = _CI_EDGE.match(line)
            if m is not None:
                nodes.setdefault(m.group(1), Node(name=m.group(1)))
                nodes.setdefault(m.group(2), Node(name=m.group(2)))
                nodes[m.group(1)].calls.add(m.group(2))
    return nodes


_OBJ_FUNC = re.compile(r"^[0-9a-f]+ <([^>]+)>:$")
_REGLIST = re.compile(r"\{([^}]*)\}")


def _reg_count(reglist: str) -> int:
    n = 0
    for item in reglist.split(","):
        item = item.strip()
        if "-" in item:
            lo, hi = item.split("-")
            n += int(hi.strip()[1:]) - int(lo.strip()[1:]) + 1
        elif item:
            n += 1
    return n


def disassembly_frames(elf: Path) -> dict[str, tuple[int, set[str]]]:
    """Stack bytes (sum of every push / sp decrement, an upper bound on one
    activation) and direct callees of every function in a linked image: for
    library routines that have no .su / .ci of their own."""
    proc = run(["arm-none-eabi-objdump", "-d", "--no-show-raw-insn", str(elf)])
    out: dict[str, tuple[int, set[str]]] = {}
    current: str | None = None
    for line in proc.stdout.splitlines():
        m = _OBJ_FUNC.match(line.strip())
        if m is not None:
            current = m.group(1)
            out[current] = (0, set())
            continue
        if current is None or "\t" not in line:
            continue
        insn = line.split("\t", 1)[1].strip()
        op, _, args = insn.partition("\t")
        op = op.strip()
        args = args.strip()
        frame, calls = out[current]
        if op in ("push", "push.w") or (op.startswith("stmdb") and args.startswith("sp!")):
            rl = _REGLIST.search(args)
            if rl is not None:
                frame += 4 * _reg_count(rl.group(1))
        elif op.startswith("sub") and re.match(r"sp,\s*(sp,\s*)?#", args):
            frame += int(args.rsplit("#", 1)[1].split()[0], 0)
        elif op.startswith("str") and "[sp, #-" in args and args.endswith("!"):
            frame += int(args.split("[sp, #-", 1)[1].split("]")[0], 0)
        elif op in ("bl", "blx") and "<" in args:
            calls.add(args.split("<", 1)[1].split(">")[0].split("+")[0])
        out[current] = (frame, calls)
    return out


def fill_library_frames(nodes: dict[str, Node], elf: Path | None) -> None:
    """Frames of callees outside the core (libgcc, libc) from the linked image."""
    if elf is None or not elf.exists():
        for node in nodes.values():
            if node.frame is None:
                node.qualifier = "external, unknown"
        return
    pending = [t for t, n in nodes.items() if n.frame is None]
    frames = disassembly_frames(elf)
    seen: set[str] = set()
    while pending:
        title = pending.pop()
        if title in seen:
            continue
        seen.add(title)
        node = nodes.setdefault(title, Node(name=title))
        if title in frames:
            node.frame, callees = frames[title]
            node.qualifier = "library, from disassembly"
            node.calls |= callees
            pending.extend(callees)
        else:
            node.qualifier = "external, unknown"


def find_cycles(nodes: dict[str, Node]) -> list[list[str]]:
    """Strongly connected components with a cycle (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    cycles: list[list[str]] = []
    counter = 0
    for root in nodes:
        if root in index:
            continue
        work: list[tuple[str, list[str]]] = [(root, sorted(nodes[root].calls))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, todo = work[-1]
            if todo:
                w = todo.pop()
                if w not in nodes:
                    continue
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, sorted(nodes[w].calls)))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp: list[str] = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1 or v in nodes[v].calls:
                    cycles.append(sorted(comp))
    return cycles


def deepest_path(nodes: dict[str, Node], root: str) -> tuple[int, list[str], list[str]]:
    """(bytes, path, unknown-or-dynamic functions reached) of the deepest call
    chain from root; the graph must be acyclic."""
    memo: dict[str, tuple[int, list[str]]] = {}
    flagged: set[str] = set()

    def visit(title: str) -> tuple[int, list[str]]:
        if title in memo:
            return memo[title]
        node = nodes[title]
        if node.frame is None or "dynamic" in node.qualifier or title == "__indirect_call":
            flagged.add(title)
        best: tuple[int, list[str]] = (0, [])
        for callee in sorted(node.calls):
            if callee in nodes:
                best = max(best, visit(callee), key=lambda t: (t[0], len(t[1])))
        res = ((node.frame or 0) + best[0], [title, *best[1]])
        memo[title] = res
        return res

    depth, path = visit(root)
    return depth, path, sorted(flagged)


def stack_report(elf: Path | None) -> tuple[str, bool]:
    nodes = load_call_graph(CM3_OBJ)
    if not nodes:
        return f"No .ci files in {CM3_OBJ}: cannot analyse the stack.", False
    fill_library_frames(nodes, elf)
    lines: list[str] = []
    cycles = find_cycles(nodes)
    ok = not cycles
    if cycles:
        lines.append("**RECURSION: the call graph has cycles** (forbidden):")
        lines.extend(f"- {' -> '.join(c)}" for c in cycles)
        return "\n".join(lines), ok
    rows = []
    notes: list[str] = []
    for root in ("cov_step", "cov_config_init"):
        if root not in nodes:
            rows.append((root, "not found", ""))
            continue
        depth, path, flagged = deepest_path(nodes, root)
        chain = " -> ".join(
            f"{nodes[t].name} ({nodes[t].frame if nodes[t].frame is not None else '?'})"
            for t in path
        )
        rows.append((f"`{root}`", str(depth), chain))
        for t in flagged:
            notes.append(f"- `{root}` reaches `{nodes[t].name}`: {nodes[t].qualifier or 'unknown'}")
    lines.append(table(["entry", "worst-case stack (bytes)", "deepest chain (frame bytes)"], rows))
    lib = sorted(n.name for n in nodes.values() if n.qualifier == "library, from disassembly")
    dyn = sorted(n.name for n in nodes.values() if "dynamic" in n.qualifier)
    lines.append("")
    lines.append(
        "No recursion (the call graph is acyclic).  "
        + (
            "No function with a dynamic stack frame. "
            if not dyn
            else f"Dynamic frames: {', '.join(dyn)}. "
        )
        + "Core frames are GCC's `.su` sizes (all `static`, checked against the `.ci` labels); "
        + (
            f"library routines ({', '.join(lib)}) are sized from the linked image's "
            "disassembly (sum of pushes and sp decrements)."
            if lib
            else ""
        )
    )
    if notes:
        lines.append("")
        lines.extend(sorted(set(notes)))
    return "\n".join(lines), ok


# ---------------------------------------------------------------- report


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--no-qemu", action="store_true", help="skip the Cortex-M3 QEMU runs")
    ap.add_argument(
        "--laws", action="store_true", help="only the table of the learning laws (16 at 0.02 m)"
    )
    args = ap.parse_args(argv)

    ensure_libraries()
    build_host_bench()
    have_qemu = not args.no_qemu and shutil.which("qemu-system-arm") is not None
    arm_error = ""
    elf: Path | None = None
    try:
        build_arm_image()
        elf = ARM_ELF
    except RuntimeError as exc:
        arm_error = f"Cortex-M3 image did not build: {exc}"
        have_qemu = False

    if args.laws:
        with tempfile.TemporaryDirectory(dir=OUT) as tmp:
            results, err = measure_laws(Path(tmp), have_qemu)
            cont, cont_err = measure_continuous(Path(tmp), have_qemu and not err)
        print(
            law_report(
                results,
                arm_error or err,
                cont,
                cont_err,
                continuous_builds(),
                speed_data_weight(),
            )
        )
        return 0

    print("# cov_step benchmark\n")
    print(
        "Thesis Sec. 5.3.1 configuration: 2.44 m square, 3 x 3 Gaussians (sigma 0.37 m), "
        "gamma 0.05, zeta 0.1, a_min 1, binary weighting, forget_shift 12.  One robot at "
        "(1.233, 1.213) m; `ring`: N neighbours on a ring of radius ~0.62 m (+-4 % radius, "
        "+-1/16 spacing jitter; a cell of ~0.3-0.4 m^2, the share of one robot of 16); "
        "`swarm`: the other 16 robots of a 17-robot swarm spread uniformly over the square.  "
        "Every neighbour sends its a-hat.\n"
    )
    print(
        f"Host: x86-64 instructions inside `cov_step` (callgrind `--toggle-collect=cov_step`, "
        f"gcc -O2 -mgeneral-regs-only), mean over 1 + {HOST_REPS} calls (instruction counts "
        f"have no warm-up effect).  Cortex-M3: Thumb-2 instructions per step of the `-Os` "
        f"core in QEMU mps2-an385 with `-icount shift=0`, mean over {ARM_REPS} steps after "
        f"one warm-up.  Grid squares: squares with non-zero weight (strips) or centres in "
        f"the cell (centres).\n"
    )
    cases = [(n, p, r, "ring") for n in NEIGHBOURS for p in PITCHES_MM for r in RULES]
    cases += [(16, p, r, "swarm") for p in PITCHES_MM for r in RULES]
    host: dict[tuple[int, int, str, str], HostResult] = {}
    arm: dict[tuple[int, int, str, str], ArmResult] = {}
    with tempfile.TemporaryDirectory(dir=OUT) as tmp:
        outdir = Path(tmp)
        for case in cases:
            host[case] = callgrind(*case, outdir)
            if have_qemu:
                try:
                    arm[case] = qemu_step(*case)
                except (RuntimeError, KeyError, ValueError, subprocess.TimeoutExpired) as exc:
                    arm_error = f"QEMU run failed: {exc}"
                    have_qemu = False
        header = ["neighbours", "pitch (m)", "rule", "instructions per step (host)"]
        if arm:
            header.append("instructions per step (Cortex-M3)")
        header += ["grid squares", "cell area (m^2)", "Voronoi nbrs"]
        rows = []
        for case in cases:
            h = host[case]
            row = [
                f"{h.neighbours} ({h.layout})",
                f"{h.pitch_mm / 1000:.2f}",
                h.rule,
                fmt_int(h.insns_per_step),
            ]
            if arm:
                a = arm.get(case)
                row.append(fmt_int(a.insns_per_step) if a else "-")
            row += [str(h.grid_squares), f"{h.cell_area:.3f}", str(h.n_voronoi)]
            rows.append(row)
        print("## Instructions per step\n")
        print(table(header, rows))
        print()
        if arm:
            a0 = next(iter(arm.values()))
            print(
                f"QEMU check: a calibration loop of known length gave {a0.insns_per_tick:.4f} "
                f"instructions per SysTick tick (40 expected: 1 ns per instruction, 25 MHz "
                f"SysTick); resolution +-{a0.insns_per_tick / ARM_REPS:.0f} instructions "
                f"per step.\n"
            )
        if arm_error:
            print(f"Cortex-M3 figures missing: {arm_error}\n")

        # where the time goes
        focus = host[FOCUS]
        calls = HOST_REPS + 1
        print(f"## Where the instructions go: {FOCUS[0]} neighbours, 0.02 m, strips\n")
        excl = annotate(focus.profile, inclusive=False)
        incl = annotate(focus.profile, inclusive=True)
        print("Host (callgrind), self cost per step:\n")
        print(
            table(
                ["function", "instructions per step", "share"],
                [(f"`{n}`", fmt_int(ir / calls), f"{pc:.1f} %") for n, ir, pc in excl[:12]],
            )
        )
        print()
        phases = (
            "cov_step",
            "cov_cell_geometry",
            "cov_learn",
            "cov_cell_sums",
            "row_spans",
            "basis_line",
            "basis_shape_d2",
            "geo_clip",
            "geo_row_span",
            "basis_shape",
            "fx_exp_neg_q32",
            "fx_mul64_shift",
        )
        prow = [(f"`{n}`", fmt_int(ir / calls), f"{pc:.1f} %") for n, ir, pc in incl if n in phases]
        inc = {n: ir for n, ir, _ in incl}
        learn = (inc.get("cov_step", 0) - inc.get("cov_cell_sums", 0)
                 - inc.get("cov_cell_geometry", 0))
        if inc.get("cov_step"):
            prow.insert(
                1,
                (
                    "learning + step overhead (`cov_step` minus the two cell phases)",
                    fmt_int(learn / calls),
                    f"{100 * learn / inc['cov_step']:.1f} %",
                ),
            )
        print(
            "Host (callgrind), inclusive cost per step (static functions missing here are "
            "inlined into their callers):\n"
        )
        print(table(["function", "instructions per step", "share"], prow))
        print()
        crow = []
        for fn in ("fx_mul64_shift", "fx_exp_neg_q32", "fx_div64"):
            for caller, ir, ncalls in callers(focus.profile, fn):
                crow.append(
                    (f"`{fn}`", f"`{caller}`", fmt_int(ncalls / calls), fmt_int(ir / calls))
                )
        if crow:
            print("Host (callgrind), calls per step of the arithmetic helpers by caller:\n")
            print(table(["helper", "caller", "calls per step", "instructions per step"], crow))
            print()
        if have_qemu:
            try:
                prof, divs, _ = qemu_profile(*FOCUS)
                total = sum(prof.values())
                print(
                    f"Cortex-M3 (QEMU exec trace of one step, {total:,} instructions), self cost:\n"
                )
                print(
                    table(
                        ["function", "instructions per step", "share"],
                        [
                            (f"`{n}`", fmt_int(c), f"{100 * c / total:.1f} %")
                            for n, c in prof.most_common(14)
                        ],
                    )
                )
                print()
                div_insns = sum(prof[n] for n in (*DIV_HELPERS, "__udivmoddi4"))
                print(
                    f"Cortex-M3 64-bit divisions (libgcc `__aeabi_[u]ldivmod`, "
                    f"{div_insns:,} instructions, {100 * div_insns / total:.1f} % of the "
                    f"step), calls per step by caller (after inlining):\n"
                )
                print(
                    table(
                        ["caller", "calls per step"],
                        [(f"`{n}`", str(c)) for n, c in divs.most_common()],
                    )
                )
                print()
            except (RuntimeError, OSError, subprocess.TimeoutExpired) as exc:
                print(f"Cortex-M3 profile failed: {exc}\n")

        law_results, law_error = measure_laws(outdir, bool(arm), host[FOCUS], arm.get(FOCUS))
        cont, cont_error = measure_continuous(outdir, bool(arm) and not law_error)
        print(
            law_report(
                law_results,
                law_error,
                cont,
                cont_error,
                continuous_builds(),
                speed_data_weight(),
            )
        )

    # sizes
    print("## ARM code and static RAM (bytes)\n")
    cm3 = arm_sizes(CM3_LIB)
    arm7 = arm_sizes(ARM7_LIB)
    names = [n for n in cm3 if n != "total"] + ["total"]
    srows = []
    for n in names:
        srows.append(
            [f"**{n}**" if n == "total" else n, *size_cells(cm3.get(n)), *size_cells(arm7.get(n))]
        )
    print(
        table(
            ["object", "M3 text", "M3 data", "M3 bss", "ARM7 text", "ARM7 data", "ARM7 bss"], srows
        )
    )
    print()
    print(
        "Cortex-M3: -mcpu=cortex-m3 -mthumb; ARM7TDMI: -mcpu=arm7tdmi -mthumb; both -Os.  "
        "The core has no static RAM of its own: the caller owns config, state, work and "
        "output (sizes below).\n"
    )
    if elf is not None:
        nm = run(["arm-none-eabi-nm", "-S", "--size-sort", str(elf)]).stdout
        sizes = {
            ln.split()[-1]: int(ln.split()[1], 16) for ln in nm.splitlines() if len(ln.split()) == 4
        }
        if "bench" in sizes:
            print(
                f"Caller-owned RAM in the benchmark image (`bench_t`: config, state, work, "
                f"output, 32 neighbours): {sizes['bench']:,} bytes.\n"
            )

    # stack
    print("## Worst-case stack depth on Cortex-M3\n")
    stack_text, ok = stack_report(elf)
    print(stack_text)
    print()
    if arm:
        print(
            f"Measured in QEMU (stack painting around the measured steps, including the "
            f"benchmark's call): {arm[FOCUS].stack_used} bytes for "
            f"{FOCUS[0]} neighbours at 0.02 m.\n"
        )

    # summary
    print("## Summary\n")
    h = host[FOCUS]
    verdict_host = target_verdict(h.insns_per_step)
    print(
        f"- 16 neighbours, 0.02 m, strips: {fmt_int(h.insns_per_step)} x86-64 instructions "
        f"per step on the host ({target_ratio(h.insns_per_step):.1f} x the 40,000 target; "
        f"{verdict_host}); cell {h.cell_area:.3f} m^2, {h.grid_squares} grid squares."
    )
    if FOCUS in arm:
        a = arm[FOCUS]
        verdict = target_verdict(a.insns_per_step)
        print(
            f"- Cortex-M3 (QEMU): {fmt_int(a.insns_per_step)} instructions per step "
            f"({target_ratio(a.insns_per_step):.1f} x the target; {verdict}); roughly "
            f"{a.insns_per_step / CLOCK_HZ * 1000:.1f} ms at 40 MHz if one instruction took "
            f"one cycle (not a timing claim: flash wait states and multi-cycle 64-bit "
            f"operations make the real figure larger)."
        )
        others = [
            f"{r.label} {fmt_int(r.arm.insns_per_step)} "
            f"({target_ratio(r.arm.insns_per_step):.1f} x; {target_verdict(r.arm.insns_per_step)})"
            for r in law_results[1:]
            if r.arm is not None
        ]
        if others:
            print(f"- The other learning laws on Cortex-M3: {', '.join(others)}.")
        cont_arm = [
            f"{r.cell_grid} x {r.cell_grid} grid {fmt_int(r.arm.insns_per_step)} "
            f"({step_share(r.arm.insns_per_step):.0f} % of a 0.01 s step at 40 MHz)"
            for r in cont
            if r.arm is not None
        ]
        if cont_arm:
            print(f"- The continuous mode (Sec. 4.8) on Cortex-M3: {', '.join(cont_arm)}.")
    else:
        print("- Cortex-M3: not measured (see above).")
    cen = host.get((16, 20, "centres", "ring"))
    if cen is not None:
        print(
            f"- The centres rule costs {fmt_int(cen.insns_per_step)} host instructions for "
            f"the same step."
        )
    top = ", ".join(f"`{n}` {pc:.0f} %" for n, _, pc in excl[:4])
    print(f"- Host self cost is dominated by {top}.")
    print(f"- Recursion check: {'passed (acyclic call graph)' if ok else 'FAILED'}.")
    if not ok:
        print(
            "\nbench: the firmware call graph has a cycle (recursion is forbidden)", file=sys.stderr
        )
        return 1
    return 0


def run_all(argv: Sequence[str] | None = None) -> int:
    """Algorithm 1 benchmarks, then Algorithm 2 and the PID (tools/bench_camera.py)
    and the herd box's recursive least squares (tools/bench_herd.py); with
    ``--laws`` only the learning-law table."""
    args = list(sys.argv[1:] if argv is None else argv)
    rc = main(args)
    if "--laws" in args:
        return rc
    print()
    sys.stdout.flush()
    rc = rc or bench_camera.main()
    print()
    sys.stdout.flush()
    return rc or bench_herd.main()


if __name__ == "__main__":
    sys.exit(run_all())
