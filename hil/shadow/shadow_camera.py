"""Per-step shadow check of the quad-rotor nodes: every COVCTL_CAM_STEP a
node sends is recomputed by the float reference (hil/reference/camera.py)
on exactly the inputs the node reports it used (its own pose and its
neighbours' poses as decoded, Q16.16), with the problem as the node holds
it (hil.bindings.camera_core.quantise_problem of the environment and step rule the
node reports by PARAM_VALUE).

The problem's field of view is the node's (CAM_FOV and its half-angles by
PARAM_VALUE): a circle's state is [x, y, z]; a rectangle's [x, y, z, psi],
own and neighbours' yaw as the node decoded them, and its gradient has the
yaw component dH/dpsi (Theorem 6.3).

Tolerances are those of Algorithm 2's equivalence tests
(tests/firmware/test_camera_equivalence.py, tests/node/test_quad_node.py):
gradient direction cosine deficit <= 1e-3 (over the whole gradient, yaw
component included), magnitude within 1 %, waypoint (the reference's
StepRule.step with the gain the node used) within 1 mm and, with yaw,
within 1e-3 rad.
Steps the reference cannot evaluate (a camera at or below its lens height
b, e.g. a robot on the ground) are counted apart, as are steps the node
reports failed (rc != 0).  A reference gradient below GRAD_ZERO (the field of view misses Q, Proof
6.2) must be matched by a firmware gradient below GRAD_ZERO_FW.

Samples on a knife edge.  The discretised gradient is a sum over sample
points each of which counts or not by membership tests (in Q, in a
neighbour's field of view, a circle square's centre in the own disc), so it
jumps by a sample's whole contribution when that sample crosses a test's
boundary (hil/reference/camera_margin.py).  The firmware places its samples
to within decision_eps of the exact points, so a test whose margin is below
that is decided either way by rounding alone (seed 9 of the fig6-7
campaign: a boundary point 35 nm outside Q, counted in by the firmware,
whose point is 43 nm from the exact one; the jump, 4e-3 along (n, tan
theta), was 7 % of that step's gradient).  A step that fails the comparison
is compared again with every way of deciding those tests
(camera_margin.gradient_alternatives); it passes when one of them passes
the same tolerances, and is counted in ambiguous_steps.  A gradient that is
wrong by anything but such a sample still fails.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from hil.bindings.camera_core import CameraProblem, make_config
from hil.problem.qformat import FX_ONE
from hil.reference.camera import gradient
from hil.reference.camera_margin import gradient_alternatives

Q32 = float(1 << 32)
COSINE_DEFICIT_TOL = 1e-3
MAGNITUDE_REL_TOL = 0.01
WAYPOINT_TOL_M = 1e-3
WAYPOINT_YAW_TOL_RAD = 1e-3
GRAD_ZERO = 1e-9
GRAD_ZERO_FW = 1e-6
# The firmware's sample placement error, in LSB of its camera frame (2^-F m,
# F = 16 + frame_shift) and relative to the lengths involved.  Its points
# and squares are rounded to the frame (0.5 LSB per coordinate), from a
# radius or half size rounded to it (0.5 LSB; the Q31.32 tangent adds 3 LSB
# of Q32 times z); a circle point's angle (0.5 LSB of a 2^32 turn) and its
# sine and cosine (0.8 LSB of Q30) add 2^-29 r; a neighbour's circle radius
# is rounded as the own one, a rotated neighbour's frame adds 2^-29 of the
# distance; Q's vertices and the neighbours' centres are exact in the frame.
# All told under 2 LSB + 2^-28 (2 r + z): the bound below is twice that.
PLACEMENT_LSB = 4.0
PLACEMENT_REL = 2.0**-26


def decision_eps(frame_shift: int, problem: CameraProblem, z: float) -> float:
    """Margin in metres below which a sample's membership test may go either
    way in the firmware, for a camera at height ``z``."""
    half = float(np.max(problem.camera.half_widths(z)))
    return PLACEMENT_LSB * 2.0 ** -(16 + frame_shift) + PLACEMENT_REL * (2.0 * half + z)


@dataclass(frozen=True)
class CamStepRecord:
    robot: int
    step: int
    t_s: float
    pose: tuple[float, float, float, float]  # as given to cam_step
    waypoint: tuple[float, float, float, float]
    n_nb: int
    nb_ids: tuple[int, ...]
    gain_used: float
    rc: int


@dataclass(frozen=True)
class CamDeviation:
    robot: int
    step: int
    t_s: float
    cosine_deficit: float
    magnitude_rel: float
    waypoint_m: float
    grad_norm: float
    n_nb: int
    passed: bool
    flipped: int = 0  # knife-edge decisions decided the other way to match (0: none)
    waypoint_yaw_rad: float = 0.0  # the yaw part (0 for a circular field of view)


@dataclass
class CameraShadow:
    problem: CameraProblem | None = None
    records: list[CamStepRecord] = field(default_factory=list)
    deviations: list[CamDeviation] = field(default_factory=list)
    failures: int = 0
    skipped_rc: int = 0
    out_of_domain: int = 0  # steps the reference cannot evaluate (a camera at z <= b)
    ambiguous: int = 0  # steps that matched only with a knife-edge sample flipped
    # the problem's frame_shift, cached
    _frame: tuple[CameraProblem, int] | None = field(default=None, init=False, repr=False)

    def frame_shift(self) -> int:
        """The firmware's frame_shift for the problem (cam_config_init's)."""
        p = self.problem
        assert p is not None
        if self._frame is None or self._frame[0] is not p:
            self._frame = (p, int(make_config(p).frame_shift))
        return self._frame[1]

    def _compare(self, g: npt.NDArray[np.float64], g_ref: npt.NDArray[np.float64],
                 own: npt.NDArray[np.float64], wp: tuple[float, ...],
                 gain: float) -> tuple[float, float, float, float, bool]:
        """Cosine deficit, relative magnitude error, waypoint deviation (m and,
        with yaw, rad), pass."""
        p = self.problem
        assert p is not None
        n_ref = float(np.linalg.norm(g_ref))
        n_fw = float(np.linalg.norm(g))
        if n_ref < GRAD_ZERO:
            cos_def = 0.0 if n_fw < GRAD_ZERO_FW else 1.0
            mag = 0.0 if n_fw < GRAD_ZERO_FW else float("inf")
        else:
            cos_def = 1.0 - float(g @ g_ref) / (n_ref * n_fw) if n_fw > 0 else 1.0
            mag = abs(n_fw / n_ref - 1.0)
        wp_ref = p.rule.step(own, g_ref, gain=gain)
        wdev = float(np.linalg.norm(np.array(wp[:3]) - wp_ref[:3]))
        ydev = abs(math.remainder(wp[3] - float(wp_ref[3]), 2.0 * math.pi)) \
            if wp_ref.size == 4 else 0.0
        ok = cos_def <= COSINE_DEFICIT_TOL and mag <= MAGNITUDE_REL_TOL \
            and wdev <= WAYPOINT_TOL_M and ydev <= WAYPOINT_YAW_TOL_RAD
        return cos_def, mag, wdev, ydev, ok

    def feed(self, robot: int, st: Any, t_s: float) -> CamDeviation | None:
        """One COVCTL_CAM_STEP from ``robot``."""
        pose = tuple(float(v) / FX_ONE for v in st.pose)
        wp = tuple(float(v) / FX_ONE for v in st.waypoint)
        n = int(st.n_nb)
        rec = CamStepRecord(robot, int(st.step), t_s, (pose[0], pose[1], pose[2], pose[3]),
                            (wp[0], wp[1], wp[2], wp[3]), n, tuple(int(v) for v in st.nb_id[:n]),
                            float(st.gain_used) / FX_ONE, int(st.rc))
        self.records.append(rec)
        if st.rc != 0:
            self.skipped_rc += 1
            return None
        p = self.problem
        assert p is not None, "the shadow check needs the nodes' problem first"
        dim = p.state_dim
        own = np.array(pose[:dim])
        cols = (st.nb_x, st.nb_y, st.nb_z, st.nb_psi) if dim == 4 else (st.nb_x, st.nb_y, st.nb_z)
        others = np.array([[c[k] for c in cols] for k in range(n)],
                          dtype=np.float64).reshape(-1, dim) / FX_ONE
        # as the core does (covctl/camera.h, "Heights"): a height outside
        # [z_min, z_max], own or a neighbour's (a quad on the ground after it
        # lost its Vicon pose), is used at the clamped height
        own[2] = min(max(own[2], p.rule.z_min), p.rule.z_max)
        others[:, 2] = np.clip(others[:, 2], p.rule.z_min, p.rule.z_max)
        try:
            g_ref = gradient(own, others, p.env, p.camera, p.phi, p.disc)
        except ValueError:  # a camera at or below its lens height b: no reference
            self.out_of_domain += 1
            return None
        g = np.array(st.grad[:dim], dtype=np.float64) / Q32
        n_ref = float(np.linalg.norm(g_ref))
        cos_def, mag, wdev, ydev, ok = self._compare(g, g_ref, own, wp, rec.gain_used)
        flipped = 0
        if not ok:
            eps = decision_eps(self.frame_shift(), p, float(own[2]))
            try:
                alt = gradient_alternatives(own, others, p.env, p.camera, p.phi, p.disc.dq,
                                            p.disc.pitch, eps)
            except ValueError:  # a sub-pitch disc: no alternatives
                alt = None
            if alt is not None:
                for b in np.argsort(alt.flips, kind="stable")[1:]:
                    if not np.all(np.isfinite(alt.gradients[b])):
                        continue
                    c = self._compare(g, alt.gradients[b], own, wp, rec.gain_used)
                    if c[4]:
                        cos_def, mag, wdev, ydev, ok = c
                        flipped = int(alt.flips[b])
                        n_ref = float(np.linalg.norm(alt.gradients[b]))
                        self.ambiguous += 1
                        break
        dev = CamDeviation(robot, rec.step, t_s, cos_def, mag, wdev, n_ref, n, ok, flipped, ydev)
        self.deviations.append(dev)
        if not ok:
            self.failures += 1
        return dev

    @property
    def steps_compared(self) -> int:
        return len(self.deviations)

    @property
    def passed(self) -> bool:
        return self.failures == 0 and self.steps_compared > 0

    def summary(self) -> dict[str, Any]:
        def worst(attr: str) -> dict[str, Any]:
            if not self.deviations:
                return {"value": None}
            d = max(self.deviations, key=lambda x: getattr(x, attr))
            return {"value": getattr(d, attr), "robot": d.robot, "step": d.step}

        return {
            "steps_compared": self.steps_compared,
            "nodes_compared": len({d.robot for d in self.deviations}),
            "max_cosine_deficit": worst("cosine_deficit"),
            "max_magnitude_rel": worst("magnitude_rel"),
            "max_waypoint_dev_m": worst("waypoint_m"),
            "max_waypoint_yaw_dev_rad": worst("waypoint_yaw_rad"),
            "failures": self.failures,
            "failed_steps_rc": self.skipped_rc,
            "out_of_domain_steps": self.out_of_domain,
            "ambiguous_steps": self.ambiguous,
            "tolerances": {"cosine_deficit": COSINE_DEFICIT_TOL,
                           "magnitude_rel": MAGNITUDE_REL_TOL, "waypoint_m": WAYPOINT_TOL_M,
                           "waypoint_yaw_rad": WAYPOINT_YAW_TOL_RAD},
            "passed": self.passed,
        }
