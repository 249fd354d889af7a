"""The model (7.1)-(7.6): forces as the thesis writes them, the JSON form."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from herd import synthetic
from herd.model import AgentModel, HerdModel, ModelError, from_json, gaussians, load, save, to_json
from herd.simulate import simulate


def _pair() -> HerdModel:
    z = np.zeros(0)
    mk = lambda me, other, t1, t2: AgentModel(  # noqa: E731
        me, 0.9, {other: t1}, {other: t2}, np.zeros((0, 2)), z, z, z, np.eye(2) * 1e-4)
    return HerdModel(1.0, 32.6, -106.75, (mk("1", "2", 0.02, 0.4), mk("2", "1", 0.03, 0.3)))


def test_pair_force_is_7_2() -> None:
    m = _pair()
    P = np.array([[[0.0, 0.0], [30.0, 40.0]]])          # distance 50
    f = m.social_force(0, P)[0]
    n = np.array([0.6, 0.8])
    np.testing.assert_allclose(f, (0.02 - 0.4 / 50.0) * n / 1, rtol=1e-14)
    assert m.agents[0].pair_force("2", 20.0) == pytest.approx(0.0)  # d* = theta2 / theta1


def test_normalised_by_m_minus_1() -> None:
    m = synthetic.true_model(4, 1)
    P = np.random.default_rng(0).uniform(-50, 50, (1, 4, 2))
    f = m.social_force(0, P)[0]
    ag = m.agents[0]
    want = np.zeros(2)
    for j in (1, 2, 3):
        d = P[0, j] - P[0, 0]
        r = np.linalg.norm(d)
        want += (ag.theta1[str(j + 1)] - ag.theta2[str(j + 1)] / r) * d / r / 3
    np.testing.assert_allclose(f, want, rtol=1e-12)


def test_gaussian_is_7_5_and_integrates_to_one() -> None:
    c = np.array([[10.0, -5.0]])
    s = np.array([7.0])
    p = np.array([[13.0, -1.0]])
    assert gaussians(p, c, s)[0, 0] == pytest.approx(
        math.exp(-25 / (2 * 49)) / (2 * math.pi * 49), rel=1e-14)
    g = np.linspace(-60, 80, 561)
    E, N = np.meshgrid(g, g)
    vals = gaussians(np.stack([E.ravel(), N.ravel()], 1), c, s)[:, 0]
    assert vals.sum() * (g[1] - g[0]) ** 2 == pytest.approx(1.0, rel=1e-6)


def test_synthetic_field_circulates() -> None:
    # A potential gradient has no circulation (Sec. 7.2.3); the synthetic
    # field's line integral round the 100 m loop is 2 pi r x the push.
    ag = synthetic.true_model(2, 1).agents[0]
    s = ag.theta_u[0] / synthetic.field_basis()[2][0, 0]      # the agent's scale
    ang = np.linspace(0, 2 * np.pi, 721)[:-1]
    pts = 100.0 * np.stack([np.cos(ang), np.sin(ang)], 1)
    tangent = np.stack([-np.sin(ang), np.cos(ang)], 1)
    circ = (ag.env_force(pts) * tangent).sum(1).mean() * 2 * np.pi * 100.0
    assert circ / (2 * np.pi * 100.0 * s) == pytest.approx(synthetic.PUSH, rel=0.05)


def test_json_round_trip(tmp_path: Path) -> None:
    m = synthetic.true_model(3, 2)
    save(m, tmp_path / "m.json")
    back = load(tmp_path / "m.json")
    assert to_json(back) == to_json(m)
    doc = json.loads((tmp_path / "m.json").read_text())
    assert set(doc) == {"dt", "frame", "agents"}
    assert set(doc["agents"][0]) >= {"id", "a", "theta1", "theta2", "basis", "theta_u",
                                     "theta_v", "noise_cov"}


def test_json_errors() -> None:
    doc = to_json(_pair())
    del doc["agents"][0]["theta1"]
    with pytest.raises(ModelError, match="theta1"):
        from_json(doc)
    doc = to_json(_pair())
    doc["agents"][0]["theta1"] = {"9": 1.0}
    doc["agents"][0]["theta2"] = {"9": 1.0}
    with pytest.raises(ModelError, match="unknown"):
        from_json(doc)


def test_one_step_is_7_1() -> None:
    m = synthetic.true_model(3, 4)
    p0 = synthetic.start_positions(3, 4)
    v0 = np.array([[0.1, 0.2], [0.0, -0.1], [0.3, 0.0]])
    run = simulate(m, p0, v0, 3, np.random.default_rng(5))
    P = run.pos[:1]
    for i, ag in enumerate(m.agents):
        F = m.social_force(i, P)[0] + ag.env_force(p0[i:i + 1])[0]
        np.testing.assert_allclose(run.vel[1, i], ag.a * v0[i] + F + run.noise[0, i], rtol=1e-12)
        np.testing.assert_allclose(run.pos[1, i], p0[i] + m.dt * v0[i], rtol=1e-14)
    # same seed, same run
    again = simulate(m, p0, v0, 3, np.random.default_rng(5))
    assert np.array_equal(again.pos, run.pos)
