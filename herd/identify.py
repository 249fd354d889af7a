"""``make herd-id``: tracks in, identified.json, summary.json and figures out.

read (CSV or a folder of NMEA logs; bad rows reported and left out) ->
the local East-North frame (pymap3d; origin given, or the fixes' centroid)
-> the common 1 Hz clock -> per agent: the pruned Gaussian grid, Phi_i and
Y_i, Algorithm 3, the whiteness test of the velocity and of the residual,
identifiability, Algorithm 4 beside it, and the same fit without the social
term (how much the agent-to-agent term explains).
"""

from __future__ import annotations

import csv
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from herd import figures
from herd.basis import SPACING, grid_basis
from herd.geodesy import Frame, centroid_frame
from herd.identifiability import Identifiability, assess
from herd.identify_batch import MIN_RATIO, Fit, IdentifyError, agent_model, fit
from herd.identify_rls import RlsResult, rls
from herd.model import HerdModel, save
from herd.regressors import Regression, build, usable_steps
from herd.resample import MAX_GAP, Synced, synchronise
from herd.tracks import MAX_SPEED, ReadResult, TrackError
from herd.tracks_csv import read_csv
from herd.tracks_nmea import read_nmea_dir
from herd.whiteness import MAX_LAG, AutoCov, autocov, passes


@dataclass(frozen=True)
class Options:
    spacing: float = SPACING
    origin: tuple[float, float] | None = None
    dt: float = 1.0
    max_speed: float = MAX_SPEED
    max_gap: float = MAX_GAP
    min_ratio: float = MIN_RATIO
    lags: int = MAX_LAG
    rls_lambda: float = 1.0
    social: bool = True
    figures: bool = True


@dataclass(frozen=True)
class AgentResult:
    fit: Fit
    ident: Identifiability
    acov_velocity: AutoCov
    acov_residual: AutoCov
    white: dict[str, dict[str, float]]
    rls: RlsResult | None
    no_social: Fit | None


@dataclass
class Identified:
    model: HerdModel
    sync: Synced
    read: ReadResult
    agents: list[AgentResult]
    options: Options
    source: str
    summary: dict[str, Any] = field(default_factory=dict)


def read_tracks(path: Path, max_speed: float = MAX_SPEED) -> ReadResult:
    """A CSV file, or a folder of NMEA logs (one per animal)."""
    if path.is_dir():
        return read_nmea_dir(path, max_speed)
    if not path.exists():
        raise TrackError(f"{path}: no such file or folder")
    return read_csv(path, max_speed)


def _f_test(full: Fit, reduced: Fit) -> dict[str, Any]:
    """F statistic of the social term (the reduced model leaves it out)."""
    n_eq, p_full = full.reg.phi.shape
    q = p_full - reduced.reg.n_params
    dfd = n_eq - p_full
    if q <= 0 or dfd <= 0:
        return {"rss_ratio": reduced.rss / full.rss, "F": 0.0, "p_value": 1.0}
    F = ((reduced.rss - full.rss) / q) / (full.rss / dfd)
    return {"rss_ratio": reduced.rss / full.rss, "F": float(F),
            "p_value": float(stats.f.sf(F, q, dfd)), "df": [q, dfd]}


def identify_agent(sync: Synced, agent: str, opts: Options,
                   steps: np.ndarray | None = None) -> AgentResult:
    i = sync.ids.index(agent)
    ok = sync.all_valid
    basis = grid_basis(sync.pos[ok, i, :], opts.spacing)
    reg = build(sync, agent, basis, social=opts.social, steps=steps)
    f = fit(reg, opts.min_ratio)
    ident = assess(f)
    vel = reg.rows_at(reg.phi[:, 0])
    ac_v = autocov(vel, opts.lags)
    ac_r = autocov(f.residual, opts.lags)
    white = {"velocity": ac_v.inside(), "residual": ac_r.inside()}
    r = rls(reg, opts.rls_lambda, "batch") if opts.rls_lambda > 0 else None
    reduced = None
    if opts.social:
        reduced = fit(build(sync, agent, basis, social=False, steps=steps), opts.min_ratio)
    return AgentResult(fit=f, ident=ident, acov_velocity=ac_v, acov_residual=ac_r, white=white,
                       rls=r, no_social=reduced)


