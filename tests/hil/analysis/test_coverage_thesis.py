"""Thesis behaviour of Algorithm 1, on the float reference and on the firmware.

Sec. 5.3.1 (swarmbot-sim16): the robots gather at the two peaks of phi; they
learn phi (Fig. 5-2: the parameter error goes to zero, to <= 1 % of |a| in
500 steps) and reach their true centroids (<= 5 mm); the disagreement rises
from zero (every robot starts at a_min) and falls back; the firmware's closed
loop stays within 5 mm of the reference's and every firmware step passes the
shadow check.

Sec. 4.8 (sim20-consensus vs sim20-basic): with consensus every robot learns
a (the parameter error ends below 1/10 of the basic law's) and the true
position error is lower (Theorem 4.2 against Theorem 4.1).
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from shapely.geometry import Point, Polygon
from shapely.ops import unary_union

from hil.analysis.coverage_loop import SwarmRun, SwarmSetup, run_firmware, run_reference
from hil.analysis.coverage_metrics import CoverageMetrics, compute
from hil.scenarios import scenario
from tests.support.reports import MaxRecorder

REC = MaxRecorder("coverage_thesis")


def setup_of(name: str, steps: int | None = None) -> SwarmSetup:
    sc = scenario.load(name)
    assert sc.a_true is not None
    return SwarmSetup(sc.params.quantised(), sc.a_true, sc.start_positions(), steps or sc.steps,
                      sc.k_p, sc.max_step, sc.sensing_range)


@cache
def sim16() -> tuple[SwarmSetup, SwarmRun, SwarmRun, CoverageMetrics, CoverageMetrics]:
    s = setup_of("swarmbot-sim16")
    fw = run_firmware(s, shadow=True)
    rf = run_reference(s)
    return s, fw, rf, compute(s, fw, 10), compute(s, rf, 10)


def peak_density(s: SwarmSetup, pos: np.ndarray, radius: float = 0.6) -> float:
    """Robots within `radius` of a peak of phi, relative to a uniform spread."""
    peaks = s.params.mu[s.a_true > 10 * s.params.a_min]
    d = np.min(np.hypot(*(pos[:, None, :] - peaks[None, :, :]).transpose(2, 0, 1)), axis=1)
    near = int((d <= radius).sum())
    env = Polygon(s.params.env)
    discs = unary_union([Point(q).buffer(radius) for q in peaks]).intersection(env)
    expected = pos.shape[0] * discs.area / env.area  # robots spread uniformly
    return near / expected


@pytest.mark.parametrize("which", ["firmware", "reference"])
def test_sim16_robots_gather_at_the_two_peaks(which: str) -> None:
    s, fw, rf, _, _ = sim16()
    run = fw if which == "firmware" else rf
    start, end = peak_density(s, run.positions[0]), peak_density(s, run.positions[-1])
    REC.record(f"sim16_peak_density_end_{which}", end)
    # uniform would be 1.0; the start (seeded uniform draw) is near it
    assert end > 1.4, f"density at the peaks {end:.2f} x uniform (start {start:.2f})"
    assert end > 1.5 * start


@pytest.mark.parametrize("which", ["firmware", "reference"])
def test_sim16_errors_fall_and_disagreement_rises_then_falls(which: str) -> None:
    _, _, _, m_fw, m_rf = sim16()
    m = m_fw if which == "firmware" else m_rf
    # Fig. 5-2 and the targets: learnt to 1 % and at the true centroid
    # within 5 mm (measured 0.11 % and 0.2 mm)
    assert m.param_error_rel[-1] <= 0.01, f"relative parameter error {m.param_error_rel[-1]:.4f}"
    assert m.true_centroid_dist[-1] <= 5e-3, f"true centroid {m.true_centroid_dist[-1]:.4f} m"
    assert m.param_error_rel[0] > 0.5  # it started far from a
    # the disagreement starts at zero (all a-hat = a_min), rises as the robots
    # learn different things, and falls back as consensus spreads them
    assert m.disagreement.max() > 1e3
    assert m.disagreement[-1] < 1e-3 * m.disagreement.max()
    REC.record(f"sim16_param_error_final_{which}", float(m.param_error[-1]))
    REC.record(f"sim16_param_error_rel_final_{which}", float(m.param_error_rel[-1]))
    REC.record(f"sim16_true_centroid_final_{which}_m", float(m.true_centroid_dist[-1]))


def test_sim16_firmware_tracks_reference_within_5mm() -> None:
    _, fw, rf, _, _ = sim16()
    dev = np.hypot(*(fw.positions - rf.positions).transpose(2, 0, 1))
    REC.record("sim16_trajectory_dev_m", float(dev.max()))
    assert dev.max() <= 5e-3, f"max deviation {dev.max() * 1e3:.2f} mm"


def test_sim16_every_firmware_step_passes_the_shadow_check() -> None:
    _, fw, _, _, _ = sim16()
    sh = fw.shadow
    assert sh is not None
    REC.record("sim16_shadow_centroid_dev_m", sh.max_centroid_dev_m)
    REC.record("sim16_shadow_a_hat_rel", sh.max_a_hat_rel)
    REC.record("sim16_shadow_area_rel", sh.max_area_rel)
    REC.write()
    assert sh.steps_compared == 16 * 500
    assert sh.passed, sh.as_dict()
    assert fw.saturations.sum() == 0


@cache
def sim20(name: str, which: str, steps: int) -> CoverageMetrics:
    s = setup_of(name, steps)
    run = run_firmware(s) if which == "firmware" else run_reference(s)
    return compute(s, run, steps // 4)


@pytest.mark.parametrize(("which", "steps"), [("firmware", 1000), ("reference", 400)])
def test_sim20_consensus_beats_basic(which: str, steps: int) -> None:
    c = sim20("sim20-consensus", which, steps)
    b = sim20("sim20-basic", which, steps)
    REC.record(f"sim20_{which}_true_err_consensus_m", float(c.true_centroid_dist[-1]))
    REC.record(f"sim20_{which}_true_err_basic_m", float(b.true_centroid_dist[-1]))
    REC.record(f"sim20_{which}_param_err_consensus", float(c.param_error[-1]))
    REC.record(f"sim20_{which}_param_err_basic", float(b.param_error[-1]))
    REC.write()
    assert c.true_centroid_dist[-1] < b.true_centroid_dist[-1]
    # consensus learns a, the basic law does not (measured ~1e-4 vs ~0.8 relative)
    assert c.param_error[-1] <= 0.1 * b.param_error[-1]
    # both learn: the errors fall from where they started
    assert c.param_error[-1] < c.param_error[0] and b.param_error[-1] < b.param_error[0]
