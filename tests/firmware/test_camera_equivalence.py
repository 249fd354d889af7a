"""The fixed-point Algorithm 2 core agrees with the float64 reference, step by step.

Random configurations: 1-10 robots over convex, nonconvex (star-shaped) and
disconnected environments, circular and rectangular fields of view with
random half-angles and yaws, a/w from 0.3 to 3, phi constant or a constant
plus Gaussians, two discretisations, random adaptive-gain memories.  Both
implementations get identical inputs (hil.bindings.camera_core.quantise_problem: the
reference runs on the values the firmware's Q16.16 configuration holds).
For each robot the reference's gradient (hil.reference.camera.gradient) and
update (adapt_gain + StepRule.step, what reference.update does) are
compared with cam_step's, within about 10x the worst deviation these cases
show (cosine deficit 4e-12, magnitude 7e-6, waypoint 0.2 mm, yaw 8e-5 rad;
each shown to catch an error of its size).  Measured maxima go to
build/reports/camera_equivalence.json.
"""

from __future__ import annotations

import ctypes as C  # noqa: N812
import math
import os
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace

import numpy as np
import pytest
from shapely.geometry import MultiPoint, Polygon

from hil.bindings.camera_core import (
    MAX_NEIGHBOURS,
    CameraProblem,
    CameraRobot,
    CameraStep,
    Config,
    Output,
    Pose,
    State,
    Vec,
    Work,
    flag_names,
    init_config,
    load_library,
    make_config,
    quantise_problem,
    quantise_state,
)
from hil.reference import camera as ref
from hil.reference.camera_margin import gradient_alternatives
from hil.reference.camera_model import FloatArray
from hil.reference.camera_scenarios import (
    QUAD3_POLYGON,
    quad3_failures,
    quad10_nonconvex,
    thesis_camera,
)
from hil.scenarios import quad_params
from hil.scenarios import scenario_camera as scam
from hil.shadow.shadow_camera import COSINE_DEFICIT_TOL, decision_eps
from tests.firmware.build_helpers import (
    compile_program,
    describe,
    firmware_sources,
    missing,
    require_tool,
    run,
)
from tests.support.quad3 import SEED9_GRAD, SEED9_NEIGHBOUR, SEED9_POSE, SEED9_SAMPLE
from tests.support.reports import MaxRecorder
from tests.support.tally import Tally

REC = MaxRecorder("camera_equivalence")

# Tolerances, each about 10x the worst deviation measured over this module's
# cases (build/reports/camera_equivalence.json: 1,291 robots, 676 with yaw),
# so that an error of the tolerance's size fails (test_each_tolerance_...):
COSINE_MIN = 1.0 - 4e-12  # deficit: 11x the worst 3.6e-13 (was 1e-3: 2.8e9x)
MAGNITUDE_REL = 7e-6  # 11x the worst 6.5e-7 (was 1 %: 15,000x)
WAYPOINT_M = 2e-4  # 11x the worst 1.83e-5 m (was 1 mm: 55x)
YAW_RAD = 8e-5  # the waypoint's yaw: 10x the worst 7.8e-6 rad (was 1e-3: 128x)
GAIN_ABS = 2.0 / 65536  # 4x the worst 7.6e-6 (half an LSB of the Q16.16 gain; kept)
CONFIGS_PER_CASE = 60
# Robots fully compared (gradient and waypoint) per environment kind and field
# of view, measured 192-211 of 195-215 (the rest: the field of view misses Q,
# both gradients zero, up to 6.5 %; no ambiguous gain sign); the aligned-yaw
# test 74 of 84 (12 % miss Q).  Minimums ~ 85 % of that.
MIN_ROBOTS = 170
MIN_ALIGNED = 65
MAX_SKIPPED = 0.1
MAX_SKIPPED_ALIGNED = 0.15


@pytest.fixture(scope="module", autouse=True)
def _report() -> Iterator[None]:
    yield
    REC.write()


# ---------------------------------------------------------------- random set-ups


def _star(rng: np.random.Generator, centre: FloatArray, radius: float) -> list[list[float]]:
    """A star-shaped (so simple, generally nonconvex) polygon."""
    k = int(rng.integers(5, 13))
    # keep the angular gaps away from zero so the polygon stays well-formed
    ang = (np.arange(k) + 0.6 * rng.uniform(-0.5, 0.5, k)) * (2.0 * math.pi / k)
    rad = radius * rng.uniform(0.45, 1.0, k)
    return [[float(centre[0] + r * math.cos(a)), float(centre[1] + r * math.sin(a))]
            for a, r in zip(ang, rad, strict=True)]


