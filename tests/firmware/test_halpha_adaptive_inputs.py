"""covctl/halpha_adaptive.h's input validation through the binding: every
error code of the step, each leaving the state and the output as they were;
the data window (omega = 0 leaves Lambda and lambda alone); a robot with no
neighbour in range (no consensus, flag no_neighbours)."""

from __future__ import annotations

import ctypes as C  # noqa: N812

import numpy as np
import pytest

from hil.bindings.coverage_core import Vec
from hil.bindings.halpha_adaptive import HAlphaAdaptiveRobot
from hil.bindings.halpha_core import HAlphaLaw, HAlphaRobot
from hil.problem.coverage_params import MAX_NEIGHBOURS, CoverageParams, square
from hil.problem.qformat import quantise
from tests.firmware.build_helpers import build_host

PARAMS = CoverageParams(env=square(1.0), mu=np.array([[0.2, 0.2], [0.8, 0.8]]),
                        sigma=np.array([0.2, 0.2]), gamma=0.5, zeta=0.0, a_min=0.01,
                        pitch=1 / 25).quantised()
ROBOTS = quantise(np.random.default_rng(5).uniform(0.05, 0.95, size=(6, 2)))
GAINS = {"k": 3.0, "gain": 100.0, "gamma": 10.0, "zeta": 0.01, "a_min": 0.01, "dt": 0.01}


@pytest.fixture(scope="module", autouse=True)
def _lib() -> None:
    build_host()


def robot(window: int = 0, range_m: float = 2.0) -> HAlphaAdaptiveRobot:
    g = GAINS
    return HAlphaAdaptiveRobot(PARAMS, alpha=-1.0, range_m=range_m, window=window, k=g["k"],
                               gain=g["gain"], gamma=g["gamma"], zeta=g["zeta"],
                               a_min=g["a_min"], dt=g["dt"])


def call(r: HAlphaAdaptiveRobot, pos: tuple[float, float] = (0.5, 0.5), n_nb: int = 0,
         **given: object) -> int:
    """halpha_adapt_step with the robot's own arguments except those
    ``given`` (None: a NULL pointer)."""
    own = {"ac": C.byref(r.cfg), "hc": C.byref(r.core.cfg), "cov": C.byref(r.cov),
           "work": C.byref(r.core.work), "st": C.byref(r.st),
           "grad": (C.c_int64 * 2)(1 << 20, -(1 << 20)), "nb": r._nb, "out": C.byref(r.out)}
    arg = {k: given.get(k, v) for k, v in own.items()}
    return int(r.lib.halpha_adapt_step(
        arg["ac"], arg["hc"], arg["cov"], arg["work"], arg["st"],
        Vec(round(pos[0] * 65536), round(pos[1] * 65536)), arg["grad"], arg["nb"], n_nb,
        arg["out"]))


def test_step_errors_leave_state_and_output_unchanged() -> None:
    r = robot()
    r.step(ROBOTS[0], [0.1, -0.1], ROBOTS[1:], np.ones((5, 2)))  # a state and an output
    before = bytes(r.st), bytes(r.out)
    potential = HAlphaRobot(None, law=HAlphaLaw.POTENTIAL, lib=r.lib)
    bad_state = type(r.st)()
    cases: list[tuple[int, dict[str, object]]] = [
        (1, {"ac": None}), (1, {"grad": None}), (1, {"out": None}), (1, {"work": None}),
        (1, {"nb": None, "n_nb": 2}), (1, {"cov": None}),
        (9, {"st": C.byref(bad_state)}),
        (3, {"hc": C.byref(potential.cfg)}),
        (10, {"n_nb": MAX_NEIGHBOURS + 1}),
        (11, {"pos": (400.0, 0.5)}),
    ]
    for rc, kw in cases:
        assert call(r, **kw) == rc, (rc, kw)  # type: ignore[arg-type]
        assert (bytes(r.st), bytes(r.out)) == before, (rc, kw)
    assert call(r) == 0  # the robot's own arguments: a step
    assert bytes(r.st) != before[0]


def test_window_stops_the_data() -> None:
    r = robot(window=3)
    lams = []
    for _ in range(5):
        s = r.step(ROBOTS[0], [0.1, -0.1], ROBOTS[1:], np.ones((5, 2)))
        lams.append((r.state()[1].copy(), s.omega))
    assert [w for _, w in lams] == [1.0, 1.0, 1.0, 0.0, 0.0]
    assert not np.array_equal(lams[1][0], lams[2][0])
    assert np.array_equal(lams[2][0], lams[3][0]) and np.array_equal(lams[3][0], lams[4][0])


def test_no_neighbour_in_range() -> None:
    r = robot(range_m=0.01)
    s = r.step(ROBOTS[0], [0.1, -0.1], ROBOTS[1:], np.ones((5, 2)))
    assert "no_neighbours" in s.flags and s.n_consensus == 0 and not s.used.any()
    assert s.kappa.any()  # kappa_i alone (g_alpha over the robot itself)
