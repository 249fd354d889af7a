"""The Gaussian grid of Sec. 7.5.1: even grid over the track, sigma = 2/3 of
the spacing, a Gaussian dropped when the track never comes within sigma."""

from __future__ import annotations

import numpy as np

from herd.basis import grid_basis


def test_grid_sigma_and_pruning() -> None:
    # An L-shaped walk: East along n = 0, then North along e = 300.
    e = np.r_[np.linspace(0, 300, 301), np.full(300, 300.0)]
    n = np.r_[np.zeros(301), np.linspace(1, 300, 300)]
    b = grid_basis(np.stack([e, n], 1), 100.0)
    assert b.grid_size == (4, 4)
    assert np.allclose(b.sigma, 200.0 / 3.0)
    track = np.stack([e, n], 1)
    near = np.min(np.linalg.norm(b.centers[:, None, :] - track[None], axis=2), axis=1)
    assert np.all(near <= b.sigma)
    # the grid's other centres are all farther than sigma from the track
    assert b.size + b.dropped == 16
    assert b.size == 7 and b.dropped == 9
    spacing = np.diff(np.unique(b.centers[:, 0]))
    assert np.allclose(spacing, 100.0)


def test_grid_contains_the_track() -> None:
    pts = np.random.default_rng(0).uniform([-130, 20], [170, 95], (500, 2))
    b = grid_basis(pts, 50.0)
    c = b.centers
    assert c[:, 0].min() <= pts[:, 0].min() and c[:, 0].max() >= pts[:, 0].max()
    assert c[:, 1].min() <= pts[:, 1].min() and c[:, 1].max() >= pts[:, 1].max()
