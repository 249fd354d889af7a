"""Degenerate inputs to the Algorithm 1 core have defined, tested results.

Each case states what the result must be from geometry alone (closed forms
where there are any) and checks the float reference agrees with the firmware.
"""

from __future__ import annotations

import ctypes as C  # noqa: N812

import numpy as np
import pytest
from shapely.geometry import Polygon

from hil.bindings.coverage_core import (
    Config,
    CoreError,
    CoverageRobot,
    Neighbour,
    Output,
    State,
    Vec,
    Work,
    load_library,
    make_config,
)
from hil.problem.coverage_params import CoverageParams, Integration, grid_basis, square
from hil.problem.qformat import FX_ONE, quantise, to_fx
from hil.reference import coverage as ref

SIDE = 2.44
S = to_fx(SIDE) / FX_ONE  # the side as the firmware holds it


def params(**kw: object) -> CoverageParams:
    mu, sig = grid_basis(SIDE, 3, 0.37)
    base = CoverageParams(env=square(SIDE), mu=mu, sigma=sig, gamma=0.05, zeta=0.1,
                          a_min=1.0, pitch=0.02)
    return CoverageParams(**{**base.__dict__, **kw}).quantised()  # type: ignore[arg-type]


def uniform_params(**kw: object) -> CoverageParams:
    """One very wide Gaussian: phi_hat is almost constant, so centroids are
    (nearly) area centroids and have closed forms."""
    base = CoverageParams(env=square(SIDE), mu=np.array([[1.22, 1.22]]), sigma=np.array([500.0]),
                          gamma=0.0, zeta=0.0, a_min=1.0, pitch=0.01)
    return CoverageParams(**{**base.__dict__, **kw}).quantised()  # type: ignore[arg-type]


def test_no_neighbours_cell_is_the_environment() -> None:
    p = uniform_params()
    r = CoverageRobot(p)
    out = r.step([0.3, 0.4], 1.0, np.zeros((0, 2)))
    assert "no_neighbours" in out.flags
    assert out.cell_area == pytest.approx(S * S, rel=1e-6)
    # centroid of a uniform square: its centre (phi_hat varies by < 1e-5 here)
    assert np.allclose(out.waypoint, [S / 2, S / 2], atol=1e-4)
    assert not out.voronoi.any()


def test_two_robots_split_the_square_in_half() -> None:
    p = uniform_params()
    r = CoverageRobot(p)
    out = r.step([0.61, 1.22], 1.0, [[1.83, 1.22]])
    assert out.cell_area == pytest.approx(S * S / 2, rel=1e-6)
    assert np.allclose(out.waypoint, [S / 4, S / 2], atol=1e-4)
    assert out.voronoi[0] and out.edge_len[0] == pytest.approx(S, abs=1e-4)


def test_neighbour_at_own_position_is_ignored() -> None:
    p = params()
    r = CoverageRobot(p)
    me = [1.0, 1.0]
    out = r.step(me, 5.0, [me, [2.0, 1.0]])
    assert "neighbour_coincident" in out.flags
    assert not out.voronoi[0] and out.voronoi[1]
    # the same as if the coincident neighbour were absent
    r2 = CoverageRobot(p)
    out2 = r2.step(me, 5.0, [[2.0, 1.0]])
    assert np.array_equal(out.waypoint, out2.waypoint)
    assert np.array_equal(out.a_hat, out2.a_hat)


def test_neighbour_outside_environment_still_clips() -> None:
    p = uniform_params()
    r = CoverageRobot(p)
    # a neighbour beyond the right edge: the bisector is x = 2.34
    out = r.step([2.04, 1.22], 1.0, [[2.64, 1.22]])
    assert "neighbour_outside" in out.flags
    assert out.cell_area == pytest.approx(S * (to_fx(2.04) + to_fx(2.64)) / 2 / FX_ONE, rel=1e-7)
    res = ref.step(p, ref.RobotState.initial(p), quantise([2.04, 1.22]), 1.0,
                   quantise([[2.64, 1.22]]))
    assert res.area == pytest.approx(out.cell_area, rel=1e-6)
    assert np.allclose(out.waypoint, res.waypoint, atol=1e-5)


def test_robot_outside_environment_goes_back_in() -> None:
    p = uniform_params()
    r = CoverageRobot(p)
    out = r.step([3.0, 1.22], 1.0, [[1.0, 1.22]])
    assert "outside_env" in out.flags
    env = Polygon(p.env)
    assert env.buffer(1e-6).contains(Polygon(out.cell).centroid)
    # its cell is the part of Q nearer to it than to the neighbour: x >= 2.0
    assert out.cell_area == pytest.approx(S * (S - 2.0), rel=1e-4)
    assert 2.0 <= out.waypoint[0] <= S


