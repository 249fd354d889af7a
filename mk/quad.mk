# The quad-rotor node program (included by the Makefile after mk/node.mk and
# mk/protocol.mk, whose variables it reuses): for the host (a process under
# the HIL harness), with sanitizers (for the tests), and for Cortex-M3 (QEMU
# mps2-an385), whose code and RAM sizes `make firmware` prints and checks
# against the budget (64 KB code, 16 KB RAM).
#
# The node compiles the Algorithm 2 core and the PID (firmware/src) itself
# with QUAD_DEFS, limits sized for the Sec. 6.4 and 6.5 problems (one
# polygon, set by the ENV_* parameters; a handful of robots):
#   CAM_MAX_POLYS 1          Q is one polygon (default: the Sec. 6.4 skewed
#                            rectangle; Sec. 6.5's U by PARAM_SET)
#   CAM_MAX_POLY_VERTS 16    room for up to 16 vertices
#   CAM_MAX_NEIGHBOURS 8     the neighbours COVCTL_CAM_STEP can report
#   CAM_MAX_BASIS 2          phi is constant (Sec. 6.4)
# With the core's defaults the camera scratch (cam_work_t) is ~6.6 KB; with
# these it is ~1.4 KB.

QUAD_DEFS := -DCAM_MAX_POLYS=1 -DCAM_MAX_POLY_VERTS=16 -DCAM_MAX_NEIGHBOURS=8 -DCAM_MAX_BASIS=2
QUAD_CORE_SRC := $(addprefix firmware/src/,fixed_basic.c fixed_div.c fixed_exp.c fixed_sqrt.c \
    fixed_trig.c fixed_wide.c geometry.c pid.c) $(sort $(wildcard firmware/src/camera_*.c))
