"""The ARM7TDMI core library executed: bench/arm7/cases.c linked with
build/arm7tdmi/libcovctl.a (-mcpu=arm7tdmi -mthumb, ARMv4T, no FPU) into a
bare-metal image (bench/arm7/startup.c, versatilepb.ld), run under
``qemu-system-arm -M versatilepb -cpu ti925t -icount shift=0`` (an ARMv4T
core), and every output of every step compared as text with the same cases
built for the host against build/host/libcovctl.a.

The cases (the table in cases.c) carry one learning state through several
steps each, with both integration rules, every law and data weighting,
16 (and 32) neighbours, and the continuous mode on the 7 x 7 cell grid;
then H_alpha steps (covctl/halpha.h) of every law and a range of alpha,
and adaptive H_alpha steps (covctl/halpha_adaptive.h).
A missing qemu-system-arm or arm-none-eabi-gcc fails the tests
(tests/firmware/build_helpers.py).
"""

from __future__ import annotations

import functools
import json
import re
from dataclasses import dataclass
from pathlib import Path

from tests.firmware.build_helpers import (
    BUILD,
    HOST_LIB_STATIC,
    REPO,
    build_host,
    compile_program,
    describe,
    make,
    require_tool,
    run,
)
from tools.cflags import warn_core

SRC = REPO / "bench" / "arm7"
ARM7_LIB = BUILD / "arm7tdmi" / "libcovctl.a"
QEMU = "qemu-system-arm"
QEMU_TIMEOUT_S = 120.0

MIN_CASES = 30  # cases.c's table
MIN_STEPS = 150  # cov_step calls compared
MIN_HALPHA_STEPS = 20  # halpha_step calls compared (cases.c's ha_cases)

ARM7_FLAGS = ("-mcpu=arm7tdmi", "-mthumb", "-mfloat-abi=soft")
COV_MODE_CONTINUOUS = 1


@dataclass(frozen=True)
class Runs:
    host: list[str]
    arm7: list[str]  # the image's lines without its timing lines
    calib: tuple[int, int]  # instructions, ticks of the calibration loop
    ticks: list[int]  # per step
    herd_ticks: dict[int, list[int]]  # per herd case, per herd_rls_update
    elf: Path


def _image() -> Path:
    require_tool(QEMU)
    require_tool("arm-none-eabi-gcc")
    proc = make(str(ARM7_LIB.relative_to(REPO)))
    assert proc.returncode == 0, describe(proc)
    return compile_program(
        "arm7_cases.elf",
        [SRC / "startup.c", SRC / "main.c"],
        compiler="arm-none-eabi-gcc",
        cflags=(*warn_core(), *ARM7_FLAGS, "-O2", "-g"),
        extra_flags=("-ffunction-sections", "-fdata-sections", "-nostartfiles",
                     "--specs=nano.specs", "-T", str(SRC / "versatilepb.ld"),
                     "-Wl,--gc-sections"),
        link=(ARM7_LIB, "-lgcc", "-lc"),
    )


def _host_program() -> Path:
    build_host()
    return compile_program(
        "arm7_cases_host",
        [SRC / "cases.c"],
        cflags=(*warn_core(), "-O2", "-g", "-mgeneral-regs-only"),
        link=(HOST_LIB_STATIC,),
    )


def qemu_cmd(elf: Path) -> list[str]:
    """The image under QEMU, semihosting output on stdout, no devices
    talking (the board's sound chip gets a silent back end)."""
    return [QEMU, "-M", "versatilepb", "-cpu", "ti925t", "-nographic",
            "-monitor", "none", "-serial", "none",
            "-audiodev", "none,id=snd0", "-global", "pl041.audiodev=snd0",
            "-icount", "shift=0",
            "-chardev", "stdio,id=semi",
            "-semihosting-config", "enable=on,target=native,chardev=semi",
            "-kernel", str(elf)]


