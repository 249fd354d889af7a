"""The environment field's Gaussian network for one animal, as Sec. 7.5.1
lays it out: centres on an even grid of the given spacing containing the
animal's trajectory (the grid is centred on the track's bounding box and
reaches at least to its edges), every Gaussian of width sigma = 2/3 of the
spacing, and a Gaussian dropped when the track never comes within one sigma
of its centre.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from herd.model import Array

SPACING = 100.0      # m (sigma 67 m); suits the synthetic herd's 100 m loop (herd/README.md)
SIGMA_OF_SPACING = 2.0 / 3.0


@dataclass(frozen=True)
class Basis:
    centers: Array      # (n, 2) kept centres
    sigma: Array        # (n,)
    spacing: float
    grid_size: tuple[int, int]   # centres East x North before pruning
    dropped: int

    @property
    def size(self) -> int:
        return int(self.centers.shape[0])


def _axis(lo: float, hi: float, h: float) -> Array:
    k = max(1, math.ceil((hi - lo) / h - 1e-9)) + 1
    mid = 0.5 * (lo + hi)
    return np.asarray(mid + h * (np.arange(k) - (k - 1) / 2.0), dtype=float)


def grid_basis(track: Array, spacing: float = SPACING) -> Basis:
    """The pruned grid over track (T, 2) metres."""
    if not spacing > 0:
        raise ValueError("basis spacing must be > 0")
    track = np.asarray(track, dtype=float)
    ex = _axis(float(track[:, 0].min()), float(track[:, 0].max()), spacing)
    nx = _axis(float(track[:, 1].min()), float(track[:, 1].max()), spacing)
    grid = np.stack(np.meshgrid(ex, nx, indexing="xy"), axis=-1).reshape(-1, 2)
    sigma = SIGMA_OF_SPACING * spacing
    near, _ = cKDTree(track).query(grid)
    keep = near <= sigma
    return Basis(centers=grid[keep], sigma=np.full(int(keep.sum()), sigma), spacing=spacing,
                 grid_size=(len(ex), len(nx)), dropped=int((~keep).sum()))
