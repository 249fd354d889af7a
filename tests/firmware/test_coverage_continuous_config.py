"""cov_config_init's checks of the continuous mode and the cell grid: every
new field is validated with its own named error, the discrete mode's checks
are as before, and a core built without the continuous mode (the SwarmBot
node's, -DCOV_WITH_CONTINUOUS=0) refuses it and the cell grid by name."""

from __future__ import annotations

import re
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from hil.bindings.coverage_core import ERROR_NAMES, CoreError, CoverageRobot
from hil.problem.coverage_params import CoverageParams, Law, Mode, Weighting, grid_basis, square
from hil.reference.coverage_exact import thesis_4_8
from tests.firmware.build_helpers import TESTS_FIRMWARE, compile_program, firmware_sources, run

COV_ERR_LAW = 16
COV_ERR_GAIN = 8
COV_ERR_MODE = 18
COV_ERR_DT = 19
COV_ERR_K_GAIN = 20
COV_ERR_CELL_GRID = 21
COV_ERR_CONT_RANGE = 22


def _ch4(**kw: Any) -> CoverageParams:
    return replace(thesis_4_8(True).params, **kw)


def _discrete(**kw: Any) -> CoverageParams:
    mu, sigma = grid_basis(1.0, 3, 0.18)
    base = CoverageParams(env=square(1.0), mu=mu, sigma=sigma, gamma=0.5, zeta=0.5, a_min=0.1,
                          pitch=0.01)
    return replace(base, **kw)


def _rejects(params: CoverageParams, code: int) -> None:
    with pytest.raises(CoreError, match=re.escape(ERROR_NAMES[code])):
        CoverageRobot(params)


def test_the_thesis_settings_are_accepted() -> None:
    CoverageRobot(_ch4())
    CoverageRobot(_ch4(gamma=300.0, zeta=0.0))
    # the limits themselves
    CoverageRobot(_ch4(dt=1.0, k_gain=256.0, gamma=4096.0, cell_grid=16, forget_shift=1))
    CoverageRobot(_ch4(cell_grid=2))
    CoverageRobot(_ch4(cell_grid=0))  # the pitch lattice
    CoverageRobot(_discrete(cell_grid=7))  # the cell grid in the discrete mode


@pytest.mark.parametrize("mode", [2, 3, 255])
def test_mode(mode: int) -> None:
    _rejects(_ch4(mode=mode), COV_ERR_MODE)


@pytest.mark.parametrize("dt", [0.0, -0.01, 1.0 + 2.0**-16, 2.0, 1e-6])
def test_dt(dt: float) -> None:
    # 1e-6 s is below half an LSB of Q16.16: it rounds to 0
    _rejects(_ch4(dt=dt), COV_ERR_DT)


def test_dt_and_k_gain_are_ignored_in_the_discrete_mode() -> None:
    CoverageRobot(_discrete(dt=0.0, k_gain=0.0))
    CoverageRobot(_discrete(dt=-5.0, k_gain=-5.0))


@pytest.mark.parametrize("k_gain", [0.0, -3.0, 256.0 + 2.0**-16, 1000.0])
def test_k_gain(k_gain: float) -> None:
    _rejects(_ch4(k_gain=k_gain), COV_ERR_K_GAIN)


@pytest.mark.parametrize("cell_grid", [1, 17, 100, 255])
@pytest.mark.parametrize("mode", list(Mode))
def test_cell_grid(cell_grid: int, mode: Mode) -> None:
    params = _ch4(cell_grid=cell_grid) if mode == Mode.CONTINUOUS else _discrete(
        cell_grid=cell_grid)
    _rejects(params, COV_ERR_CELL_GRID)


def test_cell_grid_outside_a_byte_is_refused_by_the_binding() -> None:
    _rejects(_ch4(cell_grid=256), COV_ERR_CELL_GRID)


def test_gamma_range_depends_on_the_mode() -> None:
    CoverageRobot(_ch4(gamma=2.0))
    _rejects(_ch4(gamma=4096.0 + 2.0**-16), COV_ERR_GAIN)
    _rejects(_ch4(gamma=-1.0), COV_ERR_GAIN)
    _rejects(_ch4(zeta=-1.0), COV_ERR_GAIN)
    # the discrete mode's range is unchanged
    _rejects(_discrete(gamma=2.0), COV_ERR_GAIN)
    _rejects(_discrete(gamma=1.0 + 2.0**-16), COV_ERR_GAIN)


@pytest.mark.parametrize("law", [Law.GRADIENT, Law.LEAST_SQUARES, Law.INSTANT])
def test_continuous_mode_takes_the_integral_law_only(law: Law) -> None:
    _rejects(_ch4(law=law), COV_ERR_LAW)
    CoverageRobot(_discrete(law=law))


def test_environment_size() -> None:
    big = square(300.0)
    mu = np.array([[150.0, 150.0]])
    sigma = np.array([60.0])
    wide = {"env": big, "mu": mu, "sigma": sigma, "pitch": 1.0}
    _rejects(_ch4(**wide), COV_ERR_CONT_RANGE)
    _rejects(_discrete(cell_grid=7, **wide), COV_ERR_CONT_RANGE)
    CoverageRobot(_discrete(**wide))  # the discrete mode on the lattice: as before
    CoverageRobot(_ch4(env=square(256.0), mu=mu, sigma=sigma, pitch=1.0))


def test_fixed_point_range() -> None:
    # the data term: gamma dt^2 N_w max(c, c^2) = 4096 * 1 * 2^20 * 24 > 2^24
    _rejects(_ch4(gamma=4096.0, dt=1.0, forget_shift=20), COV_ERR_CONT_RANGE)
    CoverageRobot(_ch4(gamma=4096.0, dt=1.0, forget_shift=4))
    # the F term: dt k diam^2 c box / a_min, a_min small
    _rejects(_ch4(k_gain=256.0, dt=1.0, a_min=2.0**-16), COV_ERR_CONT_RANGE)
    # consensus: dt zeta 2 (W + H) with edge-length weights in a 256 m square
    env = {"env": square(256.0), "mu": np.array([[128.0, 128.0]]), "sigma": np.array([50.0]),
           "pitch": 1.0, "k_gain": 0.01, "a_min": 1.0}
    _rejects(_ch4(zeta=32000.0, dt=1.0, **env), COV_ERR_CONT_RANGE)
    CoverageRobot(_ch4(zeta=32000.0, dt=1.0, weighting=Weighting.BINARY, **env))


def test_a_core_without_the_continuous_mode_refuses_it() -> None:
    exe = compile_program(
        "continuous_off",
        [*firmware_sources(), TESTS_FIRMWARE / "continuous_off.c"],
        extra_flags=("-DCOV_WITH_CONTINUOUS=0",),
    )
    proc = run([exe], timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["0", str(COV_ERR_MODE), str(COV_ERR_CELL_GRID)]
