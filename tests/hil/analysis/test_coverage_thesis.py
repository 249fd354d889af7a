"""Thesis behaviour of Algorithm 1, on the float reference and on the firmware.

Sec. 5.3.1 (swarmbot-sim16): the robots gather at the two peaks of phi, the
distance to the true centroid and the parameter error fall, the disagreement
rises then falls; the firmware's closed loop stays within 5 mm of the
reference's and every firmware step passes the shadow check.

Sec. 4.8 (sim20-consensus vs sim20-basic): the consensus learning law reaches a
lower true position error and a lower parameter error than the basic one.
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
    assert m.true_centroid_dist[-1] < 0.25 * m.true_centroid_dist[0]
    assert m.param_error[-1] < 0.5 * m.param_error[0]
    k = int(np.argmax(m.disagreement))
    assert 0 < k < len(m.t) - 1, "disagreement should peak inside the run"
    assert m.disagreement[k] > 10 * m.disagreement[0]
    assert m.disagreement[-1] < 0.5 * m.disagreement[k]
    REC.record(f"sim16_param_error_final_{which}", float(m.param_error[-1]))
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
    assert c.param_error[-1] < b.param_error[-1]
    # both learn: the errors fall from where they started
    assert c.param_error[-1] < c.param_error[0] and b.param_error[-1] < b.param_error[0]