def test_robot_outside_with_empty_cell_drives_to_closest_point() -> None:
    p = uniform_params()
    r = CoverageRobot(p)
    # a neighbour sits on the edge between the robot and Q: the robot's cell is empty
    out = r.step([3.0, 1.0], 1.0, [[2.44, 1.0], [2.44, 1.5], [2.44, 0.5]])
    assert {"outside_env", "empty_cell"} <= out.flags
    assert np.allclose(out.waypoint, [S, 1.0], atol=1e-4)
    res = ref.step(p, ref.RobotState.initial(p), [3.0, 1.0], 1.0,
                   [[2.44, 1.0], [2.44, 1.5], [2.44, 0.5]])
    assert "empty_cell" in res.flags
    assert np.allclose(res.waypoint, out.waypoint, atol=1e-4)


def test_cell_with_no_grid_square_uses_area_centroid() -> None:
    # centre rule with a coarse pitch: a thin cell between two close
    # neighbours holds no lattice centre, so its mass is zero
    p = params(pitch=0.5, integration=Integration.CENTRES)
    r = CoverageRobot(p)
    me = [1.0, 1.0]
    out = r.step(me, 5.0, [[0.96, 1.0], [1.04, 1.0]])
    assert "zero_mass" in out.flags
    assert out.mass == 0.0
    cell = Polygon(out.cell)
    assert np.allclose(out.waypoint, np.asarray(cell.centroid.coords[0]), atol=1e-4)
    res = ref.step(p, ref.RobotState.initial(p), me, 5.0, [[0.96, 1.0], [1.04, 1.0]])
    assert "zero_mass" in res.flags
    assert np.allclose(res.waypoint, out.waypoint, atol=1e-4)


def test_too_many_neighbours_is_an_error_and_changes_nothing() -> None:
    p = params()
    r = CoverageRobot(p)
    before = bytes(r.state)
    with pytest.raises(CoreError, match="more than 32"):
        r.step([1.0, 1.0], 1.0, np.full((33, 2), 0.5))
    assert bytes(r.state) == before
    # and at the C level too (the binding checks first, so call directly)
    lib = load_library()
    nb = (Neighbour * 33)()
    rc = lib.cov_step(C.byref(r.cfg), C.byref(r.state), C.byref(Work()), Vec(0, 0), 0, nb, 33,
                      C.byref(Output()))
    assert rc == 12
    assert bytes(r.state) == before


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"env": np.array([[0, 0], [2, 0], [1, 0.2], [2, 2], [0, 2]], dtype=float)}, "not convex"),
        ({"env": np.array([[0, 0], [1, 1], [2, 2]], dtype=float)}, "not convex"),
        ({"sigma": np.full(9, 0.0)}, "sigma"),
        ({"sigma": np.full(9, -0.3)}, "sigma"),
        ({"pitch": 0.0}, "pitch"),
        ({"pitch": 3.0}, "pitch"),
        ({"a_min": 0.0}, "a_min"),
        ({"gamma": -0.1}, "gamma"),
        ({"forget_shift": 0}, "forget_shift"),
        ({"forget_shift": 21}, "forget_shift"),
        ({"law": 4}, "unknown learning law"),
        ({"data_weight": 4}, "unknown data weighting"),
    ],
)
def test_bad_configuration_is_rejected_with_its_reason(change: dict[str, object],
                                                       message: str) -> None:
    mu, sig = grid_basis(SIDE, 3, 0.37)
    base = CoverageParams(env=square(SIDE), mu=mu, sigma=sig, gamma=0.05, zeta=0.1, a_min=1.0,
                          pitch=0.02)
    bad = CoverageParams(**{**base.__dict__, **change})  # type: ignore[arg-type]
    with pytest.raises(CoreError, match=message):
        make_config(bad)


def test_clockwise_environment_is_accepted_and_normalised() -> None:
    p = uniform_params(env=square(SIDE)[::-1].copy())
    out = CoverageRobot(p).step([1.0, 1.0], 1.0, np.zeros((0, 2)))
    assert out.cell_area == pytest.approx(S * S, rel=1e-6)


def test_uninitialised_state_is_rejected() -> None:
    lib = load_library()
    cfg = make_config(params())
    st = State()  # never passed through cov_state_init
    rc = lib.cov_step(C.byref(cfg), C.byref(st), C.byref(Work()), Vec(0, 0), 0, None, 0,
                      C.byref(Output()))
    assert rc == 13
    bad_cfg = Config()
    assert lib.cov_state_init(C.byref(State()), C.byref(bad_cfg)) == 13


def test_a_hat_never_drops_below_a_min() -> None:
    p = params(gamma=1.0)
    r = CoverageRobot(p)
    # phi far below what a_min predicts pushes a-hat down: projection holds it
    for _ in range(20):
        out = r.step([1.22, 1.22], 0.0, [[0.5, 0.5]], [[to_fx(0.2)] * 9])
    assert np.all(out.a_hat >= 1.0)
    assert np.all(out.a_hat == pytest.approx(1.0, abs=1 / FX_ONE))
