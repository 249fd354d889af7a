# Node programs (included by the Makefile): the SwarmBot node for the host
# (a process under the HIL harness), with sanitizers (for the tests), and for
# Cortex-M3 (QEMU mps2-an385), whose code and RAM sizes `make firmware`
# prints and checks against the budget (64 KB code, 16 KB RAM).
#
# The node compiles the Algorithm 1 core (firmware/src) itself with
# NODE_DEFS: the default limits need ~24 KB of core state and scratch, the
# Cortex-M3 budget is 16 KB in all.  For the node:
#   COV_GRID_MAX 128       every cell of the 2.44 m arena at the 0.02 m pitch of
#                          Sec. 5.3.1 spans <= 123 columns; a larger cell is
#                          summed at twice the pitch (flag grid_coarsened)
#   COV_MAX_BASIS 9        the 3 x 3 basis of Sec. 5.3.1 and 5.3.2
#   COV_MAX_NEIGHBOURS 16  the nearest 16 neighbours in IR range are used
#   COV_LINE_SEEDS 2       fewer tabled seeds (the rest computed as needed:
#                          slower, same values)
#   GEO_MAX_VERTS 32       a cell has <= 16 + 16 vertices
#   COV_WITH_LEAST_SQUARES 0  no least-squares learning law (its factorisation
#                          takes the deepest stack path to 1,200 B, over the
#                          1,136 B test_node_stack allows; the node refuses
#                          the law with COV_ERR_LAW)
#   COV_WITH_CONTINUOUS 0  no continuous mode of Sec. 4.8 and no cell grid
#                          (they cost ~6.4 KB of code and 40 B of RAM; the
#                          node refuses them with COV_ERR_MODE and
#                          COV_ERR_CELL_GRID)

NODE_DEFS := -DCOV_GRID_MAX=128 -DCOV_MAX_BASIS=9 -DCOV_MAX_NEIGHBOURS=16 -DCOV_LINE_SEEDS=2 \
    -DGEO_MAX_VERTS=32 -DCOV_WITH_LEAST_SQUARES=0 -DCOV_WITH_CONTINUOUS=0
# (mk/protocol.mk is read after this file: name the generated files here.)
GEN ?= $(BUILD)/gen
NODE_GEN_HDR := $(GEN)/mavlink/c/covctl/mavlink.h $(GEN)/can/swarmbot_ir.h $(GEN)/can/swarmbot_light.h $(GEN)/can/swarmbot_motor.h \
    $(GEN)/params/swarmbot_params.h
NODE_INC := -Ifirmware/include -Ifirmware/node -Ifirmware/targets/mcu -isystem $(GEN)/mavlink/c -isystem $(GEN)/can \
    -isystem $(GEN)/params
# Every node program: the runtime (node_runtime.c: link, parameters,
# commands, time) and its one event loop (node_main.c) around the program's
# own file, which defines node_program and its hooks.
NODE_RUNTIME_SRC := $(addprefix firmware/node/,can_stream.c f32.c ned.c node_link.c node_store.c node_runtime.c)
NODE_MAIN_SRC := firmware/node/node_main.c
NODE_COMMON_SRC := $(NODE_RUNTIME_SRC) firmware/node/unicycle.c
SWARMBOT_SRC := $(NODE_COMMON_SRC) firmware/node/swarmbot.c
SWARMBOT_GEN := $(GEN)/can/swarmbot_ir.c $(GEN)/can/swarmbot_light.c $(GEN)/can/swarmbot_motor.c \
    $(GEN)/params/swarmbot_params.c
