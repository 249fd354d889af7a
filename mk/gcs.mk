# The ground-station console (included by the Makefile):
#
#   make gcs [GCS_CONNECT=udpin:0.0.0.0:14550] [GCS_KEY=file] [GCS_RUN_DIR=dir]
#   make gcs GCS_REPLAY=runs/hil-swarmbot-sim16/mavlink.tlog [GCS_SPEED=10]
#   make gcs-screenshot      docs/gcs.svg from a short HIL run's replay
#
# GCS_CONNECT is a pymavlink / MAVProxy connection string (udpin:, udpout:,
# udp:, tcp:, tcpin:HOST:PORT, or a serial device such as /dev/ttyUSB0,57600).
# With GCS_KEY (64 hex digits, mode 0600) commands are signed; the HIL takes
# them when started with --gcs-key on the same file.

GCS_CONNECT ?= udpin:0.0.0.0:14550
GCS_KEY ?=
GCS_RUN_DIR ?=
GCS_REPLAY ?=
GCS_SPEED ?= 1
GCS_SHOT_RUN := $(BUILD)/gcs-shot
GCS_SHOT ?= docs/gcs.svg

.PHONY: gcs gcs-screenshot

gcs: $(STAMP_VENV) $(MAV_PY)
	$(PY) -m ground_station \
	  $(if $(GCS_REPLAY),--replay $(GCS_REPLAY) --speed $(GCS_SPEED),$(GCS_CONNECT)) \
	  $(if $(GCS_KEY),--key $(GCS_KEY)) $(if $(GCS_RUN_DIR),--run-dir $(GCS_RUN_DIR))

gcs-screenshot: $(STAMP_VENV) $(BUILD)/node/host/swarmbot $(MAV_PY)
	$(PY) -m hil.hil_run --scenario swarmbot-sim16 --steps 40 --seed 1 --out $(GCS_SHOT_RUN) \
	  --udp '' --no-progress >/dev/null
	@mkdir -p $(dir $(GCS_SHOT))
	$(PY) -m ground_station --replay $(GCS_SHOT_RUN)/mavlink.tlog --speed 0 \
	  --run-dir $(GCS_SHOT_RUN) --screenshot $(GCS_SHOT) --screenshot-after 4
	@echo "screenshot: $(GCS_SHOT)"
