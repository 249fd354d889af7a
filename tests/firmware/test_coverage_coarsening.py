"""Grid coarsening (covctl/coverage.h, COV_GRID_MAX): a cell spanning more
than COV_GRID_MAX squares of the pitch is summed at 2h, 4h, ... on the
lattice anchored at the environment's corner.  On an arena large enough to
force it, the firmware's step is compared with the float64 reference run at
the coarsened pitch directly (no coarsening of its own to agree with), and
with the reference's own coarsening.  Measured over the 14 robot steps:
waypoint within 8.4e-6 m, a-hat within 6.0e-6 relative of the reference at
the coarse pitch (the equivalence tolerances apply)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hil.bindings.coverage_core import CoverageRobot
from hil.problem.coverage_params import CoverageParams, Integration, grid_basis, square
from hil.problem.qformat import FX_ONE, quantise, to_fx
from hil.reference import coverage as ref
from tests.support.coverage_tolerances import AHAT_ABS, AHAT_REL, AREA_REL, CENTROID_TOL_M

GRID_MAX = 256  # COV_GRID_MAX, the build's default (covctl/coverage.h)
PITCH = 0.01


def _params(side: float, integration: Integration) -> CoverageParams:
    mu, sig = grid_basis(side, 3, 0.4 * side / 3)
    return CoverageParams(env=square(side), mu=mu, sigma=sig, gamma=1.0, zeta=0.1, a_min=1.0,
                          pitch=PITCH, integration=integration).quantised()


# (arena side, robots' positions, the pitch factor the largest cell needs):
# one robot alone has the whole arena as its cell, 6.4 m = 640 squares at
# 1 cm -> 4 h (160 squares); two robots split a 3 m arena into 1.5 x 3 m cells
# (300 rows -> 2 h); four in a 9 m arena, 4.5 m cells (450 -> 2 h).
LAYOUTS = [
    (6.4, [[2.1, 3.3]], 4),
    (3.0, [[0.9, 1.4], [2.2, 1.6]], 2),
    (9.0, [[2.0, 2.5], [6.8, 2.1], [2.4, 7.1], [6.6, 6.9]], 2),
]


@pytest.mark.parametrize("integration", list(Integration))
@pytest.mark.parametrize(("side", "robots", "factor"), LAYOUTS)
def test_coarsened_cell_matches_the_reference_at_the_coarse_pitch(
        side: float, robots: list[list[float]], factor: int, integration: Integration,
        monkeypatch: pytest.MonkeyPatch) -> None:
    p = _params(side, integration)
    pos_all = quantise(np.array(robots))
    a_true = np.linspace(5.0, 60.0, p.m)
    coarse = replace(p, pitch=p.pitch * factor)  # the reference at the pitch the core must use
    compared = 0
    for i in range(pos_all.shape[0]):
        pos = pos_all[i]
        others = np.delete(pos_all, i, axis=0)
        nb_fx = [[to_fx(a) for a in a_true] for _ in range(others.shape[0])]
        nb_ref = [np.array(v, dtype=np.float64) / FX_ONE for v in nb_fx]
        phi = to_fx(float(ref.phi_hat(p, a_true, pos)[0])) / FX_ONE
        out = CoverageRobot(p).step(pos, phi, others, nb_fx)
        own = ref.step(p, ref.RobotState.initial(p), pos, phi, others, nb_ref)
        res = ref.step(coarse, ref.RobotState.initial(coarse), pos, phi, others, nb_ref)
        # coarsening happened, to the pitch the cell needs, and only then
        assert "grid_coarsened" in out.flags, out.flags
        assert out.pitch_used == pytest.approx(factor * p.pitch, abs=0.5 / FX_ONE)
        assert own.sums.pitch_used == pytest.approx(factor * p.pitch)  # the reference agrees
        assert "grid_coarsened" not in res.sums.flags
        assert 0 < out.grid_squares == res.sums.grid_squares
        span = (out.cell.max(axis=0) - out.cell.min(axis=0)) / p.pitch
        assert span.max() > GRID_MAX >= span.max() / factor - 1  # why coarsened, and how far
        dc = float(np.hypot(*(out.waypoint - res.waypoint)))
        rel_area = abs(out.cell_area - res.area) / res.area
        assert dc <= CENTROID_TOL_M, f"robot {i}: waypoint off by {dc:.3g} m"
        err = np.abs(out.a_hat - res.a_hat)
        rel = err / np.abs(res.a_hat)
        assert np.all((rel <= AHAT_REL) | (err <= AHAT_ABS)), (out.a_hat, res.a_hat)
        assert rel_area <= AREA_REL, f"robot {i}: area off by {rel_area:.3g}"
        assert np.array_equal(own.waypoint, res.waypoint)
        # the square count tells the pitches apart (the waypoint of a smooth
        # phi hardly moves with the pitch): at the fine pitch (the reference
        # with no grid limit) about factor^2 as many squares
        with monkeypatch.context() as m:
            m.setattr(ref, "GRID_MAX", 1 << 20)
            fine = ref.step(p, ref.RobotState.initial(p), pos, phi, others, nb_ref)
        assert "grid_coarsened" not in fine.sums.flags
        assert fine.sums.grid_squares > (factor**2 - 1) * out.grid_squares
        compared += 1
    assert compared == len(robots)


def test_a_cell_within_the_grid_is_not_coarsened() -> None:
    """The control: the same robot in a 2.5 m arena (250 squares) keeps the pitch."""
    p = _params(2.5, Integration.STRIPS)
    pos = quantise(np.array([1.1, 1.3]))
    phi = to_fx(float(ref.phi_hat(p, np.full(p.m, 10.0), pos)[0])) / FX_ONE
    out = CoverageRobot(p).step(pos, phi, np.zeros((0, 2)), [])
    assert "grid_coarsened" not in out.flags
    assert out.pitch_used == pytest.approx(p.pitch, abs=0.5 / FX_ONE)
