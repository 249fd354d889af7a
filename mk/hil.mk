# The hardware-in-the-loop run (included by the Makefile):
#
#   make hil [SCENARIO=swarmbot-sim16|file.toml] [OUT=dir] [SEED=n] [STEPS=n]
#            [INJECT="radio_loss=0.05 can_loss=0.01"] [PACE=x]
#
# runs the scenario's SwarmBot swarm as node processes (the host build of
# the node, build/node/host/swarmbot) in lockstep with the emulated world
# (hil/hil_run.py): radio over ptys, each robot's CAN bus through the
# emulator, telemetry also on udpout 127.0.0.1:14550, every control step
# shadow-checked.  The run directory defaults to runs/hil-SCENARIO.
# STEPS counts control steps (the scenario's node period each: 0.5 s for
# swarmbot-sim16 and -light16, 0.1 s for sim20-*).  INJECT overrides [hil]
# fields of the scenario (fault injection); PACE holds the run to at most
# PACE x real time.

SCENARIO ?= swarmbot-sim16
HIL_TOML = $(if $(filter %.toml,$(SCENARIO)),$(SCENARIO),hil/scenarios/$(SCENARIO).toml)
HIL_NAME = $(basename $(notdir $(SCENARIO)))
HIL_OUT = $(if $(call HIL_GIVEN,OUT),$(OUT),runs/hil-$(HIL_NAME))
DEMO_OUT = $(if $(call HIL_GIVEN,OUT),$(OUT),runs/$(HIL_NAME))
# SEED and STEPS only when given (else the scenario's own seed and length)
HIL_GIVEN = $(filter command line environment,$(origin $(1)))
RUN_SEED_STEPS = $(if $(call HIL_GIVEN,SEED),--seed $(SEED)) $(if $(call HIL_GIVEN,STEPS),--steps $(STEPS))
HIL_COMMON = --scenario $(SCENARIO) --out $(HIL_OUT) $(RUN_SEED_STEPS)
HIL_INJECT = $(foreach i,$(INJECT),--inject $(i))
HIL_FLAGS = $(HIL_INJECT) $(if $(PACE),--pace $(PACE))

.PHONY: hil

# Algorithm 1 scenarios run the SwarmBot HIL (hil/hil_run.py); Algorithm 2
# ones (algorithm = "camera": quad3-failures, quad10-nonconvex) the
# quad-rotor HIL (hil/hil_quad.py: INJECT, no PACE).
hil: $(STAMP_DEPS) $(STAMP_VENV) $(BUILD)/node/host/swarmbot $(BUILD)/node/host/quad $(MAV_PY)
	@test -f $(HIL_TOML) || { echo "error: SCENARIO=$(SCENARIO): no scenario file $(HIL_TOML)" \
		"(known: $$(cd hil/scenarios && ls *.toml | sed 's/\.toml//' | tr '\n' ' '))" >&2; exit 2; }
	@if grep -qE '^algorithm *= *"camera"' $(HIL_TOML); then \
		echo "$(PY) -m hil.hil_quad $(HIL_COMMON) $(HIL_INJECT)"; \
		$(PY) -m hil.hil_quad $(HIL_COMMON) $(HIL_INJECT); \
	else \
		echo "$(PY) -m hil.hil_run $(HIL_COMMON) $(HIL_FLAGS)"; \
		$(PY) -m hil.hil_run $(HIL_COMMON) $(HIL_FLAGS); \
	fi
