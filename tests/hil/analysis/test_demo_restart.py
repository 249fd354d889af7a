"""The demo's restarted closed-loop check (hil/demo.py RESYNC_STEPS): the
reference swarm put back on the firmware's positions and learning states
every W steps follows the firmware within each stretch, its first stretch
is the plain reference run's, and a reference whose loop is wrong (the
motion gain 20 % off, the learning gain doubled) fails it."""

from __future__ import annotations

from dataclasses import replace
from functools import cache

import numpy as np

from hil.analysis.coverage_loop import SwarmRun, SwarmSetup, run_firmware, run_reference
from hil.demo import TRAJECTORY_TOL_M, max_deviation
from hil.scenarios import scenario

W = 10
STEPS = 60


@cache
def _runs() -> tuple[SwarmSetup, SwarmRun, SwarmRun, SwarmRun]:
    sc = scenario.load_coverage("swarmbot-sim16")
    assert sc.a_true is not None
    s = SwarmSetup(sc.params.quantised(), sc.a_true, sc.start_positions(), STEPS,
                   sc.k_p, sc.max_step, sc.sensing_range)
    fw = run_firmware(s, snapshot_every=W)
    return s, fw, run_reference(s), run_reference(s, restart=fw)


def test_snapshots_every_w_steps() -> None:
    _, fw, _, _ = _runs()
    assert sorted(fw.snapshots) == list(range(0, STEPS, W))
    # before step 0 every robot is at its initial state
    assert all(st.steps == 0 and np.all(st.Lambda == 0.0) for st in fw.snapshots[0])
    assert all(st.steps == W for st in fw.snapshots[W])


def test_restarted_reference_follows_the_firmware() -> None:
    _, fw, rf, rw = _runs()
    # the first stretch is the plain reference run's, step for step
    assert np.array_equal(rw.positions[: W + 1], rf.positions[: W + 1])
    dev = max_deviation(fw, rw)
    # measured 0.061 mm (the plain run: 0.068 mm), the firmware's Q16.16
    # inputs against the float loop
    assert dev < 0.1 * TRAJECTORY_TOL_M, dev
    # every stretch starts where the firmware was: after a restart step the
    # positions differ by one step's rounding only
    for t in range(W, STEPS, W):
        d = float(np.hypot(*(fw.positions[t + 1] - rw.positions[t + 1]).T).max())
        assert d < 1e-4, (t, d)


def test_a_wrong_loop_fails_the_restarted_check() -> None:
    # measured 27 mm (k_p) and 124 mm (gamma) against the 5 mm tolerance
    s, fw, _, _ = _runs()
    for wrong in (replace(s, k_p=s.k_p * 0.8),
                  replace(s, params=replace(s.params, gamma=2.0 * s.params.gamma))):
        dev = max_deviation(fw, run_reference(wrong, restart=fw))
        assert dev > TRAJECTORY_TOL_M, (wrong.k_p, wrong.params.gamma, dev)
