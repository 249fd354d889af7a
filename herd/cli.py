"""``python -m herd sim|id|synth`` (make herd-sim, herd-id, herd-synth)."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from herd import identify, sim, synth
from herd.basis import SPACING
from herd.identify_batch import MIN_RATIO, IdentifyError
from herd.model import ModelError
from herd.resample import MAX_GAP
from herd.synthetic import PRESETS
from herd.tracks import MAX_SPEED, TrackError
from herd.whiteness import MAX_LAG


def _origin(s: str) -> tuple[float, float]:
    try:
        lat, lon = (float(x) for x in s.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--origin wants LAT,LON in degrees, not {s!r}") from None
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise argparse.ArgumentTypeError(f"--origin {s}: out of range")
    return lat, lon


def _positive(s: str) -> float:
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {s!r}") from None
    if not v > 0:
        raise argparse.ArgumentTypeError(f"{s}: must be > 0")
    return v


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m herd", description=__doc__)
    sub = p.add_subparsers(dest="cmd", required=True)

    s = sub.add_parser("sim", help="simulate the synthetic herd (make herd-sim)")
    s.add_argument("--out", type=Path, required=True)
    s.add_argument("--agents", type=int, default=3)
    s.add_argument("--samples", type=int, default=4000)
    s.add_argument("--seed", type=int, default=1)
    s.add_argument("--preset", choices=sorted(PRESETS), default="tight")
    s.add_argument("--nmea", action="store_true", help="also write OUT/nmea/<id>.nmea")

    i = sub.add_parser("id", help="identify the herd model from tracks (make herd-id)")
    i.add_argument("--data", type=Path, required=True, help="CSV t,id,lat,lon or NMEA folder")
    i.add_argument("--out", type=Path, required=True)
    i.add_argument("--spacing", type=_positive, default=SPACING,
                   help=f"Gaussian grid spacing, m (default {SPACING:g}; sigma = 2/3 of it)")
    i.add_argument("--origin", type=_origin, default=None,
                   help="frame origin LAT,LON (default: centroid of the fixes)")
    i.add_argument("--max-speed", type=_positive, default=MAX_SPEED,
                   help=f"fastest credible animal, m/s (default {MAX_SPEED:g})")
    i.add_argument("--max-gap", type=_positive, default=MAX_GAP,
                   help=f"longest outage interpolated across, s (default {MAX_GAP:g})")
    i.add_argument("--min-ratio", type=_positive, default=MIN_RATIO,
                   help=f"equations per parameter at least (default {MIN_RATIO:g})")
    i.add_argument("--lags", type=int, default=MAX_LAG, help="whiteness test lags")
    i.add_argument("--rls-lambda", type=float, default=1.0,
                   help="Algorithm 4's forgetting factor (0: do not run it)")
    i.add_argument("--no-social", action="store_true", help="leave the agent-to-agent term out")
    i.add_argument("--no-figures", action="store_true")

    y = sub.add_parser("synth", help="Algorithm 5 on an identified model (make herd-synth)")
    y.add_argument("--model", type=Path, required=True)
    y.add_argument("--out", type=Path, required=True)
    y.add_argument("--seed", type=int, default=1)
    y.add_argument("--samples", type=int, default=None)
    y.add_argument("--tracks", type=Path, default=None,
                   help="tracks_enu.csv (default: beside the model)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    t0 = time.monotonic()
    try:
        if args.cmd == "sim":
            if args.agents < 2 or args.samples < 3:
                raise ValueError("need AGENTS >= 2 and SAMPLES >= 3")
            summ = sim.write(args.out, args.agents, args.samples, args.seed, args.preset,
                             args.nmea)
            h = summ["herd"]
            print(f"herd-sim: {args.agents} animals x {args.samples} samples (seed {args.seed},"
                  f" {args.preset}) -> {args.out}/tracks.csv, truth.json; pair distances"
                  f" {h['pair_distance_m']['min']:.1f}-{h['pair_distance_m']['max']:.0f} m,"
                  f" social/environment RMS {h['social_over_environment_rms']:.2f}")
        elif args.cmd == "id":
            opts = identify.Options(spacing=args.spacing, origin=args.origin,
                                    max_speed=args.max_speed, max_gap=args.max_gap,
                                    min_ratio=args.min_ratio, lags=args.lags,
                                    rls_lambda=args.rls_lambda, social=not args.no_social,
                                    figures=not args.no_figures)
            res = identify.run(args.data, args.out, opts)
            s = res.summary
            print(f"herd-id: {s['rows_read']} rows, {s['bad_rows']['total']} bad"
                  f" {dict((k, v) for k, v in s['bad_rows']['by_reason'].items() if v)},"
                  f" {len(res.model.agents)} agents x {s['samples_used']} steps -> {args.out}")
            for a, e in s["agents"].items():
                w = e["whiteness"]
                print(f"  {a}: a = {e['a']:.4f}  cond(PhiTPhi) {e['cond_PhiTPhi']:.3g}"
                      f" (scaled {e['cond_PhiTPhi_scaled_columns']:.3g})  residual inside"
                      f" {min(w['residual'].values()):.0f}-{max(w['residual'].values()):.0f} %,"
                      f" velocity {min(w['velocity'].values()):.0f}-"
                      f"{max(w['velocity'].values()):.0f} %")
                print(f"     {e['verdict']}")
            print(f"  {s['identifiability']['verdict']}")
        else:
            summ = synth.run(args.model, args.out, args.seed, args.samples, args.tracks)
            print(f"herd-synth: {len(summ['start'])} agents x {summ['samples']} samples"
                  f" (seed {args.seed}) -> {args.out}")
    except (TrackError, IdentifyError, ModelError, synth.SynthError, ValueError) as e:
        print(f"herd {args.cmd}: error: {e}", file=sys.stderr)
        return 2
    print(f"  ({time.monotonic() - t0:.1f} s)")
    return 0
