"""Algorithm 5 (Sec. 7.6): agents driven by the identified model.

The model is (7.1) with each agent's identified a_i, theta1, theta2, field
and noise covariance Q_i (the residual's, Sec. 7.3.3); the agents start
from the animals' first positions and velocities on the common clock
(``tracks_enu.csv``, written by ``make herd-id`` beside identified.json)
and run for as many samples as the tracks have, or SAMPLES.  Written to OUT:

synthetic_tracks.csv   t,id,lat,lon (the readers' format, so it can be
                       identified in turn)
synth_tracks.png       Fig. 7-11: synthetic herd beside the tracks
synth_stats.png        Fig. 7-12: mean and spread of each animal's distance to
                       the others and of its speed, tracks against synthetic
summary.json           seed, samples, start, and those statistics
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from herd import figures
from herd.geodesy import Frame
from herd.model import Array, HerdModel, ModelError, load
from herd.simulate import Run, simulate
from herd.tracks_write import write_csv


class SynthError(ValueError):
    """The model and its tracks do not fit together."""


def read_enu(path: Path, ids: tuple[str, ...]) -> tuple[Array, Array]:
    """tracks_enu.csv: t (T,) and positions (T, m, 2) of the valid samples,
    in the model's ids order."""
    rows: dict[float, dict[str, tuple[float, float]]] = {}
    with path.open(newline="") as fh:
        for r in csv.DictReader(fh):
            if r.get("valid", "1") != "1":
                continue
            rows.setdefault(float(r["t"]), {})[r["id"]] = (float(r["e"]), float(r["n"]))
    t = sorted(k for k, v in rows.items() if all(a in v for a in ids))
    if len(t) < 2:
        raise SynthError(f"{path}: fewer than 2 samples with every agent of the model")
    pos = np.array([[rows[k][a] for a in ids] for k in t])
    return np.array(t), pos


def statistics(pos: Array, dt: float) -> dict[str, Array]:
    """Per animal: mean and standard deviation of its mean distance to the
    others and of its speed (Fig. 7-12)."""
    m = pos.shape[1]
    d = np.hypot(*(pos[:, :, None, :] - pos[:, None, :, :]).transpose(3, 0, 1, 2))
    mean_to_others = d.sum(axis=2) / (m - 1)
    v = np.diff(pos, axis=0) / dt
    speed = np.hypot(v[..., 0], v[..., 1])
    return {"distance_mean": mean_to_others.mean(axis=0),
            "distance_std": mean_to_others.std(axis=0),
            "speed_mean": speed.mean(axis=0), "speed_std": speed.std(axis=0)}


def synthesize(model: HerdModel, start: Array, samples: int, seed: int) -> Run:
    """Algorithm 5 from the first two samples of ``start`` (2+, m, 2)."""
    v0 = (start[1] - start[0]) / model.dt
    return simulate(model, start[0], v0, samples, np.random.default_rng(seed))


def run(model_path: Path, out: Path, seed: int = 1, samples: int | None = None,
        tracks: Path | None = None) -> dict[str, Any]:
    try:
        model = load(model_path)
    except OSError as e:
        raise ModelError(f"{model_path}: {e.strerror}") from None
    tracks = tracks or model_path.parent / "tracks_enu.csv"
    if not tracks.exists():
        raise SynthError(f"{tracks}: not found (make herd-id writes it beside identified.json;"
                         f" or give --tracks)")
    t, real = read_enu(tracks, model.ids)
    n = samples if samples is not None else len(t)
    if n < 2:
        raise SynthError("SAMPLES must be >= 2")
    sim = synthesize(model, real, n, seed)
    out.mkdir(parents=True, exist_ok=True)
    frame = Frame(model.lat0, model.lon0)
    lat, lon = frame.to_geodetic(sim.pos)
    write_csv(out / "synthetic_tracks.csv", model.ids, t[0] + model.dt * np.arange(n), lat, lon)
    figures.synth_tracks(model.ids, real, sim.pos, out / "synth_tracks.png")
    st = {"real": statistics(real, model.dt), "synthetic": statistics(sim.pos, model.dt)}
    figures.synth_statistics(model.ids, st, out / "synth_stats.png")
    summ = {
        "model": str(model_path), "tracks": str(tracks), "seed": seed, "samples": n,
        "start": {a: {"p": real[0, i].tolist(), "v": ((real[1, i] - real[0, i]) / model.dt)
                      .tolist()} for i, a in enumerate(model.ids)},
        "statistics": {src: {k: dict(zip(model.ids, v.tolist(), strict=True))
                             for k, v in s.items()} for src, s in st.items()},
        "finite": bool(np.isfinite(sim.pos).all()),
    }
    (out / "summary.json").write_text(json.dumps(summ, indent=1) + "\n")
    return summ