@functools.cache
def _runs() -> Runs:
    elf = _image()
    host = _host_program()
    hp = run([host], timeout=60.0)
    assert hp.returncode == 0, describe(hp)
    qp = run(qemu_cmd(elf), timeout=QEMU_TIMEOUT_S)
    assert qp.returncode == 0, describe(qp)
    arm7: list[str] = []
    ticks: list[int] = []
    herd_ticks: dict[int, list[int]] = {}
    calib = (0, 0)
    for ln in qp.stdout.splitlines():
        if ln.startswith("ticks "):
            ticks.append(int(ln.rsplit("t=", 1)[1]))
        elif ln.startswith("hticks "):
            f = _fields(ln)
            herd_ticks.setdefault(int(f["c"]), []).append(int(f["t"]))
        elif ln.startswith("calib "):
            m = re.fullmatch(r"calib insns=(\d+) ticks=(\d+)", ln)
            assert m is not None, ln
            calib = (int(m.group(1)), int(m.group(2)))
        else:
            arm7.append(ln)
    return Runs(hp.stdout.splitlines(), arm7, calib, ticks, herd_ticks, elf)


def _fields(line: str) -> dict[str, str]:
    return dict(f.split("=", 1) for f in line.split()[1:])


def test_arm7tdmi_steps_equal_the_host_build() -> None:
    r = _runs()
    host_steps = [ln for ln in r.host if ln.startswith("step ")]
    arm7_steps = [ln for ln in r.arm7 if ln.startswith("step ")]
    assert len(host_steps) >= MIN_STEPS
    for k, (h, a) in enumerate(zip(host_steps, arm7_steps, strict=False)):
        assert a == h, f"step line {k} differs:\nhost  {h}\narm7  {a}"
    # everything, the case lines and the totals included, in the same order
    assert r.arm7 == r.host
    done = _fields(r.host[-1])
    assert r.host[-1].startswith("done ")
    assert int(done["cases"]) >= MIN_CASES
    assert int(done["steps"]) == len(host_steps) == len(arm7_steps)
    assert not [ln for ln in r.host if ln.startswith("setup_error")]


def test_the_cases_cover_what_the_comparison_is_for() -> None:
    r = _runs()
    cases: dict[int, dict[str, str]] = {}
    steps: dict[int, list[dict[str, str]]] = {}
    for ln in r.host:
        if ln.startswith("case "):
            f = _fields(ln)
            cases[int(f["c"])] = f
        elif ln.startswith("step "):
            f = _fields(ln)
            steps.setdefault(int(f["c"]), []).append(f)
    assert len(cases) >= MIN_CASES and set(steps) == set(cases)
    cfg = list(cases.values())
    assert {c["rule"] for c in cfg} == {"0", "1"}
    assert {c["law"] for c in cfg} == {"0", "1", "2", "3"}
    assert {c["data_weight"] for c in cfg} == {"0", "1", "2", "3"}
    assert any(c["nb"] == "16" and c["mode"] == "0" for c in cfg)
    cont = [c for c in cfg if int(c["mode"]) == COV_MODE_CONTINUOUS]
    assert any(c["cell_grid"] == "7" for c in cont) and len(cont) >= 4
    for c, f in cases.items():
        s = steps[c]
        assert len(s) == int(f["steps"])
        assert all(x["rc"] == "0" for x in s), c
        # the state is carried: the step count runs on and a-hat keeps moving
        assert [int(x["n"]) for x in s] == list(range(1, len(s) + 1))
        assert len({x["a"] for x in s}) == len(s), f"case {c}: a-hat did not change"
    seen = 0
    for x in (x for s in steps.values() for x in s):
        seen |= int(x["fl"], 16)
    # grid coarsened, a neighbour coincident, one outside Q, the robot outside
    assert seen & 0x4E == 0x4E, hex(seen)


def test_halpha_steps_are_compared() -> None:
    """cases.c's H_alpha cases (covctl/halpha.h) are among the compared
    lines: every kind (alpha = -1, -20, 1, the potential field, the adaptive
    step), alpha from -4096 to 5, a communication range that drops
    neighbours, all steps without an error, the adaptive a-hat changing
    from step to step; test_arm7tdmi_steps_equal_the_host_build compares
    them."""
    r = _runs()
    ha = [_fields(ln) for ln in r.host if ln.startswith("halpha ")]
    assert len(ha) >= MIN_HALPHA_STEPS
    assert int(_fields(r.host[-1])["halpha_steps"]) == len(ha)
    assert [ln for ln in r.arm7 if ln.startswith("halpha ")] == \
        [ln for ln in r.host if ln.startswith("halpha ")]
    assert {f["kind"] for f in ha} == {"0", "1", "2", "3", "6"}
    adaptive = [f for f in ha if f["kind"] == "6"]
    assert len(adaptive) >= 7 and len({f["a"] for f in adaptive}) == len(adaptive)
    assert all(f["rc"] == "0" for f in ha)
    assert any(int(f["used"], 16) != (1 << int(f["nu"])) - 1 for f in ha)  # range used
    assert all(f["g"] != "0,0" for f in ha)