def _convex(rng: np.random.Generator, centre: FloatArray, radius: float) -> list[list[float]]:
    pts = centre + rng.uniform(-radius, radius, size=(24, 2))
    hull = MultiPoint([tuple(p) for p in pts]).convex_hull
    assert isinstance(hull, Polygon)
    coords = np.asarray(hull.exterior.coords)[:-1]
    if coords.shape[0] > 12:
        coords = coords[:: math.ceil(coords.shape[0] / 12)]
    return [[float(x), float(y)] for x, y in coords]


def _environment(rng: np.random.Generator, kind: str) -> ref.Environment:
    if kind == "convex":
        return ref.Environment([_convex(rng, np.zeros(2), rng.uniform(1.0, 1.8))])
    if kind == "nonconvex":
        return ref.Environment([_star(rng, np.zeros(2), rng.uniform(1.2, 1.8))])
    left = _star(rng, np.array([-1.1, rng.uniform(-0.3, 0.3)]), rng.uniform(0.6, 0.9))
    right = _convex(rng, np.array([1.1, rng.uniform(-0.3, 0.3)]), rng.uniform(0.5, 0.8))
    return ref.Environment([left, right])


def _importance(rng: np.random.Generator) -> ref.Importance:
    if rng.random() < 0.5:
        return ref.Importance(constant=float(rng.uniform(0.5, 2.0)))
    m = int(rng.integers(1, 4))
    return ref.Importance(
        constant=float(rng.uniform(0.1, 1.0)),
        centers=tuple((float(x), float(y)) for x, y in rng.uniform(-1.2, 1.2, size=(m, 2))),
        sigma=tuple(float(s) for s in rng.uniform(0.2, 0.8, m)),
        weights=tuple(float(w) for w in rng.uniform(0.2, 3.0, m)),
    )


def _camera(rng: np.random.Generator, fov: str) -> ref.Camera:
    a_w = float(rng.uniform(0.3, 3.0))
    if fov == "circle":
        f: ref.CircularFov | ref.RectangularFov = ref.CircularFov(
            math.radians(rng.uniform(25.0, 45.0))
        )
    else:
        f = ref.RectangularFov(
            math.radians(rng.uniform(20.0, 40.0)), math.radians(rng.uniform(15.0, 35.0))
        )
    return ref.Camera(a=a_w * 1e-6, b=1e-2, w=1e-6, fov=f)


@dataclass
class Case:
    seed: int
    problem: CameraProblem  # the reference's set-up (and the firmware's, without config)
    states: FloatArray
    config: Config | None = None  # the firmware's configuration, built apart


def _case(seed: int, kind: str, fov: str) -> Case:
    rng = np.random.default_rng(seed)
    env = _environment(rng, kind)
    disc = ref.Discretisation(dq=0.01, pitch=0.02) if rng.random() < 0.7 else ref.Discretisation(
        dq=0.02, pitch=0.04
    )
    problem = quantise_problem(env, _camera(rng, fov), _importance(rng), disc, ref.StepRule())
    n = int(rng.integers(1, 11))
    x0, y0, x1, y1 = problem.env.bounds
    xy = np.column_stack([rng.uniform(x0, x1, n), rng.uniform(y0, y1, n)])
    z = rng.uniform(0.3, 2.0, n)
    cols = [xy, z[:, None]]
    if fov == "rect":
        cols.append(rng.uniform(-math.pi, math.pi, n)[:, None])
    return Case(seed, problem, quantise_state(np.hstack(cols)))


def _memory(rng: np.random.Generator, dim: int) -> ref.GainState | None:
    if rng.random() < 0.25:
        return None
    last = quantise_state(rng.normal(0.0, 0.5, dim))
    return ref.GainState(gain=float(quantise_state(rng.uniform(0.02, 1.0))), last_grad=last)


# ---------------------------------------------------------------- the check


Inject = Callable[[CameraStep], CameraStep]


def _ignore(key: str, value: float) -> None:
    del key, value


