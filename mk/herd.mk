# Chapter 7: the herd model identified from GPS tracks (included by the Makefile).
#
#   make herd-sim OUT=dir [AGENTS=3] [SAMPLES=4000] [SEED=1] [PRESET=tight|loose] [NMEA=1]
#       the synthetic herd: OUT/tracks.csv (t,id,lat,lon), OUT/truth.json,
#       OUT/summary.json (NMEA=1: OUT/nmea/<id>.nmea too)
#   make herd-id DATA=tracks.csv|nmea-folder OUT=dir [SPACING=100] [ORIGIN=lat,lon]
#       Algorithms 3 and 4: OUT/identified.json, summary.json, bad_rows.csv,
#       tracks_enu.csv and the figures
#   make herd-synth MODEL=dir/identified.json OUT=dir [SEED=1] [SAMPLES=n]
#       Algorithm 5 from the animals' starting positions
#
# OUT defaults to runs/herd-sim, runs/herd-id, runs/herd-synth.  Options of
# herd-id beyond these: .venv/bin/python -m herd id --help.

HERD_GIVEN = $(filter command line environment,$(origin $(1)))
HERD_OUT = $(if $(call HERD_GIVEN,OUT),$(OUT),runs/$(1))

.PHONY: herd-sim herd-id herd-synth

herd-sim: $(STAMP_VENV)
	$(PY) -m herd sim --out $(call HERD_OUT,herd-sim) --agents $(or $(AGENTS),3) \
		--samples $(or $(SAMPLES),4000) --seed $(or $(SEED),1) --preset $(or $(PRESET),tight) \
		$(if $(NMEA),--nmea)

herd-id: $(STAMP_VENV)
	@test -n "$(DATA)" || { echo "usage: make herd-id DATA=tracks.csv|nmea-folder OUT=dir" >&2; exit 2; }
	$(PY) -m herd id --data $(DATA) --out $(call HERD_OUT,herd-id) \
		$(if $(SPACING),--spacing $(SPACING)) $(if $(ORIGIN),--origin $(ORIGIN))

herd-synth: $(STAMP_VENV)
	@test -n "$(MODEL)" || { echo "usage: make herd-synth MODEL=dir/identified.json OUT=dir" >&2; exit 2; }
	$(PY) -m herd synth --model $(MODEL) --out $(call HERD_OUT,herd-synth) --seed $(or $(SEED),1) \
		$(if $(SAMPLES),--samples $(SAMPLES))
