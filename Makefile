# covctl: fixed-point coverage-control firmware, float reference, HIL harness.
#
#   make demo      closed-loop Algorithm 1 cores, no node processes
#                  (SCENARIO=swarmbot-sim16, OUT=runs/SCENARIO, SEED and STEPS
#                  default to the scenario's)
#   make ch4       Sec. 4.8 (continuous time): ch4-consensus and ch4-basic, Figs. 4-5..4-7
#   make halpha    a Chapter 3 scenario on the float reference (SCENARIO=halpha10-minvar, OUT, SEED, STEPS)
#   make ch3       Sec. 3.5: every halpha10-* scenario, Fig. 3-6 in runs/ch3
#   make test      everything CI runs (firmware build, analysis, pytest)
#   make firmware  host libraries + Cortex-M3 and ARM7TDMI cross builds
#   make bench     instruction counts (Algorithm 1, H_alpha), code/RAM sizes, stack depth,
#                  the float reference, HIL (each target), console and campaign speed
#   make test-slow the long runs behind the `slow` marker
#   make herd-sim  Ch. 7 synthetic herd: OUT=dir [AGENTS=3] [SAMPLES=4000] [SEED=n]
#                  -> tracks.csv (t,id,lat,lon), truth.json
#   make herd-id   Ch. 7 identification (Algorithms 3, 4): DATA=tracks.csv|nmea-folder
#                  OUT=dir [SPACING=100] -> identified.json, summary.json, figures
#   make herd-synth Ch. 7 Algorithm 5: MODEL=dir/identified.json OUT=dir [SEED=n] [SAMPLES=n]

SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
BUILD := build