def _check_robot(case: Case, i: int, rng: np.random.Generator, tally: Tally,
                 inject: Inject | None = None) -> None:
    """One robot's gradient and waypoint against the reference; counted in
    ``tally`` as compared, or skipped with its reason.  ``inject`` changes
    what the core returned before the comparison (the injected-error tests)."""
    p = case.problem
    own = case.states[i]
    others = np.delete(case.states, i, axis=0)
    mem = _memory(rng, p.state_dim)
    robot = CameraRobot(p, config=case.config)
    if mem is not None:
        robot.memory = mem
    out = robot.step(own, others)
    if inject is not None:
        out = inject(out)
    assert out.sat_step == 0, f"seed {case.seed} robot {i}: saturated"
    g_ref = ref.gradient(own, others, p.env, p.camera, p.phi, p.disc)
    n_ref = float(np.linalg.norm(g_ref))
    n_c = float(np.linalg.norm(out.grad))
    where = f"seed {case.seed} robot {i}"
    record = REC.record if inject is None else _ignore  # injected errors are not measured
    if n_ref < 1e-9:
        # the field of view misses Q (Proof 6.2): both zero
        assert n_c < 1e-6, f"{where}: reference gradient 0, firmware {out.grad}"
        tally.skip("field of view misses Q")
        return
    cosine = float(g_ref @ out.grad) / (n_ref * n_c)
    rel = abs(n_c / n_ref - 1.0)
    record("cosine_deficit", 1.0 - cosine)
    record("magnitude_rel", rel)
    record("component_abs", float(np.max(np.abs(out.grad - g_ref))))
    assert cosine >= COSINE_MIN, f"{where}: cosine {cosine} ({out.grad} vs {g_ref})"
    assert rel <= MAGNITUDE_REL, f"{where}: |grad| {n_c} vs {n_ref}"

    start = ref.GainState.initial(p.rule) if mem is None else mem
    if start.last_grad is not None:
        c = float(g_ref @ start.last_grad) / (n_ref * float(np.linalg.norm(start.last_grad)))
        if abs(c) < 1e-6:
            tally.skip("gain adaptation's sign ambiguous")  # gradient compared, not the waypoint
            return
    new_mem = ref.adapt_gain(p.rule, start, g_ref)
    way = p.rule.step(own, g_ref, new_mem.gain)
    record("gain_abs", abs(out.gain_used - new_mem.gain))
    assert abs(out.gain_used - new_mem.gain) <= GAIN_ABS, f"{where}: gain"
    d = float(np.linalg.norm(out.waypoint[:3] - way[:3]))
    record("waypoint_m", d)
    assert d <= WAYPOINT_M, f"{where}: waypoint {out.waypoint} vs {way}"
    if p.state_dim == 4:
        dy = abs(math.remainder(float(out.waypoint[3] - way[3]), 2.0 * math.pi))
        record("waypoint_yaw_rad", dy)
        assert dy <= YAW_RAD, f"{where}: yaw {out.waypoint[3]} vs {way[3]}"
    # the robot's memory is the reference's new GainState
    got = robot.memory
    assert got.last_grad is not None and new_mem.last_grad is not None
    n_mem = float(np.linalg.norm(got.last_grad))
    cos_mem = float(new_mem.last_grad @ got.last_grad) / (n_ref * n_mem)
    assert cos_mem >= COSINE_MIN, f"{where}: memory"
    assert abs(n_mem / n_ref - 1.0) <= MAGNITUDE_REL, f"{where}: memory"
    assert abs(got.gain - new_mem.gain) <= GAIN_ABS, f"{where}: memory gain"
    tally.compare()


@pytest.mark.parametrize("fov", ["circle", "rect"])
@pytest.mark.parametrize("kind", ["convex", "nonconvex", "disconnected"])
def test_step_matches_reference(kind: str, fov: str) -> None:
    base = {"convex": 1000, "nonconvex": 2000, "disconnected": 3000}[kind]
    base += 500 if fov == "rect" else 0
    tally = Tally()
    for k in range(CONFIGS_PER_CASE):
        case = _case(base + k, kind, fov)
        rng = np.random.default_rng(case.seed + 7)
        n = case.states.shape[0]
        chosen = range(n) if n <= 4 else rng.choice(n, 4, replace=False)
        for i in chosen:
            _check_robot(case, int(i), rng, tally)
    tally.check(MIN_ROBOTS, MAX_SKIPPED)


