"""The firmware's adaptive H_alpha step (covctl/halpha_adaptive.h) against
the float64 reference (hil/reference/halpha_adaptive.py) on seeded random
cases.

Each case is one of test_halpha_equivalence's H_alpha cases (environment,
bases, alpha, robot and candidate neighbours, range; its redrawing of
degenerate ones), with random gains, a random state (a_hat, and Lambda,
lambda as time integrals of random kappa-sized samples, lambda = Lambda a
as noise-free data make it), the neighbours' a_hat, and the measured
gradient kappa_i^T a for a random true a.  The state goes into the firmware
first and is read back, so both sides start from the values the firmware
holds; the gains are the firmware's Q16.16 values.  Compared after one
step: kappa_i, a_hat+ and the waypoint.  Measured maxima go to
build/reports/halpha_adaptive_equivalence.json.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt
import pytest

from hil.bindings.halpha_adaptive import HAlphaAdaptiveRobot
from hil.problem.coverage_params import CoverageParams, grid_basis, square
from hil.problem.qformat import quantise
from hil.reference import coverage as cov_ref
from hil.reference import halpha
from hil.reference import halpha_adaptive as ha
from tests.firmware.build_helpers import build_host
from tests.firmware.test_halpha_equivalence import (
    ALPHAS,
    WAYPOINT_M,
    WAYPOINT_TOL_M,
    Case,
    draw,
    in_range,
)
from tests.hil.reference.test_halpha_adaptive import SETUP, START, STEPS
from tests.support.reports import MaxRecorder

FArray = npt.NDArray[np.float64]

CASES_PER_ALPHA = 16
N_CASES = len(ALPHAS) * CASES_PER_ALPHA

# The requirement (the waypoint's, 1 mm, and its asserted
# tolerance are the H_alpha step's: the same Q16.16 output).
AHAT_REL = 1e-3
# The tolerances asserted: about 10x the worst deviation measured over the
# N_CASES cases (the printout, build/reports/halpha_adaptive_equivalence.json):
#   kappa, max |dkappa| / max |kappa|: 1.57e-6 (alpha = -0.5; the basis
#     values in Q2.30 along the lattice, the weights' exp/log)
#   a_hat+, max_j |da_j| / max_j |a_j|: 2.49e-5, the Q16.16 rounding of
#     a_hat+ (half an LSB, 7.6e-6, over a largest a_j of 0.3)
#   waypoint: 9.97e-6 m, the Q16.16 rounding of the output (WAYPOINT_TOL_M)
KAPPA_REL_TOL = 1.6e-5
AHAT_REL_TOL = 2.5e-4

RECORD = MaxRecorder("halpha_adaptive_equivalence")


@dataclass
class AdaptCase:
    case: Case
    gains: dict[str, float]
    a_true: FArray
    a_hat: FArray
    Lam: FArray
    lam: FArray
    nb_ahat: FArray
    window: int
    steps: int


def make_adapt_case(seed: int, alpha: float) -> AdaptCase:
    case, _ = draw(seed, alpha)
    rng = np.random.default_rng(seed + 7)
    m = case.params.m
    gains = {"k": float(rng.uniform(0.5, 5.0)), "gain": float(10 ** rng.uniform(0, 4)),
             "gamma": float(10 ** rng.uniform(0, 2)), "zeta": float(rng.uniform(0.0, 0.1)),
             "a_min": case.params.a_min, "dt": float(rng.uniform(0.005, 0.05))}
    a_true = rng.uniform(0.1, 3.0, size=m)
    # Lambda: T seconds of samples of kappa's size (a step's kappa measured
    # once for the scale)
    setup = reference_setup(case, gains, a_true)
    kap = ha.kappa_one(setup, case.robots[0], case.robots[1:][in_range(case)])
    B = rng.normal(0.0, 1.0, size=(m, 6)) * float(np.abs(kap).max())
    Lam = float(rng.uniform(0.0, 10.0)) * (B @ B.T) / 6
    window = int(rng.choice([0, 0, 5]))
    a_hat = rng.uniform(case.params.a_min, 3.0, size=m)
    nb_ahat = rng.uniform(case.params.a_min, 3.0, size=(case.robots.shape[0] - 1, m))
    if rng.random() < 0.4:
        # some parameters at the floor everywhere (a = a_hat = a_j = a_min
        # there): the F-like term pushes them below it, the projection holds.
        # Not the largest: a_hat+ keeps a scale above Q16.16's resolution.
        floor = rng.random(m) < 0.5
        floor[int(np.argmax(a_hat))] = False
        a_true[floor] = a_hat[floor] = nb_ahat[:, floor] = case.params.a_min
    return AdaptCase(case, gains, a_true, a_hat, Lam, Lam @ a_true, nb_ahat, window,
                     int(rng.integers(0, 10)))


def reference_setup(case: Case, gains: dict[str, float], a_true: FArray,
                    window: int | None = None) -> ha.AdaptiveSetup:
    q = halpha.grid(case.params.env, case.params.pitch)
    assert case.alpha is not None
    return ha.AdaptiveSetup(q=q, pitch=case.params.pitch, alpha=case.alpha,
                            basis=cov_ref.basis(case.params, q), a_true=a_true,
                            range_m=case.range_m, window=window, **gains)


@dataclass
class Outcome:
    kappa_rel: float
    ahat_rel: float
    waypoint_m: float


def rel(x: FArray, ref: FArray) -> float:
    return float(np.abs(x - ref).max() / np.abs(ref).max())


def make_robot(params: CoverageParams, alpha: float, range_m: float, g: dict[str, float],
               window: int = 0) -> HAlphaAdaptiveRobot:
    return HAlphaAdaptiveRobot(params, alpha=alpha, range_m=range_m, k=g["k"], gain=g["gain"],
                               gamma=g["gamma"], zeta=g["zeta"], a_min=g["a_min"], dt=g["dt"],
                               window=window)


def firmware_and_inputs(ac: AdaptCase) -> tuple[HAlphaAdaptiveRobot, dict[str, FArray],
                                                dict[str, float]]:
    c = ac.case
    assert c.alpha is not None
    robot = make_robot(c.params, c.alpha, c.range_m, ac.gains, ac.window)
    robot.set_state(quantise(ac.a_hat), ac.Lam, ac.lam, steps=ac.steps)
    a0, L0, l0 = robot.state()
    return robot, {"a_hat": a0, "Lam": L0, "lam": l0}, robot.setup_values()


def reference_step(ac: AdaptCase, st: dict[str, FArray], vals: dict[str, float], *,
                   gain_scale: dict[str, float] | None = None,
                   kappa_sign: float = 1.0) -> tuple[FArray, FArray, FArray, FArray]:
    """kappa_i, the measured gradient, a_hat+ and the waypoint of the
    reference from the state ``st`` with the gains ``vals``, those scaled
    by ``gain_scale`` and kappa by ``kappa_sign`` (injected errors; the
    measured gradient stays the true one)."""
    c = ac.case
    gains = {k: v * (gain_scale or {}).get(k, 1.0) for k, v in vals.items()}
    setup = reference_setup(c, gains, ac.a_true, window=ac.window or None)
    mask = in_range(c)
    kap = ha.kappa_one(setup, c.robots[0], c.robots[1:][mask])
    grad = np.round(kap.T @ ac.a_true * 2**32) / 2**32
    kap = kappa_sign * kap
    omega = 1.0 if ac.window == 0 or ac.steps < ac.window else 0.0
    a1, _, _ = ha.robot_update(setup, kap, st["a_hat"], st["Lam"], st["lam"], grad, omega,
                               quantise(ac.nb_ahat)[mask])
    return kap, grad, a1, ha.waypoint(setup, c.robots[0], kap, st["a_hat"])


def run_case(ac: AdaptCase, *, gain_scale: dict[str, float] | None = None,
             kappa_sign: float = 1.0) -> tuple[Outcome, int, set[str], FArray]:
    """One step on both sides (reference_step's injected errors); also the
    reference's a_hat+."""
    c = ac.case
    robot, st, vals = firmware_and_inputs(ac)
    kap, grad, a1, wp = reference_step(ac, st, vals, gain_scale=gain_scale,
                                       kappa_sign=kappa_sign)
    out = robot.step(c.robots[0], grad, c.robots[1:], quantise(ac.nb_ahat))
    mask = in_range(c)
    assert np.array_equal(out.used, mask), "the firmware's neighbour set differs"
    assert out.n_consensus == int(mask.sum())
    assert out.omega == (1.0 if ac.window == 0 or ac.steps < ac.window else 0.0)
    return (Outcome(rel(out.kappa, kap), rel(out.a_hat, a1),
                    float(np.linalg.norm(out.waypoint - wp))), out.sat_step, out.flags, a1)


def caught(o: Outcome) -> bool:
    return o.kappa_rel > KAPPA_REL_TOL or o.ahat_rel > AHAT_REL_TOL or \
        o.waypoint_m > WAYPOINT_TOL_M


@pytest.fixture(scope="module")
def cases() -> list[AdaptCase]:
    build_host()
    return [make_adapt_case(1000 * k + i, alpha) for k, alpha in enumerate(ALPHAS)
            for i in range(CASES_PER_ALPHA)]


def test_adaptive_step_equivalence(cases: list[AdaptCase]) -> None:
    assert len(cases) == N_CASES == 128
    worst = Outcome(0.0, 0.0, 0.0)
    projected = windowed = 0
    for ac in cases:
        o, sat, flags, _ = run_case(ac)
        assert sat == 0
        projected += "projected" in flags
        windowed += ac.window > 0 and ac.steps >= ac.window
        for name in ("kappa_rel", "ahat_rel", "waypoint_m"):
            setattr(worst, name, max(getattr(worst, name), getattr(o, name)))
            RECORD.record(f"{ac.case.alpha:g}.{name}", getattr(o, name))
        assert o.ahat_rel <= AHAT_REL and o.waypoint_m <= WAYPOINT_M
        assert o.kappa_rel <= KAPPA_REL_TOL, (ac.case.alpha, o)
        assert o.ahat_rel <= AHAT_REL_TOL, (ac.case.alpha, o)
        assert o.waypoint_m <= WAYPOINT_TOL_M, (ac.case.alpha, o)
    RECORD.write()
    print(f"worst: kappa {worst.kappa_rel:.3g}, a_hat {worst.ahat_rel:.3g}, waypoint "
          f"{worst.waypoint_m:.3g} m; {projected} cases projected, {windowed} with omega = 0")
    assert projected >= 5 and windowed >= 5  # both branches exercised


@pytest.mark.parametrize("name", ["gamma", "zeta"])
def test_gain_off_by_one_percent_is_caught(cases: list[AdaptCase], name: str) -> None:
    """The reference with gamma (or zeta) 1 % larger: caught in every case
    where that moves the reference's own a_hat+ by more than twice the
    tolerance (measured: gamma 43 of 128 cases, zeta 54; the others have
    too little data (gamma) or consensus (zeta) for 1 % to show)."""
    n = hits = 0
    for ac in cases:
        _, st, vals = firmware_and_inputs(ac)
        a_ok = reference_step(ac, st, vals)[2]
        a_bad = reference_step(ac, st, vals, gain_scale={name: 1.01})[2]
        if rel(a_bad, a_ok) <= 2 * AHAT_REL_TOL:
            continue
        n += 1
        hits += caught(run_case(ac, gain_scale={name: 1.01})[0])
    print(f"{name} x 1.01: matters in {n} of {len(cases)}, caught in {hits}")
    assert hits == n
    assert n >= 40


def test_kappa_sign_is_caught(cases: list[AdaptCase]) -> None:
    hits = sum(caught(run_case(ac, kappa_sign=-1.0)[0]) for ac in cases)
    assert hits == len(cases)


def test_config_is_validated(cases: list[AdaptCase]) -> None:
    from hil.bindings.halpha_core import HAlphaError

    c = cases[0]
    for bad in ({"dt": 0.0}, {"dt": 1.5}, {"a_min": 0.0}, {"gain": -1.0},
                {"gain": 30000.0, "gamma": 30000.0, "dt": 1.0}):
        with pytest.raises(HAlphaError, match="adaptive"):
            make_robot(c.case.params, -1.0, 1.0, {**c.gains, **bad})


def test_closed_loop_swarm_learns_like_the_reference() -> None:
    """The reference test's swarm (tests/hil/reference/test_halpha_adaptive:
    10 robots, unit square, sim20's basis, alpha = -1, its gains in Q16.16)
    as 10 firmware robots in closed loop, each step with the others'
    positions and a_hat of the start of the step and the true gradient as
    the sensor, beside the float run from the same start.  Measured: the
    mean parameter error falls from 141.3 to 1.5e-4 (float: 9.0e-5), the
    positions stay within 0.57 mm of the float run's (Q16.16 positions and
    a_hat, fed back); asserted: >= 100 x and below 1e-3, within the issue's
    1 mm at every step."""
    build_host()
    mu, sigma = grid_basis(1.0, 3, 0.18)
    params = CoverageParams(env=square(1.0), mu=mu, sigma=sigma, gamma=0.5, zeta=0.0,
                            a_min=SETUP.a_min, pitch=SETUP.pitch).quantised()
    gains = {"k": SETUP.k, "gain": SETUP.gain, "gamma": SETUP.gamma, "zeta": SETUP.zeta,
             "a_min": SETUP.a_min, "dt": SETUP.dt}
    robots = [make_robot(params, SETUP.alpha, 2.0, gains) for _ in range(START.shape[0])]
    q = halpha.grid(params.env, params.pitch)
    v = robots[0].setup_values()
    setup = replace(SETUP, q=q, pitch=params.pitch, basis=cov_ref.basis(params, q), k=v["k"],
                    gain=v["gain"], gamma=v["gamma"], zeta=v["zeta"], a_min=v["a_min"],
                    dt=v["dt"])
    P = quantise(START)
    ref = ha.run(setup, P, STEPS)
    A = np.array([r.state()[0] for r in robots])
    worst = 0.0
    for t in range(STEPS):
        grad = np.einsum("nmd,m->nd", ha.kappa(setup, P), setup.a_true)
        P = np.array([r.step(P[i], grad[i], np.delete(P, i, axis=0),
                             np.delete(A, i, axis=0)).waypoint
                      for i, r in enumerate(robots)])
        A = np.array([r.state()[0] for r in robots])
        worst = max(worst, float(np.abs(P - ref.P[t + 1]).max()))
    err = float(np.linalg.norm(A - setup.a_true, axis=1).mean())
    RECORD.record("closed_loop.position_m", worst)
    RECORD.record("closed_loop.param_error", err)
    RECORD.write()
    print(f"closed loop: parameter error {ref.param_error[0]:.4g} -> {err:.3g} (float "
          f"{ref.param_error[-1]:.3g}), positions within {worst:.3g} m of the float run")
    assert err <= ref.param_error[0] / 100.0 and err < 1e-3
    assert worst <= WAYPOINT_M