QUAD_SRC := $(NODE_RUNTIME_SRC) firmware/node/quad.c
QUAD_GEN := $(GEN)/can/quadrotor_fc.c $(GEN)/params/quad_params.c
QUAD_GEN_HDR := $(GEN)/mavlink/c/covctl/mavlink.h $(GEN)/can/quadrotor_fc.h $(GEN)/params/quad_params.h
QUAD_HDR := $(wildcard firmware/node/*.h) $(CORE_HDR) $(QUAD_GEN_HDR)
QUAD_ALL_SRC = $(QUAD_CORE_SRC) $(QUAD_SRC) $(QUAD_GEN) $(NODE_MAIN_SRC)

QUAD_HOST_CFLAGS := $(WARN) $(NODE_INC) $(QUAD_DEFS) -O2 -g -mgeneral-regs-only $(NODE_GC)
QUAD_SAN_CFLAGS := $(WARN) $(NODE_INC) $(QUAD_DEFS) -O1 -g -mgeneral-regs-only $(NODE_GC) \
    -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
QUAD_CM3_CFLAGS := $(WARN) $(NODE_INC) $(QUAD_DEFS) -Os -ffunction-sections -fdata-sections \
    -mfloat-abi=soft $(CM3_FLAGS) -fstack-usage
QUAD_CM3_LDFLAGS := -nostartfiles --specs=nano.specs --specs=nosys.specs -Wl,--gc-sections \
    -T firmware/targets/cortex-m3/mps2_an385.ld -Wl,-Map,$(BUILD)/node/cortex-m3/quad.map

.PHONY: quad quad-host quad-san quad-cm3 quad-sizes

firmware: quad

quad: quad-host quad-cm3 quad-sizes
quad-host: $(BUILD)/node/host/quad
quad-san: $(BUILD)/node/host-san/quad
quad-cm3: $(BUILD)/node/cortex-m3/quad.elf

$(BUILD)/node/host/quad: $(QUAD_ALL_SRC) firmware/targets/host/hal_host.c $(QUAD_HDR)
	@mkdir -p $(dir $@)
	gcc $(QUAD_HOST_CFLAGS) $(QUAD_ALL_SRC) firmware/targets/host/hal_host.c -o $@.tmp
	@if nm $@.tmp | grep -E $(SOFT_FLOAT_RE); then echo "soft-float helpers in $@"; rm -f $@.tmp; exit 1; fi
	@mv $@.tmp $@

$(BUILD)/node/host-san/quad: $(QUAD_ALL_SRC) firmware/targets/host/hal_host.c $(QUAD_HDR)
	@mkdir -p $(dir $@)
	gcc $(QUAD_SAN_CFLAGS) $(QUAD_ALL_SRC) firmware/targets/host/hal_host.c -o $@

$(BUILD)/node/cortex-m3/quad.elf: $(QUAD_ALL_SRC) $(CM3_HAL_SRC) firmware/targets/cortex-m3/mps2_an385.ld $(QUAD_HDR) | $(STAMP_DEPS)
	@rm -rf $(BUILD)/node/cortex-m3/quad-obj && mkdir -p $(BUILD)/node/cortex-m3/quad-obj
	cd $(BUILD)/node/cortex-m3/quad-obj && $(ARM_CC) $(subst -Ifirmware,-I$(CURDIR)/firmware,$(subst $(GEN),$(CURDIR)/$(GEN),$(QUAD_CM3_CFLAGS))) \
	    -c $(addprefix $(CURDIR)/,$(QUAD_ALL_SRC) $(CM3_HAL_SRC))
	$(ARM_CC) $(CM3_FLAGS) -mfloat-abi=soft $(QUAD_CM3_LDFLAGS) $(BUILD)/node/cortex-m3/quad-obj/*.o -o $@
	@bad=$$($(ARM_NM) $@ | grep -E $(SOFT_FLOAT_RE) || true); \
	if [ -n "$$bad" ]; then echo "soft-float helpers in the quad node:"; echo "$$bad"; exit 1; fi

quad-sizes: $(BUILD)/node/cortex-m3/quad.elf
	@echo "== quad-rotor node, cortex-m3 (bytes; budget 65536 code, 16384 RAM)"
	@$(ARM_SIZE) -A $< | awk '$$1 == ".text" || $$1 == ".ARM.exidx" { code += $$2 } \
	    $$1 == ".data" { code += $$2; ram += $$2 } $$1 == ".bss" { ram += $$2; bss = $$2 } \
	    $$1 == ".stack" { ram += $$2; stack = $$2 } $$1 == ".nvram" { nv = $$2 } \
	    END { printf "quad cortex-m3: code %d, RAM %d (static %d + stack %d), storage %d\n", \
	          code, ram, ram - stack, stack, nv; \
	          if (code > 65536 || ram > 16384) { print "over budget"; exit 1 } }'

# libFuzzer target over the quad node's radio and CAN inputs
# (tests/node/fuzz_quad.c; tests/node/test_quad_node.py runs it).
.PHONY: quad-fuzz
quad-fuzz: $(BUILD)/fuzz/fuzz_quad

$(BUILD)/fuzz/fuzz_quad: tests/node/fuzz_quad.c $(QUAD_CORE_SRC) $(QUAD_SRC) $(QUAD_GEN) $(QUAD_HDR)
	@mkdir -p $(dir $@)
	clang -std=c99 -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all \
	    $(NODE_INC) $(QUAD_DEFS) $< $(QUAD_CORE_SRC) $(QUAD_SRC) $(QUAD_GEN) -o $@

# The quad-rotor HIL run (hil/hil_quad.py): the scenario's quad swarm as node
# processes in lockstep with the quad-rotor world, every COVCTL_CAM_STEP
# shadow-checked; run directory runs/hil-QUAD_SCENARIO.
#   make quad-hil [QUAD_SCENARIO=quad3-failures|quad3-rect|quad10-nonconvex] [QUAD_STEPS=n] [QUAD_SEED=n]
QUAD_SCENARIO ?= quad3-failures
.PHONY: quad-hil
quad-hil: $(STAMP_DEPS) $(STAMP_VENV) $(BUILD)/node/host/quad $(MAV_PY)
	$(PY) -m hil.hil_quad --scenario $(QUAD_SCENARIO) --out runs/hil-$(QUAD_SCENARIO) \
	    $(if $(QUAD_STEPS),--steps $(QUAD_STEPS)) $(if $(QUAD_SEED),--seed $(QUAD_SEED))
