"""Run directories: summary.json per the run-record contract, plus time series.

Contract (docs in README, "Run records"):

    scenario, algorithm ("coverage" | "camera" | "halpha"), seed, steps, sim_time_s,
    environment: {polygons: [[[x, y], ...], ...]},
    sensory: {centers, sigma, a}      (true phi, when known)
    basis:   {centers, sigma}         (coverage)
    camera:  {a, b, theta, w}         (camera, SI units)
    controller: {law, alpha, ...}     (halpha: Chapter 3's family)
    robots:  [{id, alive, final_pose, final_a_hat}]
    metrics: {...}   reference_check: {..., passed}   links: {...}
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

REQUIRED = ("scenario", "algorithm", "seed", "steps", "sim_time_s", "environment", "robots",
            "metrics", "reference_check", "links")


class RecordError(ValueError):
    """A summary does not follow the run-record contract."""


def _plain(v: Any) -> Any:
    """JSON-ready copy: numpy arrays and scalars to lists and Python numbers;
    non-finite floats to None (JSON has no NaN)."""
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if isinstance(v, np.ndarray):
        return _plain(v.tolist())
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.floating | float):
        f = float(v)
        return f if math.isfinite(f) else None
    if isinstance(v, np.bool_):
        return bool(v)
    return v


def validate(summary: dict[str, Any]) -> None:
    """Raise RecordError naming the first missing or malformed field."""
    for key in REQUIRED:
        if key not in summary:
            raise RecordError(f"summary.json: missing field '{key}'")
    if summary["algorithm"] not in ("coverage", "camera", "halpha"):
        raise RecordError("summary.json: 'algorithm' must be 'coverage', 'camera' or 'halpha'")
    polys = summary["environment"].get("polygons")
    if not isinstance(polys, list) or not polys:
        raise RecordError("summary.json: 'environment.polygons' must be a non-empty list")
    if summary["algorithm"] == "coverage" and "basis" not in summary:
        raise RecordError("summary.json: coverage runs need 'basis'")
    if summary["algorithm"] == "halpha" and not {"law", "alpha"} <= set(
            summary.get("controller") or {}):
        raise RecordError("summary.json: halpha runs need 'controller' with 'law' and 'alpha'")
    if summary["algorithm"] == "camera" and "camera" not in summary:
        raise RecordError("summary.json: camera runs need 'camera'")
    if summary["algorithm"] == "camera":
        fov = summary["camera"].get("fov", "circle")
        if fov not in ("circle", "rect"):
            raise RecordError("summary.json: 'camera.fov' must be 'circle' or 'rect'")
        angles = ("theta",) if fov == "circle" else ("theta1", "theta2")
        for key in ("a", "b", *angles, "w"):
            v = summary["camera"].get(key)
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise RecordError(f"summary.json: 'camera.{key}' must be a number (SI units)")
        for r in summary["robots"]:
            pose = r.get("final_pose")
            if not isinstance(pose, list) or len(pose) != 4:
                raise RecordError(f"summary.json: robot {r.get('id')}: camera runs need "
                                  "'final_pose' as [x, y, z, yaw]")
    for r in summary["robots"]:
        for key in ("id", "alive", "final_pose"):
            if key not in r:
                raise RecordError(f"summary.json: robot entry missing '{key}'")
    if "passed" not in summary["reference_check"]:
        raise RecordError("summary.json: 'reference_check.passed' missing")


def write_summary(outdir: Path, summary: dict[str, Any]) -> Path:
    """Validate and write ``outdir/summary.json``."""
    data = _plain(summary)
    validate(data)
    outdir.mkdir(parents=True, exist_ok=True)
    path = outdir / "summary.json"
    path.write_text(json.dumps(data, indent=2) + "\n")
    return path


def write_csv(path: Path, columns: dict[str, np.ndarray]) -> Path:
    """A plain CSV of equal-length columns (header row first)."""
    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], dtype=np.float64) for n in names])
    np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.9g")
    return path
