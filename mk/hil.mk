# The hardware-in-the-loop run (included by the Makefile):
#
#   make hil [SCENARIO=swarmbot-sim16|file.toml] [OUT=dir] [SEED=n] [STEPS=n]
#            [INJECT="radio_loss=0.05 can_loss=0.01"] [PACE=x] [TARGET=host|cortex-m3|arm7tdmi]
#            [CANLOG=asc|blf]
#
# runs the scenario's SwarmBot swarm as node processes (the host build of
# the node, build/node/host/swarmbot; TARGET=cortex-m3: each node its
# Cortex-M3 image, build/node/cortex-m3/swarmbot.elf, under qemu-system-arm
# -M mps2-an385 -icount shift=0, hil/lockstep/qemu_node.py; TARGET=arm7tdmi:
# the ARMv4T image build/node/arm7tdmi/swarmbot.elf under -M versatilepb, the
# SwarmBot only) in lockstep with the emulated world
# (hil/hil_run.py): radio over ptys, each robot's CAN bus through the
# emulator, telemetry also on udpout 127.0.0.1:14550, every control step
# shadow-checked.  The run directory defaults to runs/hil-SCENARIO.
# STEPS counts control steps (the scenario's node period each: 0.5 s for
# swarmbot-sim16 and -light16, 0.1 s for sim20-*).  INJECT overrides [hil]
# fields of the scenario (fault injection); PACE holds the run to at most
# PACE x real time.  With a board target summary.json also has each
# node's instructions per control step (nodes.instructions_per_step) and its
# stack's high-water mark (nodes.stack).  CANLOG picks the CAN log's format
# (both HILs): python-can's ASC text, can.asc (the default), or its BLF
# binary, zlib-compressed, can.blf (summary.json links.can.log names it).

SCENARIO ?= swarmbot-sim16
HIL_TOML = $(if $(filter %.toml,$(SCENARIO)),$(SCENARIO),hil/scenarios/$(SCENARIO).toml)
HIL_NAME = $(basename $(notdir $(SCENARIO)))
HIL_OUT = $(if $(call HIL_GIVEN,OUT),$(OUT),runs/hil-$(HIL_NAME))
DEMO_OUT = $(if $(call HIL_GIVEN,OUT),$(OUT),runs/$(HIL_NAME))
# SEED and STEPS only when given (else the scenario's own seed and length)
HIL_GIVEN = $(filter command line environment,$(origin $(1)))
RUN_SEED_STEPS = $(if $(call HIL_GIVEN,SEED),--seed $(SEED)) $(if $(call HIL_GIVEN,STEPS),--steps $(STEPS))
HIL_CANLOG = $(if $(CANLOG),--can-log $(CANLOG))
HIL_COMMON = --scenario $(SCENARIO) --out $(HIL_OUT) $(RUN_SEED_STEPS) $(HIL_CANLOG)
HIL_INJECT = $(foreach i,$(INJECT),--inject $(i))
HIL_FLAGS = $(HIL_INJECT) $(if $(PACE),--pace $(PACE))
TARGET ?= host
HIL_TARGETS := host cortex-m3 arm7tdmi
# host: the command line as before (no --target)
HIL_TARGET = $(if $(filter-out host,$(TARGET)), --target $(TARGET))
HIL_NODES_host := $(BUILD)/node/host/swarmbot $(BUILD)/node/host/quad
HIL_NODES_cortex-m3 := $(BUILD)/node/cortex-m3/swarmbot.elf $(BUILD)/node/cortex-m3/quad.elf
HIL_NODES_arm7tdmi := $(BUILD)/node/arm7tdmi/swarmbot.elf

.PHONY: hil

# Algorithm 1 scenarios run the SwarmBot HIL (hil/hil_run.py); Algorithm 2
# ones (algorithm = "camera": quad3-failures, quad3-rect, quad10-nonconvex) the
# quad-rotor HIL (hil/hil_quad.py: INJECT, no PACE).
hil: $(STAMP_DEPS) $(STAMP_VENV) $(HIL_NODES_$(TARGET)) $(MAV_PY)
	@test -n "$(filter $(TARGET),$(HIL_TARGETS))" || { echo "error: TARGET=$(TARGET): expected" \
		"one of $(HIL_TARGETS)" >&2; exit 2; }
	@test -f $(HIL_TOML) || { echo "error: SCENARIO=$(SCENARIO): no scenario file $(HIL_TOML)" \
		"(known: $$(cd hil/scenarios && ls *.toml | sed 's/\.toml//' | tr '\n' ' '))" >&2; exit 2; }
	@if grep -qE '^algorithm *= *"camera"' $(HIL_TOML); then \
		echo "$(PY) -m hil.hil_quad $(HIL_COMMON) $(HIL_INJECT)$(HIL_TARGET)"; \
		$(PY) -m hil.hil_quad $(HIL_COMMON) $(HIL_INJECT)$(HIL_TARGET); \
	else \
		echo "$(PY) -m hil.hil_run $(HIL_COMMON) $(HIL_FLAGS)$(HIL_TARGET)"; \
		$(PY) -m hil.hil_run $(HIL_COMMON) $(HIL_FLAGS)$(HIL_TARGET); \
	fi

# A campaign (hil/campaign.py): make campaign CAMPAIGN=sec4-8|faults|file.toml
# [OUT=dir] [SCHEDULER=tcp://host:8786] [WORKERS=n]; OUT defaults to
# runs/campaign-NAME.  Tasks complete in OUT are skipped on a rerun.
CAMPAIGN ?=
.PHONY: campaign
campaign: $(STAMP_DEPS) $(STAMP_VENV) $(BUILD)/node/host/swarmbot $(BUILD)/node/host/quad $(MAV_PY) firmware
	@test -n "$(CAMPAIGN)" || { echo "error: CAMPAIGN=name|file.toml is required (known:" \
		"$$(cd hil/campaigns && ls *.toml | sed 's/\.toml//' | tr '\n' ' '))" >&2; exit 2; }
	$(PY) -m hil.campaign --campaign $(CAMPAIGN) $(if $(call HIL_GIVEN,OUT),--out $(OUT)) \
		$(if $(SCHEDULER),--scheduler $(SCHEDULER)) $(if $(WORKERS),--workers $(WORKERS))
