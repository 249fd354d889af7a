"""``make herd-sim``: the synthetic herd of :mod:`herd.synthetic`, simulated
by (7.1) at 1 Hz and written as the readers take it.

OUT/tracks.csv       t,id,lat,lon (t from 0 s; WGS84 around the frame origin)
OUT/truth.json       the true parameters, in identified.json's schema (its
                     whiteness: of the true velocity and of the noise drawn)
OUT/summary.json     the run: agents, samples, seed, preset, and what the
                     herd did (extent, pair distances, speeds, RMS of the
                     social and environment forces and of the noise)
OUT/nmea/<id>.nmea   with --nmea: the same fixes as GGA + RMC logs, the clock
                     starting at EPOCH (9 July 2007, 11:33 UTC, the thesis's
                     ten-cow trial)
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from herd import synthetic
from herd.geodesy import Frame
from herd.model import Array, HerdModel, save
from herd.simulate import Run, simulate
from herd.tracks_write import write_csv, write_nmea_dir
from herd.whiteness import score

EPOCH = 1183980780.0   # 2007-07-09 11:33:00 UTC


def _rms(x: Array) -> float:
    return float(np.sqrt((x ** 2).sum(axis=-1).mean()))


def herd_run(agents: int, samples: int, seed: int, preset: str = "tight") -> tuple[HerdModel, Run]:
    model = synthetic.true_model(agents, seed, preset)
    p0 = synthetic.start_positions(agents, seed)
    run = simulate(model, p0, np.zeros_like(p0), samples, np.random.default_rng([seed, 2]))
    return model, run


def with_truth_whiteness(model: HerdModel, run: Run) -> HerdModel:
    """The true model with the whiteness of the true velocity and of the
    noise the run drew, per agent."""
    out = []
    for i, ag in enumerate(model.agents):
        w = {"velocity": score(run.vel[:-1, i, :]), "residual": score(run.noise[:-1, i, :])}
        out.append(replace(ag, whiteness=w))
    return model.with_agents(out)


def describe(model: HerdModel, run: Run) -> dict[str, Any]:
    P = run.pos
    m = P.shape[1]
    iu = np.triu_indices(m, 1)
    d = np.hypot(*(P[:, :, None, :] - P[:, None, :, :]).transpose(3, 0, 1, 2))[:, iu[0], iu[1]]
    r = np.hypot(P[..., 0], P[..., 1])
    ang = np.unwrap(np.arctan2(P[:, :, 1], P[:, :, 0]), axis=0)
    speed = np.hypot(run.vel[..., 0], run.vel[..., 1])
    return {
        "radius_m": {"min": float(r.min()), "mean": float(r.mean()), "max": float(r.max())},
        "laps": [float((ang[-1, i] - ang[0, i]) / (2 * np.pi)) for i in range(m)],
        "pair_distance_m": {"min": float(d.min()), "median": float(np.median(d)),
                            "max": float(d.max())},
        "speed_m_s": {"mean": float(speed.mean()), "max": float(speed.max())},
        "rms_m_s_per_step": {"social": _rms(run.social[:-1]), "environment": _rms(run.env[:-1]),
                             "noise": _rms(run.noise[:-1])},
        "social_over_environment_rms": _rms(run.social[:-1]) / _rms(run.env[:-1]),
    }


def write_run(out: Path, model: HerdModel, run: Run, nmea: bool = False) -> None:
    """tracks.csv, truth.json (and nmea/) of a simulated herd."""
    out.mkdir(parents=True, exist_ok=True)
    frame = Frame(model.lat0, model.lon0)
    lat, lon = frame.to_geodetic(run.pos)
    t: Array = np.arange(run.pos.shape[0], dtype=float) * model.dt
    write_csv(out / "tracks.csv", model.ids, t, lat, lon)
    save(with_truth_whiteness(model, run), out / "truth.json")
    if nmea:
        write_nmea_dir(out / "nmea", model.ids, EPOCH + t, lat, lon)


def write(out: Path, agents: int = 3, samples: int = 4000, seed: int = 1,
          preset: str = "tight", nmea: bool = False) -> dict[str, Any]:
    model, run = herd_run(agents, samples, seed, preset)
    write_run(out, model, run, nmea)
    summ = {"agents": agents, "samples": samples, "seed": seed, "preset": preset,
            "dt": model.dt, "frame": {"lat0": model.lat0, "lon0": model.lon0},
            "parameters": "herd/synthetic.py (herd/README.md)", "herd": describe(model, run)}
    (out / "summary.json").write_text(json.dumps(summ, indent=1) + "\n")
    return summ