def config_from_scenario(sc: scam.CameraScenario) -> Config:
    """The firmware configuration of a scenario file as a node holds it: the
    step rule and the environment from the PARAM_SETs the HIL sends it
    (hil.scenarios.quad_params), the camera, importance and discretisation
    the node compiles in, from the file's tables; no reference object in
    between (so a scenario that says something else than the reference's
    set-up shows)."""
    node = dict(quad_params.wanted(sc, sc.period_ms))
    cfg = Config()
    polys = quad_params.polygons(node)
    cfg.n_polys = len(polys)
    for p, verts in enumerate(polys):
        cfg.n_verts[p] = len(verts)
        for k, (x, y) in enumerate(verts):
            cfg.verts[p][k] = Vec(_fx(x), _fx(y))
    fov = sc.camera.fov
    assert isinstance(fov, ref.CircularFov)  # the thesis scenarios
    cfg.fov = 0
    cfg.theta[0] = _fx(fov.theta)
    cfg.a_w, cfg.b = _fx(sc.camera.a / sc.camera.w), _fx(sc.camera.b)
    cfg.phi_c0 = _fx(sc.phi.constant)
    cfg.n_basis = len(sc.phi.centers)
    for j, ((mx, my), sig, w) in enumerate(zip(sc.phi.centers, sc.phi.sigma, sc.phi.weights,
                                               strict=True)):
        cfg.mu[j], cfg.sigma[j], cfg.weight[j] = Vec(_fx(mx), _fx(my)), _fx(sig), _fx(w)
    cfg.dq, cfg.pitch = _fx(sc.disc.dq), _fx(sc.disc.pitch)
    for key, value in quad_params.rule_values(node).items():
        setattr(cfg, key, _fx(value))
    return init_config(cfg)


@pytest.mark.parametrize("name", ["quad3-failures", "quad10-nonconvex"])
def test_thesis_scenarios_initial_step(name: str) -> None:
    """The §6.4 and §6.5 start configurations, every robot: the firmware
    configured from the scenario file, the reference from its own set-up
    (hil.reference.camera_scenarios with the default discretisation and step
    rule).  Both describe the same problem: the two configurations are equal
    bit for bit."""
    sc = {"quad3-failures": quad3_failures, "quad10-nonconvex": lambda: quad10_nonconvex(
        noise=False)}[name]()
    p = quantise_problem(sc.env, sc.camera, sc.phi, ref.Discretisation(), ref.StepRule())
    file = scam.load(name)
    cfg = config_from_scenario(file)
    assert bytes(cfg) == bytes(make_config(p))
    states = quantise_state(file.start[:, :3])
    assert np.allclose(states, sc.initial, atol=1e-4)  # the same start, to Q16.16
    case = Case(0, p, states, cfg)
    rng = np.random.default_rng(5)
    tally = Tally()
    for i in range(states.shape[0]):
        _check_robot(case, i, rng, tally)
    assert tally.compared == states.shape[0], tally  # every robot, none skipped


def test_scenario_configuration_differs_when_the_file_does() -> None:
    """The check above can fail: a scenario file with another field of view
    or step gain gives another configuration."""
    base = scam.load("quad3-failures")
    p = quantise_problem(ref.Environment([list(map(list, QUAD3_POLYGON))]), thesis_camera(),
                         ref.Importance(constant=1.0), ref.Discretisation(), ref.StepRule())
    for change in ({"camera": ref.Camera(a=1e-6, b=1e-2, w=1e-6,
                                         fov=ref.CircularFov(math.radians(36.0)))},
                   {"rule": replace(base.rule, gain=0.25)}):
        assert bytes(config_from_scenario(replace(base, **change))) != bytes(make_config(p))


def test_neighbour_subset_gives_the_same_step() -> None:
    """Passing only the FOV neighbours (Remark 6.3) or all robots: the same
    firmware output, bit for bit."""
    case = _case(4242, "nonconvex", "rect")
    p = case.problem
    for i in range(case.states.shape[0]):
        others = np.delete(case.states, i, axis=0)
        near = ref.fov_neighbours(case.states[i], others, p.env, p.camera)
        a = CameraRobot(p).gradient(case.states[i], others)
        b = CameraRobot(p).gradient(case.states[i], others[near])
        assert np.array_equal(a.grad, b.grad)


# ---------------------------------------------------------------- the core's contract


def _valid_config() -> tuple[CameraProblem, Config]:
    sc = quad10_nonconvex(noise=False)
    p = quantise_problem(sc.env, sc.camera, sc.phi, ref.Discretisation(), ref.StepRule())
    return p, make_config(p)


def _fx(x: float) -> int:
    return round(x * 65536)