CORE_SRC := $(sort $(wildcard firmware/src/*.c))
# The public headers and the private ones beside the sources: the objects,
# and the node programs (mk/node.mk, mk/quad.mk), rebuild when any changes.
CORE_HDR := $(wildcard firmware/include/covctl/*.h) $(wildcard firmware/src/*.h)
# The warning flags, kept in plain files (whitespace-separated flags, no
# comments) that the Python builders read too (tools/cflags.py: tools/bench*.py,
# tests/firmware): mk/warn-base.flags for any C the project compiles (test
# programs, generated code), plus mk/warn-core.flags for the firmware and the
# node programs.  `make -s print-warn` prints WARN.
WARN_FILES := mk/warn-base.flags mk/warn-core.flags
WARN_BASE := $(strip $(file <mk/warn-base.flags))
WARN := $(WARN_BASE) $(strip $(file <mk/warn-core.flags))
INC := -Ifirmware/include

# Host build: -mgeneral-regs-only turns any float or double into a compile
# error, so the core cannot use floating point by accident.
HOST_CFLAGS := $(WARN) $(INC) -O2 -g -fPIC -mgeneral-regs-only
HOST_OBJ := $(patsubst firmware/src/%.c,$(BUILD)/host/obj/%.o,$(CORE_SRC))

ARM_CC := arm-none-eabi-gcc
ARM_SIZE := arm-none-eabi-size
ARM_NM := arm-none-eabi-nm
ARM_COMMON := $(WARN) $(INC) -Os -ffunction-sections -fdata-sections \
              -fstack-usage -fcallgraph-info=su -mfloat-abi=soft
CM3_FLAGS := -mcpu=cortex-m3 -mthumb
ARM7_FLAGS := -mcpu=arm7tdmi -mthumb
CM3_OBJ := $(patsubst firmware/src/%.c,$(BUILD)/cortex-m3/obj/%.o,$(CORE_SRC))
ARM7_OBJ := $(patsubst firmware/src/%.c,$(BUILD)/arm7tdmi/obj/%.o,$(CORE_SRC))

STAMP_DEPS := $(BUILD)/.deps-stamp
STAMP_VENV := $(VENV)/.stamp

.PHONY: all firmware host arm deps venv test test-slow demo ch4 halpha ch3 bench lint clean \
        check-float sanitizers analysis print-warn

all: firmware

$(STAMP_DEPS): tools/install-deps.sh
	@mkdir -p $(BUILD)
	@tools/install-deps.sh
	@touch $@

deps: $(STAMP_DEPS)

# MAVProxy for the console's interoperability test: installed without its
# declared dependencies, which pull in opencv-python and vtk (about 1 GB) for
# GUI modules the test does not load; its link module needs only pymavlink,
# pyserial and numpy, pinned in pyproject.toml.
MAVPROXY = MAVProxy==1.8.75

$(STAMP_VENV): pyproject.toml Makefile
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@$(PY) -m pip install -q --upgrade pip >/dev/null
	@$(PY) -m pip install -q -e '.[dev]'
	@$(PY) -m pip install -q --no-deps '$(MAVPROXY)'
	@touch $@

venv: $(STAMP_VENV)

# ---------------------------------------------------------------- firmware
firmware: host arm

host: $(BUILD)/host/libcovctl.a $(BUILD)/host/libcovctl.so

$(BUILD)/host/obj/%.o: firmware/src/%.c $(CORE_HDR) $(WARN_FILES)
	@mkdir -p $(dir $@)
	gcc $(HOST_CFLAGS) -c $< -o $@

$(BUILD)/host/libcovctl.a: $(HOST_OBJ)
	ar rcs $@ $^

$(BUILD)/host/libcovctl.so: $(HOST_OBJ)
	gcc -shared -o $@ $^

$(BUILD)/cortex-m3/obj/%.o: firmware/src/%.c $(CORE_HDR) $(WARN_FILES) | $(STAMP_DEPS)
	@mkdir -p $(dir $@)
	$(ARM_CC) $(ARM_COMMON) $(CM3_FLAGS) -c $< -o $@

$(BUILD)/arm7tdmi/obj/%.o: firmware/src/%.c $(CORE_HDR) $(WARN_FILES) | $(STAMP_DEPS)
	@mkdir -p $(dir $@)
	$(ARM_CC) $(ARM_COMMON) $(ARM7_FLAGS) -c $< -o $@

$(BUILD)/cortex-m3/libcovctl.a: $(CM3_OBJ)
	arm-none-eabi-ar rcs $@ $^

$(BUILD)/arm7tdmi/libcovctl.a: $(ARM7_OBJ)
	arm-none-eabi-ar rcs $@ $^

arm: $(BUILD)/cortex-m3/libcovctl.a $(BUILD)/arm7tdmi/libcovctl.a check-float
	@echo "== core library sizes (bytes; text = code + constants, data + bss = static RAM)"
	@echo "-- cortex-m3 (-mcpu=cortex-m3 -mthumb)"
	@$(ARM_SIZE) -t $(BUILD)/cortex-m3/libcovctl.a | tail -n 1 | sed 's/(TOTALS)/cortex-m3 total/'
	@echo "-- arm7tdmi (-mcpu=arm7tdmi -mthumb)"
	@$(ARM_SIZE) -t $(BUILD)/arm7tdmi/libcovctl.a | tail -n 1 | sed 's/(TOTALS)/arm7tdmi total/'

# Soft-float helpers of the ARM EABI and libgcc, defined (T, t) or referenced
# (U) in an object: __aeabi_f* / __aeabi_d* (arithmetic, comparisons,
# conversions from float), __aeabi_cfcmp* / __aeabi_cdcmp*, the integer to
# float conversions __aeabi_i2f, __aeabi_ui2d, __aeabi_l2f, __aeabi_ul2d, ...,
# and libgcc's __addsf3, __extendsfdf2, __fixsfsi, __floatsisf, __powisf2, ...
# The one pattern every float check uses (check-float, the node rules,
# `make soft-float-scan OBJ=file` for any object; tested).
SOFT_FLOAT_RE := ' [TtU] (__aeabi_([fd]|c[fd]|u?[il]2[fd])|__[a-z]+[sdtx]f[23]|__fix|__float|__powi[sd]f)'

.PHONY: soft-float-scan
soft-float-scan:
	@test -n "$(OBJ)" || { echo "usage: make soft-float-scan OBJ=file.o" >&2; exit 2; }
	@bad=$$($(ARM_NM) -A $(OBJ) | grep -E $(SOFT_FLOAT_RE) || true); \
	if [ -n "$$bad" ]; then echo "soft-float helpers in $(OBJ):"; echo "$$bad"; exit 1; fi

# Fails when any ARM object references a soft-float helper.
check-float: $(BUILD)/cortex-m3/libcovctl.a $(BUILD)/arm7tdmi/libcovctl.a
	@bad=$$($(ARM_NM) -A $^ | grep -E $(SOFT_FLOAT_RE) || true); \
	if [ -n "$$bad" ]; then echo "soft-float helpers referenced:"; echo "$$bad"; exit 1; fi; \
	echo "check-float: no soft-float helper symbols in the ARM builds"

# ---------------------------------------------------------------- tests
test: $(STAMP_DEPS) $(STAMP_VENV) firmware
	$(PY) -m ruff check hil ground_station tests tools covwire herd
	$(PY) -m mypy hil tools ground_station covwire herd
	$(PY) -m pytest -q

test-slow: $(STAMP_DEPS) $(STAMP_VENV) firmware
	$(PY) -m pytest -q -m slow

lint: $(STAMP_VENV)
	$(PY) -m ruff check hil ground_station tests tools covwire herd
	$(PY) -m mypy hil tools ground_station covwire herd

# ---------------------------------------------------------------- main job
demo: $(STAMP_DEPS) $(STAMP_VENV) firmware
	$(PY) -m hil.demo --scenario $(SCENARIO) --out $(DEMO_OUT) $(RUN_SEED_STEPS)

# Sec. 4.8 as the thesis ran it: ch4-consensus and ch4-basic on the core
# (runs/ch4-*), then Figs. 4-5 to 4-7 of both on common axes in runs/ch4.
ch4: $(STAMP_DEPS) $(STAMP_VENV) firmware
	$(PY) -m hil.demo --scenario ch4-consensus --out runs/ch4-consensus $(RUN_SEED_STEPS)
	$(PY) -m hil.demo --scenario ch4-basic --out runs/ch4-basic $(RUN_SEED_STEPS)
	$(PY) -m hil.analysis.ch4_figures runs/ch4-consensus runs/ch4-basic --out runs/ch4

# Chapter 3 (Sec. 3.5): the H_alpha family on the float reference (the nodes
# do not run it yet); one scenario, or all of them with Fig. 3-6.
halpha: $(STAMP_VENV)
	$(PY) -m hil.halpha_run --scenario $(if $(call HIL_GIVEN,SCENARIO),$(SCENARIO),halpha10-minvar) \
		$(if $(call HIL_GIVEN,OUT),--out $(OUT)) $(RUN_SEED_STEPS)

ch3: $(STAMP_VENV)
	$(PY) -m hil.halpha_run --chapter --out $(if $(call HIL_GIVEN,OUT),$(OUT),runs/ch3) \
		$(RUN_SEED_STEPS)

# BENCH_HIL_ROBOTS: swarm sizes of the HIL real-time-factor table
BENCH_HIL_ROBOTS ?= 16 32 64 128

bench: $(STAMP_DEPS) $(STAMP_VENV) firmware
	$(PY) -m tools.bench
	$(PY) -m tools.bench_halpha
	$(PY) -m tools.bench_reference
	$(PY) -m tools.bench_hil --robots $(BENCH_HIL_ROBOTS)
	$(PY) -m tools.bench_console
	$(PY) -m tools.bench_campaign

clean:
	rm -rf $(BUILD)

print-warn:
	@echo $(WARN)

# Further rules (protocol generation, node programs, ...) live in mk/*.mk.
-include $(sort $(wildcard mk/*.mk))
