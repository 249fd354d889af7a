"""Campaigns on a 2-worker local Dask cluster: every task's run directory and
row; a task that cannot finish is recorded with its error while the rest
complete; a worker killed mid-campaign loses nothing; a rerun skips what is
complete; bad campaign files stop before anything runs, naming the file, the
field and what was expected."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest

from hil import campaign
from hil.campaigns import campaign_file, campaign_results, campaign_task
from hil.campaigns.campaign_file import CampaignError

SMALL = """
name = "small"
mode = "demo"
scenarios = ["swarmbot-sim16"]
seeds = [1, 2]
steps = 3
timeout_s = 600

[[variant]]
name = "plain"

[[variant]]
name = "gamma-half"
set = {"controller.gamma" = 0.5}

[[variant]]
name = "too-slow"
timeout_s = 0.05

[series]
columns = ["fw_param_error"]

[sweep]
metrics = ["metrics.firmware.param_error_final"]
"""


def _write(tmp: Path, text: str, name: str = "c.toml") -> Path:
    p = tmp / name
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def small_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, int, float]:
    tmp = tmp_path_factory.mktemp("campaign")
    f = _write(tmp, SMALL)
    out = tmp / "out"
    t0 = time.monotonic()
    rc = campaign.main(["--campaign", str(f), "--out", str(out), "--workers", "2",
                        "--no-progress"])
    return f, out, rc, time.monotonic() - t0


def test_every_task_has_its_run_and_row(small_run: tuple[Path, Path, int, float]) -> None:
    _, out, rc, _ = small_run
    assert rc == 1  # the too-slow variant did not complete
    t = pq.read_table(out / "campaign.parquet").to_pylist()
    assert len(t) == 6 and (out / "campaign.csv").is_file()
    by = {(r["variant"], r["seed"]): r for r in t}
    for v in ("plain", "gamma-half"):
        for seed in (1, 2):
            r = by[(v, seed)]
            assert r["status"] == "ok" and r["reference_check.passed"] == 1.0, r
            run = out / "runs" / f"swarmbot-sim16__{v}__seed{seed}"
            s = json.loads((run / "summary.json").read_text())
            # the row holds the run's own numbers, and the run its own seed
            assert s["seed"] == seed and s["steps"] == 3
            assert r["metrics.firmware.param_error_final"] == \
                s["metrics"]["firmware"]["param_error_final"]
    # the override reached the run (and only its variant's runs)
    gam = {v: json.loads((out / "runs" / f"swarmbot-sim16__{v}__seed1" / "summary.json")
                         .read_text())["controller"]["gamma"] for v in ("plain", "gamma-half")}
    assert gam == {"plain": 1.0, "gamma-half": 0.5}
    # different seeds start differently: the runs are not copies
    assert by[("plain", 1)]["metrics.firmware.param_error_final"] != \
        by[("plain", 2)]["metrics.firmware.param_error_final"]


def test_a_task_that_cannot_finish_is_recorded_and_the_rest_complete(
        small_run: tuple[Path, Path, int, float]) -> None:
    _, out, _, _ = small_run
    c = json.loads((out / "campaign.json").read_text())
    assert c["ok"] == 4 and len(c["failed"]) == 2, c
    assert {f["status"] for f in c["failed"]} == {"timeout"}
    assert all("no result within 0.05 s" in f["error"] for f in c["failed"])
    sweep = json.loads((out / "sweep.json").read_text())["swarmbot-sim16"]
    assert sweep["first_failing_variant"] == "too-slow"
    assert [(e["variant"], e["passed"], e["runs"]) for e in sweep["variants"]] == [
        ("plain", 2, 2), ("gamma-half", 2, 2), ("too-slow", 0, 2)]
    assert (out / "series_fw_param_error.png").is_file() and (out / "sweep.png").is_file()


def test_rerun_skips_what_is_complete(small_run: tuple[Path, Path, int, float]) -> None:
    f, out, _, _ = small_run
    recs = {p.parent.name: p.stat().st_mtime_ns for p in (out / "runs").glob("*/task.json")}
    camp = campaign_file.load(f)
    todo, done = campaign.pending(camp, out)
    assert len(done) == 4 and {t.variant.name for t in todo} == {"too-slow"}
    # without the slow variant nothing is left to run: the campaign does not
    # start a cluster and every record stays as it was
    g = _write(out.parent, SMALL.split('[[variant]]\nname = "too-slow"')[0]
               + '[series]\ncolumns = ["fw_param_error"]\n', "c2.toml")
    rc = campaign.main(["--campaign", str(g), "--out", str(out), "--no-progress"])
    assert rc == 0
    c = json.loads((out / "campaign.json").read_text())
    assert (c["tasks"], c["skipped_complete"], c["ok"]) == (4, 4, 4)
    for name, mtime in recs.items():
        if "too-slow" not in name:
            assert (out / "runs" / name / "task.json").stat().st_mtime_ns == mtime, name


def test_a_killed_worker_loses_nothing(tmp_path: Path) -> None:
    f = _write(tmp_path, SMALL.split("[[variant]]")[0].replace("seeds = [1, 2]",
                                                               "seeds = [1, 2, 3, 4]"))
    camp = campaign_file.load(f)
    out = tmp_path / "out"
    killed: list[int] = []

    def kill_one(client: Any) -> None:
        # once a task is running on some worker, SIGKILL that worker's process
        def watch() -> None:
            deadline = time.monotonic() + 60.0
            while time.monotonic() < deadline and not killed:
                busy = client.processing()
                for addr, keys in busy.items():
                    if keys:
                        pid = client.run(os.getpid, workers=[addr])[addr]
                        os.kill(pid, signal.SIGKILL)
                        killed.append(pid)
                        return
                time.sleep(0.05)

        threading.Thread(target=watch, daemon=True).start()

    recs = campaign.run_on_dask(list(camp.tasks), out, camp.timeout_s, None, 2,
                                on_client=kill_one)
    assert killed, "no worker was killed (no task seen running)"
    assert sorted(r["seed"] for r in recs) == [1, 2, 3, 4]
    assert all(r["status"] == "ok" for r in recs), [(r["seed"], r["error"]) for r in recs]
    assert all((out / "runs" / r["run_name"] / "summary.json").is_file() for r in recs)


@pytest.mark.parametrize(("text", "field", "expected"), [
    ('name = "x"\nscenarios = ["nope"]\nseeds = [1]\n', "scenarios[0]", "a scenario of"),
    ('name = "x"\nscenarios = ["swarmbot-sim16"]\nseeds = [1]\ncolour = 1\n', "colour",
     "unknown key"),
    ('name = "x"\nscenarios = ["swarmbot-sim16"]\nseeds = {first = 3, count = 0}\n',
     "seeds.count", "an empty seed range runs nothing"),
    ('name = "x"\nscenarios = ["swarmbot-sim16"]\nseeds = []\n', "seeds", "non-empty"),
    ('name = "x"\nscenarios = ["swarmbot-sim16"]\n', "seeds", "missing"),
    ('name = "x"\nmode = "batch"\nscenarios = ["swarmbot-sim16"]\nseeds = [1]\n', "mode",
     "one of"),
    ('name = "x"\nmode = "demo"\nscenarios = ["swarmbot-sim16"]\nseeds = [1]\n'
     '[[variant]]\ninject = ["radio_loss=0.1"]\n', "variant[0].inject", "none with mode"),
    ('name = "x"\nscenarios = ["swarmbot-sim16"]\nseeds = [1]\n'
     '[[variant]]\ninject = ["radio_loss=2"]\n', "variant[0] (v0) on swarmbot-sim16",
     "a valid run"),
    ('name = "x"\nscenarios = ["swarmbot-sim16"]\nseeds = [1]\n'
     '[[variant]]\nfaults = ["3:explode:10"]\n', "variant[0] (v0) on swarmbot-sim16",
     "ROBOT:kill|revive|signal"),
    ('name = "x"\nscenarios = ["swarmbot-sim16"]\nseeds = [1]\n'
     '[[variant]]\nset = {"controller.gamma" = -1.0}\n', "variant[0] (v0) on swarmbot-sim16",
     "controller.gamma"),
    ('name = "x"\nmode = "demo"\nscenarios = ["swarmbot-light16"]\nseeds = [1]\n', "mode",
     "light field"),
    ('name = "x"\nmode = "demo"\nscenarios = ["quad3-failures"]\nseeds = [1]\n', "mode",
     "Algorithm 2"),
    ('name = "x"\nscenarios = ["ch4-basic"]\nseeds = [1]\n', "mode", "continuous-time"),
    ('name = "x"\nscenarios = ["swarmbot-sim16"]\nseeds = [1]\ntarget = "z80"\n', "target",
     "one of"),
    ('name = "x"\nmode = "demo"\nscenarios = ["swarmbot-sim16"]\nseeds = [1]\n'
     'target = "cortex-m3"\n', "target", "'host' with mode = 'demo'"),
    ('name = "x"\nscenarios = ["sim20-basic"]\nseeds = [1]\n[compare]\na = "sim20-basic"\n'
     'b = "sim20-consensus"\nmetrics = ["m"]\n', "compare.b", "the campaign's scenarios"),
    ('name = "x"\nscenarios = ["swarmbot-sim16"]\nseeds = [1]\nreference = false\n',
     "reference", "with mode = 'hil'"),
    ('name = "x"\nmode = "demo"\nscenarios = ["swarmbot-sim16"]\nseeds = [1]\n'
     'reference = "no"\n', "reference", "true or false"),
])
def test_bad_campaign_file(tmp_path: Path, text: str, field: str, expected: str) -> None:
    f = _write(tmp_path, text)
    with pytest.raises(CampaignError) as e:
        campaign_file.load(f)
    msg = str(e.value)
    assert str(f) in msg and f"'{field}'" in msg and expected in msg, msg
    # and the program says so and runs nothing
    assert campaign.main(["--campaign", str(f), "--out", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists()


def test_demo_without_reference(tmp_path: Path) -> None:
    """reference = false runs make demo with --no-reference and keys its
    tasks apart; absent, the command and the key are as before."""
    base = 'name = "x"\nmode = "demo"\nscenarios = ["swarmbot-sim16"]\nseeds = [1]\n'
    plain = campaign_file.load(_write(tmp_path, base)).tasks[0]
    off = campaign_file.load(_write(tmp_path, base + "reference = false\n", "d.toml")).tasks[0]
    assert "--no-reference" in campaign_task.program(off)
    assert "--no-reference" not in campaign_task.program(plain)
    assert off.key != plain.key
    assert plain.key == replace(plain, reference=True).key


def test_shipped_campaigns_load() -> None:
    for name in ("sec4-8", "faults", "fig6-7"):
        c = campaign_file.load(name)
        assert c.tasks and len({t.run_name for t in c.tasks}) == len(c.tasks)
    assert len(campaign_file.load("sec4-8").tasks) == 40
    assert len(campaign_file.load("faults").tasks) == 27
    assert len(campaign_file.load("fig6-7").tasks) == 20


def test_paired_difference_against_closed_form() -> None:
    # d = (1, 2, 3): mean 2, sd 1, t(0.975, 2) = 4.302653, half-width 4.3027/sqrt 3
    r = campaign_results.paired([2.0, 4.0, 6.0], [1.0, 2.0, 3.0])
    assert r["n"] == 3 and r["mean_diff"] == pytest.approx(2.0)
    assert r["sd_diff"] == pytest.approx(1.0)
    assert r["ci95_high"] - 2.0 == pytest.approx(4.302653 / 3**0.5, rel=1e-6)


def test_missing_or_unparsable_campaign_file(tmp_path: Path) -> None:
    with pytest.raises(CampaignError, match=r"'\(file\)'.*an existing campaign file; known: "
                       r"\[.*'sec4-8'"):
        campaign_file.load("no-such-campaign")
    bad = _write(tmp_path, 'name = "x\n')
    with pytest.raises(CampaignError, match=r"'\(syntax\)'.*valid TOML"):
        campaign_file.load(bad)