BOWTIE = [(-1.0, -1.0), (1.0, 1.0), (1.0, -1.0), (-1.0, 1.0)]


def _set(**fields: int) -> Callable[[Config], None]:
    def change(c: Config) -> None:
        for name, value in fields.items():
            setattr(c, name, value)

    return change


def _bowtie(c: Config) -> None:
    c.n_verts[0] = 4
    for k, (x, y) in enumerate(BOWTIE):
        c.verts[0][k] = Vec(_fx(x), _fx(y))


def _repeated_vertex(c: Config) -> None:
    c.verts[0][1] = Vec(c.verts[0][0].x, c.verts[0][0].y)


def _index(name: str, k: int, value: int) -> Callable[[Config], None]:
    def change(c: Config) -> None:
        getattr(c, name)[k] = value

    return change


def _vertex_far(c: Config) -> None:
    c.verts[0][0].x = _fx(20000.0)


def _tiny_sigma(c: Config) -> None:
    c.n_basis = 1
    c.weight[0] = 65536
    c.sigma[0] = 100  # 1.5 mm


def _z_min_at_b(c: Config) -> None:
    c.z_min = c.b


def _z_max_at_z_min(c: Config) -> None:
    c.z_max = c.z_min


CONFIG_ERRORS: list[tuple[str, Callable[[Config], None], int]] = [
    ("fov", _set(fov=2), 2),
    ("no-polygon", _set(n_polys=0), 3),
    ("five-polygons", _set(n_polys=5), 3),
    ("two-vertices", _index("n_verts", 0, 2), 4),
    ("seventeen-vertices", _index("n_verts", 0, 17), 4),
    ("vertex-range", _vertex_far, 5),
    ("bowtie", _bowtie, 6),
    ("repeated-vertex", _repeated_vertex, 6),
    ("a-zero", _set(a_w=0), 7),
    ("b-negative", _set(b=-1), 7),
    ("theta-zero", _index("theta", 0, 0), 8),
    ("theta-85", _index("theta", 0, _fx(math.radians(85.0))), 8),
    ("z-min-at-b", _z_min_at_b, 9),
    ("z-max-at-z-min", _z_max_at_z_min, 9),
    ("f-too-small", _set(a_w=1), 10),
    ("f-too-large", _set(a_w=_fx(30000.0), z_max=_fx(300.0)), 10),
    ("phi-zero", _set(phi_c0=0), 11),
    ("phi-negative", _set(phi_c0=-1), 11),
    ("phi-too-large", _set(phi_c0=_fx(5000.0)), 11),
    ("sigma", _tiny_sigma, 12),
    ("dq-zero", _set(dq=0), 13),
    ("pitch-1-lsb", _set(pitch=1), 13),
    ("too-many-squares", _set(pitch=100), 13),
    ("gain-negative", _set(gain=-1), 14),
    ("max-step-zero", _set(max_step=0), 14),
    ("yaw-step-above-pi", _set(max_yaw_step=_fx(3.2)), 14),
    ("adapt-down-zero", _set(adapt_down=0), 14),
    ("adapt-up-below-1", _set(adapt_up=60000), 14),
    ("gain-min-zero", _set(gain_min=0), 14),
    ("gain-max-below-min", _set(gain_max=1), 14),
    ("frame", _set(z_max=_fx(3000.0), a_w=20), 15),
]


@pytest.mark.parametrize(
    ("change", "code"), [(c, k) for _, c, k in CONFIG_ERRORS], ids=[n for n, _, _ in CONFIG_ERRORS]
)
def test_config_validation(change: Callable[[Config], None], code: int) -> None:
    _, cfg = _valid_config()
    lib = load_library()
    assert lib.cam_config_init(C.byref(cfg)) == 0
    change(cfg)
    assert lib.cam_config_init(C.byref(cfg)) == code
    assert cfg.magic == 0
    st = State()
    assert lib.cam_state_init(C.byref(st), C.byref(cfg)) == 17


