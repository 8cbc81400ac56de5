"""sample_logs/ (made by scripts/make_sample_logs.py): real logs that the audits read,
and the checkpoints that made them."""

from __future__ import annotations

import json

import numpy as np
import pytest
from cli_helpers import invoke
from samples import LUNARLANDER, MOUNTAINCAR, SAMPLES

from hacaudit import runs
from hacaudit.config import TrainConfig
from hacaudit.events import EnvStep, EpisodeSummary, EvalResult, Plan, RunEnded
from hacaudit.recording import LogReader

MC, LL = MOUNTAINCAR, LUNARLANDER


def test_the_samples_are_there_and_small():
    for f in ("train.mcap", "eval.mcap", "checkpoint.pt"):
        assert (MC / f).is_file(), f"missing {MC / f}: python scripts/make_sample_logs.py"
    for f in ("eval.mcap", "checkpoint.pt"):
        assert (LL / f).is_file(), f"missing {LL / f}: python scripts/make_sample_logs.py"
    total = sum(p.stat().st_size for p in SAMPLES.rglob("*") if p.is_file())
    assert total < 10e6, f"sample_logs/ holds {total / 1e6:.1f} MB"


def test_mountaincar_training_log_is_a_finished_solved_run():
    log = LogReader(MC / "train.mcap")
    cfg = TrainConfig.from_json(log.metadata.config_json)
    assert cfg.env.env_id == "MountainCarContinuous-v0" and cfg.teacher_enabled
    ended = [e for e in log.events(RunEnded)]
    assert len(ended) == 1 and ended[0].reason in ("solved", "env steps")
    assert any(True for _ in log.events(EvalResult))


@pytest.mark.parametrize("folder,episodes", [(MC, 100), (LL, None)])
def test_reports_of_the_samples(folder, episodes):
    r = invoke("report", folder / "eval.mcap", "--format", "json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["meta"]["truncated"] is False
    if episodes:
        assert doc["meta"]["episodes"] == episodes
    # a plan at every evaluation step
    log = LogReader(folder / "eval.mcap")
    steps = [e.step for e in log.events(EnvStep)]
    plans = [e.step for e in log.events(Plan)]
    assert steps and plans == steps


def test_the_mountaincar_sample_passes_the_gate_and_explains():
    r = invoke("check", MC / "eval.mcap", "--min-reach-rate", "0.9")
    assert r.exit_code == 0, r.output
    r = invoke("explain", MC / "checkpoint.pt", "--state", "-0.5,0.0")
    assert r.exit_code == 0 and "g1: reach" in r.output


@pytest.mark.parametrize("folder", [MC, LL])
def test_the_checkpoint_made_the_evaluation_log(folder, tmp_path):
    """Evaluating the sample checkpoint again gives the logged first episode, step for step."""
    logged = [e for e in LogReader(folder / "eval.mcap").events([EpisodeSummary, EnvStep])]
    first = [e for e in logged if e.episode == 0]
    runs.evaluate_checkpoint(folder / "checkpoint.pt", tmp_path / "again.mcap", episodes=1)
    again = [e for e in LogReader(tmp_path / "again.mcap").events([EpisodeSummary, EnvStep])]
    assert len(again) == len(first)
    for a, b in zip(again, first):
        assert type(a) is type(b)
        if isinstance(a, EnvStep):
            assert np.array_equal(a.state, b.state) and np.array_equal(a.action, b.action)
        else:
            assert a.episode_return == b.episode_return and a.length == b.length


def test_held_out_evaluation_uses_seeds_training_never_drew(tmp_path):
    """--seed-offset 2**31: episode i resets with seed 2**31 + i, above every training seed."""
    out = tmp_path / "held_out.mcap"
    r = invoke("eval", MC / "checkpoint.pt", "--episodes", "3", "--seed-offset", str(runs.HELD_OUT_SEEDS),
               "--out", out, "-q")
    assert r.exit_code == 0, r.output
    log = LogReader(out)
    assert TrainConfig.from_json(log.metadata.config_json).eval.seed_offset == 2**31
    held = [e.state for e in log.events(EnvStep) if e.t == 0]
    usual = [e.state for e in LogReader(MC / "eval.mcap").events(EnvStep) if e.t == 0][:3]
    assert len(held) == 3 and not any(np.array_equal(a, b) for a, b in zip(held, usual))
