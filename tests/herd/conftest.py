"""Synthetic herds with a known truth, made once per session: the tight
herds of 3 and 10 animals and the loose herd of 3 (herd/synthetic.py),
4000 samples each, seed 1, written as tracks.csv and identified from it
through the whole path (CSV -> WGS84 -> East-North -> 1 Hz clock -> fits)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from herd import identify, sim
from herd.model import Array, HerdModel
from herd.simulate import Run

SAMPLES = 4000
SEED = 1


@dataclass(frozen=True)
class Case:
    truth: HerdModel
    run: Run
    res: identify.Identified
    out: Path

    def rms(self, x: Array) -> float:
        return float(np.sqrt((x ** 2).sum(axis=-1).mean()))

    def truth_parts(self, k: int) -> tuple[Array, Array]:
        """True (social, environment) force on agent k at the fit's steps."""
        steps = self.res.agents[k].fit.reg.steps
        return self.run.social[steps, k], self.run.env[steps, k]


def _case(tmp: Path, agents: int, preset: str, rls: bool) -> Case:
    truth, run = sim.herd_run(agents, SAMPLES, SEED, preset)
    sim.write_run(tmp, truth, run)
    read = identify.read_tracks(tmp / "tracks.csv")
    opts = identify.Options(origin=(truth.lat0, truth.lon0), figures=False,
                            rls_lambda=1.0 if rls else 0.0)
    return Case(truth, run, identify.identify(read, opts, str(tmp / "tracks.csv")), tmp)


@pytest.fixture(scope="session")
def herd3(tmp_path_factory: pytest.TempPathFactory) -> Case:
    return _case(tmp_path_factory.mktemp("herd3"), 3, "tight", rls=True)


@pytest.fixture(scope="session")
def herd10(tmp_path_factory: pytest.TempPathFactory) -> Case:
    return _case(tmp_path_factory.mktemp("herd10"), 10, "tight", rls=False)


@pytest.fixture(scope="session")
def loose3(tmp_path_factory: pytest.TempPathFactory) -> Case:
    return _case(tmp_path_factory.mktemp("loose3"), 3, "loose", rls=False)