def test_arm7tdmi_image_is_armv4t_and_counts_its_steps() -> None:
    """No ARMv5 instruction anywhere in the image (ti925t would trap on one
    that runs, but not on one a case does not reach), the library's code
    Thumb, and one timer reading per step that the calibration loop makes
    1000 instructions per tick (1 MHz SP804 under -icount shift=0)."""
    r = _runs()
    dis = run([require_tool("arm-none-eabi-objdump"), "-d", str(r.elf)])
    assert dis.returncode == 0, describe(dis)
    v5 = [ln for ln in dis.stdout.splitlines()
          if re.search(r"\t(blx|clz|bkpt|ldrd|strd|pld|smul\w\w|qadd)\b", ln)]
    assert not v5, "\n".join(v5[:20])
    # symbol values: bit 0 set for a Thumb function
    sym = run([require_tool("arm-none-eabi-readelf"), "-sW", str(r.elf)])
    assert sym.returncode == 0, describe(sym)
    funcs = {p[7]: int(p[1], 16) for p in (ln.split() for ln in sym.stdout.splitlines())
             if len(p) == 8 and p[3] == "FUNC"}
    assert funcs["arm7_vectors"] == 0  # ARM state, at the vectors
    assert all(funcs[f] & 1 for f in ("arm7_start", "arm7_main", "cov_step", "cov_step_continuous"))
    insns, ticks = r.calib
    assert abs(insns / 1000 - ticks) <= 1, r.calib
    assert len(r.ticks) == len([ln for ln in r.arm7 if ln.startswith("step ")])
    assert min(r.ticks) > 0


LPC2148_HZ = 60_000_000  # the sensor box's ARM7TDMI at 60 MHz, one update per 1 Hz GPS fix
HERD_REPORT = BUILD / "reports" / "herd_rls_arm7.json"


def test_herd_rls_on_arm7tdmi_equals_the_host_and_fits_the_gps_rate() -> None:
    """The herd box's recursive least squares (bench/arm7/herd_cases.c):
    every update's theta, P hash and counters equal to the host build's
    (the whole output already compares above), no input refused, nothing
    saturated; instructions per update from the SP804 ticks (1000 each)
    written to build/reports/herd_rls_arm7.json with the share of a 60 MHz
    LPC2148 at one update per second (counting one instruction per cycle:
    a lower bound, the ARM7TDMI takes more than one cycle for loads,
    multiplies and branches)."""
    r = _runs()
    herd = {int(_fields(ln)["c"]): _fields(ln) for ln in r.host if ln.startswith("herd ")}
    steps = [_fields(ln) for ln in r.host if ln.startswith("hstep ")]
    assert len(herd) == 3 and len(steps) == sum(int(h["steps"]) for h in herd.values())
    assert [ln for ln in r.arm7 if ln.startswith("hstep ")] == \
        [ln for ln in r.host if ln.startswith("hstep ")]
    assert all(s["rc"] == "0" and s["sat"] == "0" for s in steps), steps
    assert len({s["th"] for s in steps}) == len(steps)  # the state moves every update
    assert _fields(r.host[-1])["herd_updates"] == str(len(steps))
    insns, ticks = r.calib
    per_tick = insns / ticks
    report = {}
    for c, h in herd.items():
        t = r.herd_ticks[c]
        assert len(t) == int(h["steps"]) and min(t) > 0
        mean = sum(t) / len(t) * per_tick
        report[f"m{h['m']}_n{h['n']}_p{h['p']}"] = {
            "instructions_per_update": round(mean), "max": round(max(t) * per_tick),
            "share_of_60MHz_at_1Hz": mean / LPC2148_HZ}
    HERD_REPORT.parent.mkdir(parents=True, exist_ok=True)
    HERD_REPORT.write_text(json.dumps(report, indent=2))
    # measured: 0.51e6 (3 animals, p = 29), 1.19e6 (10, p = 43) and 1.56e6
    # (10 with 16 Gaussians, the build limit, p = 51): 0.9, 2.0 and 2.6 %.
    # The box's budget for it: a tenth of the processor, the rest for the
    # node (GPS, radio at 1,000 b/s, SD logging)
    assert all(v["share_of_60MHz_at_1Hz"] < 0.10 for v in report.values()), report