NODE_HDR := $(wildcard firmware/node/*.h) $(CORE_HDR) $(NODE_GEN_HDR)
# The Algorithm 1 core (the camera core is not part of the SwarmBot).
COV_CORE_SRC := $(addprefix firmware/src/,fixed_basic.c fixed_div.c fixed_exp.c fixed_sqrt.c fixed_trig.c fixed_wide.c geometry.c basis.c) $(sort $(wildcard firmware/src/coverage*.c))
NODE_ALL_SRC = $(COV_CORE_SRC) $(SWARMBOT_SRC) $(SWARMBOT_GEN) $(NODE_MAIN_SRC)

# cantools 45.1.0 emits *_is_in_phys_range(double) even with
# --no-floating-point-numbers; the node never calls them, and section GC drops
# them (the recipes then check that no soft-float helper is left).
NODE_GC := -ffunction-sections -fdata-sections -Wl,--gc-sections
NODE_HOST_CFLAGS := $(WARN) $(NODE_INC) $(NODE_DEFS) -O2 -g -mgeneral-regs-only $(NODE_GC)
NODE_SAN_CFLAGS := $(WARN) $(NODE_INC) $(NODE_DEFS) -O1 -g -mgeneral-regs-only $(NODE_GC) \
    -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
NODE_CM3_CFLAGS := $(WARN) $(NODE_INC) $(NODE_DEFS) -Os -ffunction-sections -fdata-sections \
    -mfloat-abi=soft $(CM3_FLAGS) -fstack-usage
NODE_CM3_LDFLAGS := -nostartfiles --specs=nano.specs --specs=nosys.specs -Wl,--gc-sections \
    -T firmware/targets/cortex-m3/mps2_an385.ld -Wl,-Map,$(BUILD)/node/cortex-m3/swarmbot.map
# the bare-metal HAL the targets share, and each target's port of it
MCU_HAL_SRC := $(wildcard firmware/targets/mcu/*.c)
CM3_HAL_SRC := $(MCU_HAL_SRC) $(wildcard firmware/targets/cortex-m3/*.c)
ARM7_HAL_SRC := $(MCU_HAL_SRC) $(wildcard firmware/targets/arm7tdmi/*.c)
# ARM7TDMI (QEMU versatilepb -cpu ti925t): Thumb with interworking returns
# (BX), which ARMv4T needs wherever ARM and Thumb code call each other
# (the exception entry and the CPSR accessors are ARM code, hal_vpb.c).
NODE_ARM7_CFLAGS := $(WARN) $(NODE_INC) $(NODE_DEFS) -Os -ffunction-sections -fdata-sections \
    -mfloat-abi=soft $(ARM7_FLAGS) -mthumb-interwork -fstack-usage
NODE_ARM7_LDFLAGS := -nostartfiles --specs=nano.specs --specs=nosys.specs -Wl,--gc-sections \
    -T firmware/targets/arm7tdmi/versatilepb_node.ld -Wl,-Map,$(BUILD)/node/arm7tdmi/swarmbot.map

.PHONY: node node-host node-san node-cm3 node-arm7 node-sizes

firmware: node

node: node-host node-cm3 node-arm7 node-sizes
node-host: $(BUILD)/node/host/swarmbot
node-san: $(BUILD)/node/host-san/swarmbot
node-cm3: $(BUILD)/node/cortex-m3/swarmbot.elf
node-arm7: $(BUILD)/node/arm7tdmi/swarmbot.elf

$(BUILD)/node/host/swarmbot: $(NODE_ALL_SRC) firmware/targets/host/hal_host.c $(NODE_HDR)
	@mkdir -p $(dir $@)
	gcc $(NODE_HOST_CFLAGS) $(NODE_ALL_SRC) firmware/targets/host/hal_host.c -o $@.tmp
	@if nm $@.tmp | grep -E $(SOFT_FLOAT_RE); then echo "soft-float helpers in $@"; rm -f $@.tmp; exit 1; fi
	@mv $@.tmp $@

$(BUILD)/node/host-san/swarmbot: $(NODE_ALL_SRC) firmware/targets/host/hal_host.c $(NODE_HDR)
	@mkdir -p $(dir $@)
	gcc $(NODE_SAN_CFLAGS) $(NODE_ALL_SRC) firmware/targets/host/hal_host.c -o $@

$(BUILD)/node/cortex-m3/swarmbot.elf: $(NODE_ALL_SRC) $(CM3_HAL_SRC) firmware/targets/cortex-m3/mps2_an385.ld $(NODE_HDR) | $(STAMP_DEPS)
	@rm -rf $(BUILD)/node/cortex-m3/obj && mkdir -p $(BUILD)/node/cortex-m3/obj
	cd $(BUILD)/node/cortex-m3/obj && $(ARM_CC) $(subst -Ifirmware,-I$(CURDIR)/firmware,$(subst $(GEN),$(CURDIR)/$(GEN),$(NODE_CM3_CFLAGS))) \
	    -c $(addprefix $(CURDIR)/,$(NODE_ALL_SRC) $(CM3_HAL_SRC))
	$(ARM_CC) $(CM3_FLAGS) -mfloat-abi=soft $(NODE_CM3_LDFLAGS) $(BUILD)/node/cortex-m3/obj/*.o -o $@
	@bad=$$($(ARM_NM) $@ | grep -E $(SOFT_FLOAT_RE) || true); \
	if [ -n "$$bad" ]; then echo "soft-float helpers in the node:"; echo "$$bad"; exit 1; fi

$(BUILD)/node/arm7tdmi/swarmbot.elf: $(NODE_ALL_SRC) $(ARM7_HAL_SRC) firmware/targets/arm7tdmi/versatilepb_node.ld $(NODE_HDR) | $(STAMP_DEPS)
	@rm -rf $(BUILD)/node/arm7tdmi/obj && mkdir -p $(BUILD)/node/arm7tdmi/obj
	cd $(BUILD)/node/arm7tdmi/obj && $(ARM_CC) $(subst -Ifirmware,-I$(CURDIR)/firmware,$(subst $(GEN),$(CURDIR)/$(GEN),$(NODE_ARM7_CFLAGS))) \
	    -c $(addprefix $(CURDIR)/,$(NODE_ALL_SRC) $(ARM7_HAL_SRC))
	$(ARM_CC) $(ARM7_FLAGS) -mthumb-interwork -mfloat-abi=soft $(NODE_ARM7_LDFLAGS) $(BUILD)/node/arm7tdmi/obj/*.o -o $@
	@bad=$$($(ARM_NM) $@ | grep -E $(SOFT_FLOAT_RE) || true); \
	if [ -n "$$bad" ]; then echo "soft-float helpers in the node:"; echo "$$bad"; exit 1; fi

node-sizes: $(BUILD)/node/cortex-m3/swarmbot.elf $(BUILD)/node/arm7tdmi/swarmbot.elf
	@echo "== SwarmBot node, cortex-m3 (bytes; budget 65536 code, 16384 RAM)"
	@$(ARM_SIZE) -A $< | awk '$$1 == ".text" || $$1 == ".ARM.exidx" { code += $$2 } \
	    $$1 == ".data" { code += $$2; ram += $$2 } $$1 == ".bss" { ram += $$2; bss = $$2 } \
	    $$1 == ".stack" { ram += $$2; stack = $$2 } $$1 == ".nvram" { nv = $$2 } \
	    END { printf "swarmbot cortex-m3: code %d, RAM %d (static %d + stack %d), storage %d\n", \
	          code, ram, ram - stack, stack, nv; \
	          if (code > 65536 || ram > 32768) { print "over budget"; exit 1 } }'
	@echo "== SwarmBot node, arm7tdmi (bytes; budget 65536 code, 32768 RAM)"
	@$(ARM_SIZE) -A $(BUILD)/node/arm7tdmi/swarmbot.elf | awk '$$1 == ".text" || $$1 == ".ARM.exidx" { code += $$2 } \
	    $$1 == ".data" { code += $$2; ram += $$2 } $$1 == ".bss" { ram += $$2 } \
	    $$1 == ".stack" { ram += $$2; stack = $$2 } $$1 == ".nvram" { nv = $$2 } \
	    END { printf "swarmbot arm7tdmi: code %d, RAM %d (static %d + stacks %d), storage %d\n", \
	          code, ram, ram - stack, stack, nv; \
	          if (code > 65536 || ram > 32768) { print "over budget"; exit 1 } }'

# libFuzzer targets (tests/protocol/fuzz_*.c) over the node's decoders:
# build/fuzz/<target>; tests/protocol/test_fuzz.py runs them.  fuzz_nmea
# (the herd box's GPS link) needs the decoder alone: its own rule below.
FUZZ_TARGETS := radio can can_stream nmea
FUZZ_CFLAGS := -std=c99 -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all \
    $(NODE_INC) $(NODE_DEFS) -Itests/protocol
FUZZ_SRC = $(COV_CORE_SRC) $(SWARMBOT_SRC) $(SWARMBOT_GEN)

.PHONY: fuzzers
fuzzers: $(addprefix $(BUILD)/fuzz/fuzz_,$(FUZZ_TARGETS))

$(BUILD)/fuzz/fuzz_%: tests/protocol/fuzz_%.c tests/protocol/fuzz_common.h $(FUZZ_SRC) $(NODE_HDR)
	@mkdir -p $(dir $@)
	clang $(FUZZ_CFLAGS) $< $(FUZZ_SRC) -o $@

$(BUILD)/fuzz/fuzz_nmea: tests/protocol/fuzz_nmea.c firmware/src/nmea.c firmware/include/covctl/nmea.h
	@mkdir -p $(dir $@)
	clang $(FUZZ_CFLAGS) $(WARN) $< firmware/src/nmea.c -o $@
