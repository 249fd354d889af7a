"""The §6.4 quad3-failures set-up shared by the camera behaviour tests of
the reference and of the fixed-point core."""

from __future__ import annotations

from hil.reference.camera import Discretisation, StepRule
from hil.reference.camera_scenarios import quad3_failures
from hil.reference.camera_sim import SimulationResult, simulate

STAGE = 200  # updates per stage: three robots, then two, then one

#: The conservative step rule: the adaptive rule with its gain capped at its
#: initial value 0.1 (x1.1 / x0.5 within [0.02, 0.1]).  The cap removes the
#: default's overshoots (two robots stepping together with grown gains); the
#: decrease on a gradient reversal removes fixed-gain k = 0.1's period-2
#: oscillation.  Slower: stage 1 takes ~120 updates instead of ~33.
CONSERVATIVE = StepRule(gain=0.1, gain_max=0.1)


def largest_gain(rule: StepRule) -> float:
    """The largest gain ``rule`` can apply (gain_max, or the fixed gain)."""
    return rule.gain_max if rule.adaptive else rule.gain


def reference_run(rule: StepRule) -> SimulationResult:
    """The float reference's closed loop of the whole scenario."""
    sc = quad3_failures(STAGE)
    return simulate(sc.initial, sc.env, sc.camera, sc.phi, Discretisation(), rule, 3 * STAGE,
                    removals=sc.removals)