def test_step_rejects_bad_calls() -> None:
    _, cfg = _valid_config()
    lib = load_library()
    st, w, out = State(), Work(), Output()
    own = Pose(Vec(0, 0), _fx(1.0), 0)
    nb = (Pose * 33)()
    assert lib.cam_step(C.byref(cfg), C.byref(st), C.byref(w), C.byref(own), nb, 1,
                        C.byref(out)) == 17  # state not initialised
    assert lib.cam_state_init(C.byref(st), C.byref(cfg)) == 0
    assert lib.cam_step(C.byref(cfg), C.byref(st), C.byref(w), C.byref(own), nb, 33,
                        C.byref(out)) == 16
    assert lib.cam_step(C.byref(cfg), C.byref(st), C.byref(w), None, nb, 1, C.byref(out)) == 1
    assert lib.cam_step(C.byref(cfg), C.byref(st), C.byref(w), C.byref(own), None, 1,
                        C.byref(out)) == 1
    assert lib.cam_gradient(C.byref(cfg), None, C.byref(own), nb, 0, C.byref(out)) == 1
    assert st.steps == 0  # nothing happened
    assert lib.cam_step(C.byref(cfg), C.byref(st), C.byref(w), C.byref(own), None, 0,
                        C.byref(out)) == 0
    assert st.steps == 1 and (out.flags & 1)  # no neighbours


def _wild(rng: np.random.Generator) -> int:
    """A Q16.16 value anywhere in int32, or a plausible one."""
    r = rng.random()
    if r < 0.2:
        return int(rng.integers(-(2**31), 2**31))
    if r < 0.3:
        return int(rng.choice([-(2**31), 2**31 - 1, 0, 1, -1]))
    return _fx(float(rng.uniform(-3.0, 3.0)))


def fuzz_core(iterations: int, seed: int) -> int:
    """Wild poses (and neighbour counts) on valid configurations: every step
    succeeds, counts no saturation and keeps the waypoint within the rule's
    limits.  Returns the number of steps checked (raises on a violation).
    Run in-process, and under AddressSanitizer and UBSan in a subprocess
    (test_core_under_sanitizers)."""
    rng = np.random.default_rng(seed)
    lib = load_library()
    cases: list[tuple[CameraProblem, Config]] = []
    for fov in ("circle", "rect"):
        for kind in ("nonconvex", "disconnected"):
            case = _case(seed + len(cases), kind, fov)
            cases.append((case.problem, make_config(case.problem, lib)))
    w, out, st = Work(), Output(), State()
    nb = (Pose * MAX_NEIGHBOURS)()
    checked = 0
    for it in range(iterations):
        p, cfg = cases[it % len(cases)]
        assert lib.cam_state_init(C.byref(st), C.byref(cfg)) == 0
        st.gain = int(rng.integers(cfg.gain_min, cfg.gain_max + 1))
        st.has_last = int(rng.integers(0, 2))
        for k in range(4):
            st.last_grad[k] = int(rng.integers(-(2**62), 2**62))
        n = int(rng.integers(0, MAX_NEIGHBOURS + 1))
        near = rng.random() < 0.7
        x0, y0, x1, y1 = p.env.bounds
        for j in range(n):
            if near:
                nb[j] = Pose(Vec(_fx(rng.uniform(x0, x1)), _fx(rng.uniform(y0, y1))),
                             _fx(rng.uniform(0.1, 5.0)), _wild(rng))
            else:
                nb[j] = Pose(Vec(_wild(rng), _wild(rng)), _wild(rng), _wild(rng))
        if near:
            own = Pose(Vec(_fx(rng.uniform(x0, x1)), _fx(rng.uniform(y0, y1))),
                       _fx(rng.uniform(0.1, 5.0)), _wild(rng))
        else:
            own = Pose(Vec(_wild(rng), _wild(rng)), _wild(rng), _wild(rng))
        rc = lib.cam_step(C.byref(cfg), C.byref(st), C.byref(w), C.byref(own), nb, n,
                          C.byref(out))
        assert rc == 0, rc
        assert out.sat_step == 0, (it, flag_names(out.flags))
        wp = out.waypoint
        assert cfg.z_min <= wp.z <= cfg.z_max
        assert cfg.gain_min <= out.gain_used <= cfg.gain_max
        assert 0 <= out.step_len <= cfg.max_step
        z0 = min(max(own.z, cfg.z_min), cfg.z_max)
        moved = math.dist((own.c.x, own.c.y, z0), (wp.c.x, wp.c.y, wp.z))
        assert moved <= cfg.max_step + 2, (moved, cfg.max_step)
        if p.state_dim == 4:
            assert -205887 <= wp.psi <= 205887
        checked += 1
    return checked


def test_wild_inputs() -> None:
    assert fuzz_core(400, 11) == 400


