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


#: The step of the fig6-7 campaign's seed 9 (quad3-failures, start jitter
#: 0.1 m, velocity noise 0.01) that failed the shadow check before knife-edge
#: samples were allowed for: robot 2's update 197 as its COVCTL_CAM_STEP
#: reported it, Q16.16 poses (own x, y, z, psi; neighbour 3's x, y, z), its
#: Q31.32 gradient and Q16.16 waypoint and gain.  The firmware counted in a
#: boundary point of its disc that lies 35 nm outside Q's north edge; the
#: reference counts it out.
SEED9_POSE = (-27142, -7056, 81935, 789)
SEED9_NEIGHBOUR = (3, (20084, 6099, 82881, 270))
SEED9_GRAD = (-218914674, 112055861, 3616265)
SEED9_WAYPOINT = (-26685, -7290, 81927, 789)
SEED9_GAIN = 8980
SEED9_SAMPLE = 147  # the boundary point (of 551), angle (k + 1/2) 2 pi / 551
