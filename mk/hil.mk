# The hardware-in-the-loop run (included by the Makefile):
#
#   make hil [SCENARIO=swarmbot-sim16] [OUT=dir] [SEED=n] [STEPS=n]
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
HIL_OUT = $(if $(filter file,$(origin OUT)),runs/hil-$(SCENARIO),$(OUT))
HIL_FLAGS = $(foreach i,$(INJECT),--inject $(i)) $(if $(PACE),--pace $(PACE))

.PHONY: hil

hil: $(STAMP_DEPS) $(STAMP_VENV) $(BUILD)/node/host/swarmbot $(MAV_PY)
	$(PY) -m hil.hil_run --scenario $(SCENARIO) --out $(HIL_OUT) --seed $(SEED) --steps $(STEPS) \
		$(HIL_FLAGS)