def identify(read: ReadResult, opts: Options, source: str = "") -> Identified:
    if len(read.tracks) < 2:
        raise TrackError(f"{source}: good fixes of {len(read.tracks)} animal(s); the model needs"
                         f" at least 2")
    if opts.origin is not None:
        frame = Frame(*opts.origin)
    else:
        lat = np.concatenate([t.lat for t in read.tracks.values()])
        lon = np.concatenate([t.lon for t in read.tracks.values()])
        frame = centroid_frame(lat, lon)
    sync = synchronise(read.tracks, frame, opts.dt, opts.max_gap)
    steps = usable_steps(sync)
    if len(steps) == 0:
        raise IdentifyError("no step has three valid samples of every animal")
    results = [identify_agent(sync, a, opts, steps) for a in sync.ids]
    agents = [agent_model(r.fit, r.white) for r in results]
    model = HerdModel(dt=sync.dt, lat0=frame.lat0, lon0=frame.lon0, agents=tuple(agents))
    out = Identified(model=model, sync=sync, read=read, agents=results, options=opts,
                     source=source)
    out.summary = summary(out)
    return out


def _rls_report(r: AgentResult, lam: float) -> dict[str, Any] | None:
    if r.rls is None:
        return None
    scaled_b = r.fit.theta * r.fit.scale      # parameters of unit-length columns
    scaled_r = r.rls.theta * r.fit.scale
    diff = float(np.abs(scaled_r - scaled_b).max() / max(np.abs(scaled_b).max(), 1e-300))
    pb = r.fit.reg.phi @ r.fit.theta
    pr = r.fit.reg.phi @ r.rls.theta
    fdiff = float(np.abs(pr - pb).max() / max(np.abs(pb).max(), 1e-300))
    return {"lambda": lam, "init_steps": r.rls.start, "a": float(r.rls.theta[0]),
            "max_param_diff_vs_batch": diff, "max_prediction_diff_vs_batch": fdiff}


def summary(res: Identified) -> dict[str, Any]:
    rd = res.read
    sync = res.sync
    opts = res.options
    steps = res.agents[0].fit.reg.steps
    per_agent: dict[str, Any] = {}
    for r in res.agents:
        reg: Regression = r.fit.reg
        b = reg.basis
        entry: dict[str, Any] = {
            "parameters": reg.n_params,
            "basis": {"grid": list(b.grid_size), "kept": b.size, "dropped": b.dropped},
            "a": float(r.fit.theta[0]),
            "a_se": float(math.sqrt(r.fit.cov_theta[0, 0])),
            **r.ident.as_json(),
            "whiteness": r.white,
            "residual_white": passes(r.white["residual"]),
            "velocity_white": passes(r.white["velocity"]),
            "rls": _rls_report(r, opts.rls_lambda),
        }
        if r.no_social is not None:
            entry["without_social_term"] = _f_test(r.fit, r.no_social)
        per_agent[reg.agent] = entry
    split_ok = [a for a, e in per_agent.items() if e["split_identifiable"]]
    n_ag = len(per_agent)
    if not opts.social:
        overall = "no social term fitted: the whole force is the environment field"
    elif len(split_ok) == n_ag:
        overall = "social / environment split identifiable for every agent"
    elif split_ok:
        overall = (f"social / environment split identifiable for agents {split_ok} only; for"
                   f" the others only the whole force is")
    else:
        overall = ("social / environment split not identifiable for any agent: the whole"
                   " deterministic force is, its parts are not (see each agent's verdict)")
    return {
        "source": res.source,
        "rows_read": rd.rows_read,
        "bad_rows": {"total": len(rd.bad), "by_reason": rd.bad_by_reason(),
                     "listed_in": "bad_rows.csv"},
        "ignored": dict(rd.ignored),
        "notes": list(rd.notes),
        "fixes_accepted": {a: len(t.t) for a, t in rd.tracks.items()},
        "frame": {"lat0": sync.frame.lat0, "lon0": sync.frame.lon0,
                  "origin": "given" if opts.origin is not None else "centroid of the fixes",
                  "axes": "East, North (m), ENU tangent plane at the origin (pymap3d)"},
        "clock": {"t0": float(sync.t[0]), "t1": float(sync.t[-1]), "dt": sync.dt,
                  "samples": len(sync.t),
                  "invalid_samples": {a: int((~sync.valid[:, k]).sum())
                                      for k, a in enumerate(sync.ids)},
                  "max_gap_s": opts.max_gap},
        "samples_used": len(steps),
        "equations_per_agent": int(2 * len(steps)),
        "basis": {"spacing_m": opts.spacing, "sigma_m": 2.0 * opts.spacing / 3.0},
        "whiteness": {"lags": opts.lags, "interval": 0.90, "pass_percent": 80.0},
        "agents": per_agent,
        "identifiability": {"split_identifiable_agents": split_ok, "verdict": overall},
    }


