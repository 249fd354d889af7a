"""``save``: the map (environment, Voronoi cells, robots, fields of view: a
quad's circle, or its rectangle turned by its yaw) and the cost over time as
matplotlib PNGs."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ground_station.model import SwarmModel


def save(model: SwarmModel, out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    with model.lock:
        env = model.env
        robots = {rid: (r.pos, r.z if r.is_quad else None) for rid, r in model.robots.items()
                  if r.pos is not None}
        fovs = {rid: (model.fov_of(r), r.heading or 0.0) for rid, r in model.robots.items()
                if r.is_quad}
        cells = model.cells()
        cost = list(model.cost)
    paths = []
    fig, ax = plt.subplots(figsize=(6, 6))
    if env is not None:
        ex, ey = env.exterior.xy
        ax.plot(ex, ey, "k-", lw=1.5)
    for rid, cell in cells.items():
        if not cell.is_empty:
            cx, cy = cell.exterior.xy
            ax.fill(cx, cy, alpha=0.15)
            ax.plot(cx, cy, "-", color="grey", lw=0.6)
        del rid
    for rid, (pos, z) in sorted(robots.items()):
        assert pos is not None
        ax.plot(*pos, "ko", ms=4)
        ax.annotate(str(rid), pos, textcoords="offset points", xytext=(3, 3), fontsize=7)
        if z is not None:
            fov, psi = fovs[rid]
            fx, fy = fov.polygon(pos[0], pos[1], z, psi).exterior.xy
            ax.plot(fx, fy, "c-", lw=0.8)
    ax.set_aspect("equal")
    ax.set_xlabel("x East (m)")
    ax.set_ylabel("y North (m)")
    ax.set_title(f"{len(robots)} robots")
    p = out / "map.png"
    fig.savefig(p, dpi=120, bbox_inches="tight")
    plt.close(fig)
    paths.append(p)
    fig, ax = plt.subplots(figsize=(6, 3))
    if cost:
        arr = np.array(cost)
        ax.plot(arr[:, 0], arr[:, 1], "b-")
    ax.set_xlabel("control step")
    ax.set_ylabel("coverage cost H")
    p = out / "cost.png"
    fig.savefig(p, dpi=120, bbox_inches="tight")
    plt.close(fig)
    paths.append(p)
    return paths