def test_core_under_sanitizers() -> None:
    """The same fuzz, some reference comparisons and the PID's wild-input
    test, with the library built with -fsanitize=address,undefined."""
    gcc = require_tool("gcc")
    asan = run([gcc, "-print-file-name=libasan.so"]).stdout.strip()
    if not os.path.isabs(asan) or not os.path.exists(asan):
        reason = "gcc's libasan is not installed (libasan package)"
        missing(reason)
    mine = ("fixed_", "camera_", "pid", "abi_camera")  # the modules this test reaches
    lib = compile_program(
        "libcovctl_camera_asan.so",
        [src for src in firmware_sources() if src.name.startswith(mine)],
        cflags=("-std=c99", "-O1", "-g", "-Wall", "-Wextra"),
        extra_flags=("-shared", "-fPIC", "-fsanitize=address,undefined",
                     "-fno-sanitize-recover=all", "-fno-omit-frame-pointer"),
    )
    env = dict(os.environ)
    env.update(
        LD_PRELOAD=asan,
        ASAN_OPTIONS="detect_leaks=0:halt_on_error=1",
        UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1",
        COVCTL_LIB=str(lib),
    )
    code = (
        "from tests.firmware.test_camera_equivalence import fuzz_core, _check_robot, _case\n"
        "from tests.support.tally import Tally\n"
        "import numpy as np\n"
        "print('checked', fuzz_core(300, 23))\n"
        "for s in range(6):\n"
        "    c = _case(9000 + s, ['convex', 'nonconvex', 'disconnected'][s % 3],\n"
        "              'rect' if s % 2 else 'circle')\n"
        "    for i in range(c.states.shape[0]):\n"
        "        _check_robot(c, i, np.random.default_rng(s), Tally())\n"
        "from tests.firmware.test_pid import test_output_limits_hold_for_any_input as pid\n"
        "pid()\n"
        "print('pid ok')\n"
    )
    proc = run([sys.executable, "-c", code], timeout=600, env=env)
    assert proc.returncode == 0, describe(proc)
    assert "checked 300" in proc.stdout and "pid ok" in proc.stdout, describe(proc)
    assert "runtime error" not in proc.stderr, describe(proc)


def test_axis_aligned_yaws() -> None:
    """Rectangles at yaws 0, +-pi/2 and pi: edges parallel to Q's axis-aligned
    edges and to each other (cos or sin of the relative yaw exactly 0)."""
    yaws = [0.0, math.pi / 2, -math.pi / 2, math.pi]
    tally = Tally()
    for seed in range(12):
        case = _case(7000 + seed, "nonconvex" if seed % 2 else "disconnected", "rect")
        rng = np.random.default_rng(seed)
        states = case.states.copy()
        states[:, 3] = quantise_state(rng.choice(yaws, states.shape[0]))
        aligned = Case(case.seed, case.problem, states)
        for i in range(states.shape[0]):
            _check_robot(aligned, i, rng, tally)
    sc = quad10_nonconvex(noise=False)  # the U: all edges axis-aligned
    rect = ref.Camera(a=1e-6, b=1e-2, w=1e-6,
                      fov=ref.RectangularFov(math.radians(35), math.radians(25)))
    p = quantise_problem(sc.env, rect, sc.phi, ref.Discretisation(), ref.StepRule())
    states = quantise_state(np.hstack([sc.initial, np.zeros((10, 1))]))
    rng = np.random.default_rng(1)
    for i in range(10):
        _check_robot(Case(1, p, states), i, rng, tally)
    tally.check(MIN_ALIGNED, MAX_SKIPPED_ALIGNED)