def write(res: Identified, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    save(res.model, out / "identified.json")
    (out / "summary.json").write_text(json.dumps(_plain(res.summary), indent=1) + "\n")
    with (out / "bad_rows.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["file", "line", "reason", "detail"])
        for b in res.read.bad:
            w.writerow([b.file, b.line, b.reason, b.detail])
    sync = res.sync
    with (out / "tracks_enu.csv").open("w") as fh:
        fh.write("t,id,e,n,valid\n")
        for k in range(len(sync.t)):
            for i, a in enumerate(sync.ids):
                e, n = sync.pos[k, i]
                fh.write(f"{sync.t[k]:.3f},{a},{e:.4f},{n:.4f},{int(sync.valid[k, i])}\n")
    if res.options.figures:
        write_figures(res, out)


def write_figures(res: Identified, out: Path) -> None:
    ranges = {r.fit.reg.agent: {c.other: (c.d_lo, c.d_hi) for c in r.ident.curves}
              for r in res.agents}
    figures.force_curves(res.model, ranges, out / "force_curves.png")
    ok = res.sync.all_valid
    figures.vector_fields(res.model, res.sync.pos[ok], out / "vector_fields.png")
    for r in res.agents:
        figures.autocovariances(r.fit.reg.agent, r.acov_velocity, r.acov_residual, r.white,
                                out / f"autocov_{r.fit.reg.agent}.png")
    rl = [r for r in res.agents if r.rls is not None]
    if rl:
        figures.rls_history([r.fit.reg.agent for r in rl],
                            [res.sync.t[r.fit.reg.steps] for r in rl],
                            [r.rls.history[:, 0] for r in rl if r.rls is not None],
                            [float(r.fit.theta[0]) for r in rl], res.options.rls_lambda,
                            out / "rls_a.png")


def _plain(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if isinstance(v, np.ndarray):
        return _plain(v.tolist())
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, float | np.floating):
        f = float(v)
        return f if math.isfinite(f) else None
    if isinstance(v, np.bool_):
        return bool(v)
    return v


def report_bad_rows(read: ReadResult, limit: int = 20) -> None:
    """Every bad row to stderr (the first ``limit``, then the count)."""
    for b in read.bad[:limit]:
        print(f"herd-id: {b}", file=sys.stderr)
    if len(read.bad) > limit:
        print(f"herd-id: ... {len(read.bad) - limit} more bad rows (all in bad_rows.csv)",
              file=sys.stderr)
    for note in read.notes:
        print(f"herd-id: note: {note}", file=sys.stderr)


def run(data: Path, out: Path, opts: Options) -> Identified:
    read = read_tracks(data, opts.max_speed)
    report_bad_rows(read)
    res = identify(read, opts, str(data))
    write(res, out)
    return res
