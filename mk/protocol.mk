# Protocol code generation (included by the Makefile).
#
# Everything here is generated from protocol/ at build time into build/gen/
# and never committed:
#   build/gen/mavlink/c/covctl/mavlink.h   MAVLink 2 C headers (mavgen, --lang=C)
#   build/gen/mavlink/python/covctl.py     the same dialect for pymavlink
#   build/gen/can/<db>.{c,h}               CAN pack/unpack (cantools, integers only)
#   build/gen/params/<robot>_params.{c,h}  node parameter tables (tools/gen_params.py,
#                                          from protocol/params/<robot>.toml)
#
# The Python dialect and its XML are also installed into the venv's pymavlink
# (pymavlink/dialects/v20/covctl.{py,xml}), where mavutil looks for a dialect
# by name, so that pymavlink's and MAVProxy's own programs decode the covctl
# messages of a run record without a shim:
#   .venv/bin/mavlogdump.py --dialect covctl runs/hil-swarmbot-sim16/mavlink.tlog
#   MAVLINK_DIALECT=covctl .venv/bin/MAVExplorer.py runs/hil-swarmbot-sim16/mavlink.tlog
#   .venv/bin/mavproxy.py --dialect covctl --master udpin:0.0.0.0:14550
# `make venv` and `make firmware` do it (again after pip reinstalls pymavlink).
#
# mavgen resolves <include> next to the including file, so the dialect and
# the pymavlink-shipped definitions it includes (common, standard, minimal)
# are staged together under build/gen/mavlink/xml/.

GEN ?= $(BUILD)/gen
MAV_XML := protocol/covctl.xml
MAV_STAGE := $(GEN)/mavlink/xml
MAV_C_STAMP := $(GEN)/mavlink/c/covctl/mavlink.h
MAV_PY := $(GEN)/mavlink/python/covctl.py
PYMAVLINK_DEFS = $(shell $(PY) -c 'import pymavlink, os; print(os.path.join(os.path.dirname(pymavlink.__file__), "dialects", "v20"))')

CAN_DBC := $(sort $(wildcard protocol/*.dbc))
CAN_GEN_C := $(patsubst protocol/%.dbc,$(GEN)/can/%.c,$(CAN_DBC))
CAN_GEN_H := $(patsubst protocol/%.dbc,$(GEN)/can/%.h,$(CAN_DBC))

MAV_INSTALLED := $(VENV)/.stamp-covctl-dialect
PARAM_SPECS := $(sort $(wildcard protocol/params/*.toml))
PARAM_GEN := $(foreach r,$(patsubst protocol/params/%.toml,%,$(PARAM_SPECS)),$(GEN)/params/$(r)_params.c $(GEN)/params/$(r)_params.h)

.PHONY: protocol protocol-mavlink protocol-can protocol-params protocol-install

protocol: protocol-mavlink protocol-can protocol-params
protocol-params: $(PARAM_GEN)
protocol-install: $(MAV_INSTALLED)
venv firmware: $(MAV_INSTALLED)
protocol-mavlink: $(MAV_C_STAMP) $(MAV_PY)
protocol-can: $(CAN_GEN_C) $(CAN_GEN_H)

$(MAV_STAGE)/covctl.xml: $(MAV_XML) | $(STAMP_VENV)
	@mkdir -p $(MAV_STAGE)
	cp $(PYMAVLINK_DEFS)/common.xml $(PYMAVLINK_DEFS)/standard.xml $(PYMAVLINK_DEFS)/minimal.xml $(MAV_STAGE)/
	cp $(MAV_XML) $@

$(MAV_C_STAMP): $(MAV_STAGE)/covctl.xml
	@rm -rf $(GEN)/mavlink/c && mkdir -p $(GEN)/mavlink/c
	$(PY) -m pymavlink.tools.mavgen --lang=C --wire-protocol=2.0 -o $(GEN)/mavlink/c $< >/dev/null
	@test -f $@

$(MAV_PY): $(MAV_STAGE)/covctl.xml
	@mkdir -p $(dir $@)
	$(PY) -m pymavlink.tools.mavgen --lang=Python3 --wire-protocol=2.0 -o $@ $< >/dev/null

# STAMP_VENV is newer than this stamp whenever pip has run, which may have
# replaced pymavlink (and with it the dialects folder).
$(MAV_INSTALLED): $(MAV_PY) $(MAV_XML) $(STAMP_VENV)
	cp $(MAV_PY) $(PYMAVLINK_DEFS)/covctl.py
	cp $(MAV_XML) $(PYMAVLINK_DEFS)/covctl.xml
	@touch $@

$(GEN)/can/%.c $(GEN)/can/%.h: protocol/%.dbc | $(STAMP_VENV)
	@mkdir -p $(GEN)/can
	$(VENV)/bin/cantools generate_c_source --no-floating-point-numbers -o $(GEN)/can $< >/dev/null

$(GEN)/params/%_params.c $(GEN)/params/%_params.h: protocol/params/%.toml tools/gen_params.py covwire/params.py | $(STAMP_VENV)
	@mkdir -p $(GEN)/params
	$(PY) -m tools.gen_params --spec $< --out $(GEN)/params