def test_seed9_boundary_point_on_the_edge_of_q() -> None:
    """The fig6-7 campaign's seed 9, robot 2's update 197, on the core: one
    of its 551 boundary points lies 35 nm outside Q's north edge, within the
    firmware's placement error (its point is 43 nm from the exact one), and
    the core counts it in.  Its gradient is the reference's with that one
    point decided the other way (camera_margin.gradient_alternatives), to
    1e-8; the reference's own differs by the point's contribution (g_q -
    g_q,i) len (n, tan theta), 4e-3, 7 % of this near-equilibrium gradient."""
    p = quantise_problem(ref.Environment([list(map(list, QUAD3_POLYGON))]), thesis_camera(),
                         ref.Importance(constant=1.0), ref.Discretisation(), ref.StepRule())
    own = np.array(SEED9_POSE[:3], dtype=np.float64) / 65536
    others = np.array([SEED9_NEIGHBOUR[1][:3]], dtype=np.float64) / 65536
    out = CameraRobot(p).gradient(own, others)
    assert np.array_equal(np.round(out.grad * 2.0**32), SEED9_GRAD)  # as the node reported
    assert out.n_boundary == 551 and out.n_boundary_in == 342

    g_ref = ref.gradient(own, others, p.env, p.camera, p.phi, p.disc)
    eps = decision_eps(make_config(p).frame_shift, p, float(own[2]))
    alt = gradient_alternatives(own, others, p.env, p.camera, p.phi, p.disc.dq, p.disc.pitch,
                                eps)
    (dec,) = alt.decisions
    assert (dec.sample, dec.index, dec.test, dec.nominal) == ("boundary", SEED9_SAMPLE, "Q",
                                                              False)
    assert 3e-8 < dec.margin < 4e-8 < eps < 3e-7
    assert np.allclose(alt.gradients[0], g_ref, rtol=0.0, atol=1e-14)
    # the point's contribution in closed form: outside the neighbour's disc,
    # g_q,i = 1 (the prior) and g_q = 1 / (1 + 1 / f_i)
    f = p.camera.a * (p.camera.b - own[2]) ** 2
    r = own[2] * math.tan(p.camera.fov.theta)
    ang = (SEED9_SAMPLE + 0.5) * 2.0 * math.pi / 551
    jump = (1.0 / (1.0 + 1.0 / f) - 1.0) * 2.0 * math.pi * r / 551 * np.array(
        [math.cos(ang), math.sin(ang), math.tan(p.camera.fov.theta)])
    assert np.allclose(alt.gradients[1] - g_ref, jump, rtol=1e-12, atol=1e-15)
    assert np.max(np.abs(out.grad - alt.gradients[1])) < 1e-8
    cos_ref = float(out.grad @ g_ref) / (np.linalg.norm(out.grad) * np.linalg.norm(g_ref))
    assert 1.0 - cos_ref > COSINE_DEFICIT_TOL  # what failed the campaign's shadow check


# ---------------------------------------------------------------- injected errors
# Each tolerance catches an error of its own size in what the core returned:
# 1.5x the tolerance fails every case, 0.5x passes (so it is that tolerance,
# not another check, that decides).


def _turned(k: float) -> Inject:
    """The gradient turned (its length kept to 1 + O(angle^2)) so that its
    cosine with the original falls by k (1 - COSINE_MIN)."""
    def inject(o: CameraStep) -> CameraStep:
        g = o.grad
        unit = g / np.linalg.norm(g)
        e = np.zeros_like(g)
        e[int(np.argmin(np.abs(unit)))] = 1.0
        u = e - (e @ unit) * unit
        u /= np.linalg.norm(u)
        angle = math.acos(1.0 - k * (1.0 - COSINE_MIN))
        return replace(o, grad=g + math.tan(angle) * float(np.linalg.norm(g)) * u)

    return inject


def _moved(index: int, size: float) -> Inject:
    def inject(o: CameraStep) -> CameraStep:
        w = o.waypoint.copy()
        w[index] += size
        return replace(o, waypoint=w)

    return inject


INJECTED: dict[str, tuple[Callable[[float], Inject], str]] = {
    "cosine": (_turned, "cosine"),
    "magnitude": (lambda k: lambda o: replace(o, grad=o.grad * (1.0 + k * MAGNITUDE_REL)),
                  r"\|grad\|"),
    "waypoint": (lambda k: _moved(0, k * WAYPOINT_M), "waypoint"),
    "yaw": (lambda k: _moved(3, k * YAW_RAD), "yaw"),
    "gain": (lambda k: lambda o: replace(o, gain_used=o.gain_used + k * GAIN_ABS), "gain"),
}


@pytest.mark.parametrize("name", list(INJECTED))
def test_each_tolerance_catches_an_error_of_its_size(name: str) -> None:
    make, message = INJECTED[name]
    tried = 0
    for seed in range(1500, 1520):  # rectangular fields of view: a yaw to move
        case = _case(seed, "convex", "rect")
        half = Tally()
        _check_robot(case, 0, np.random.default_rng(seed), half, make(0.5))
        if half.compared == 0:
            continue  # the field of view misses Q: nothing to perturb
        tried += 1
        with pytest.raises(AssertionError, match=message):
            _check_robot(case, 0, np.random.default_rng(seed), Tally(), make(1.5))
    assert tried >= 15, tried
