"""Raising the budget of a run: ``hacaudit train --resume RUN --steps N``, and a sweep asked
for a larger budget than its finished runs had.

The budget changes nothing before it is spent, so a run that ended on its budget and
trains on to a larger one must write exactly what a run started with the larger budget
writes, and keep what it had written before (in ``RUN/ended-at-STEP/``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
from pathlib import Path

import pytest
from cli_helpers import one_line_error_in_output as one_line_error
from hacaudit_cli.main import app
from typer.testing import CliRunner

from hacaudit.audit.results.runs import find_runs, summarize_run
from hacaudit.config import TrainConfig
from hacaudit.errors import ConfigError
from hacaudit.events import RunEnded
from hacaudit.persist.resume_state import RESUME_STATE, load_resume_state
from hacaudit.recording import LogReader
from hacaudit.recording.compare import event_stream, first_difference
from hacaudit.runs.resuming import Budget
from hacaudit.runs.sweep import plan_runs, run_state, run_sweep

runner = CliRunner()
SHORT, LONG = 3000, 6000
ARGS = ["--seed", "0", "--eval-episodes", "2", "--set", "resume_every_episodes=2", "-q"]
OUTPUTS = ("train.mcap", "checkpoint.pt", "eval.mcap")


def train(out: Path, steps: int) -> Path:
    r = runner.invoke(app, ["train", *ARGS, "--steps", str(steps), "--out", str(out)])
    assert r.exit_code == 0, r.output
    return out


@pytest.fixture(scope="module")
def short_and_long(tmp_path_factory):
    """A run that ended on a budget of 3,000 env steps, and one of the same seed given 6,000."""
    root = tmp_path_factory.mktemp("budget")
    return train(root / "short", SHORT), train(root / "long", LONG)


def files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


def test_no_resume_state_is_saved_after_an_episode_the_budget_cut(short_and_long):
    """A run with a larger budget has no boundary there, so none may be resumed from."""
    for run, budget in zip(short_and_long, (SHORT, LONG)):
        _, state = load_resume_state(run / RESUME_STATE)
        progress = state["trainer"]["progress"]
        ended = next(LogReader(run / "train.mcap").events(RunEnded))
        assert ended.reason == "env steps" and ended.step == budget
        assert progress["env_steps"] < budget and progress["episodes"] % 2 == 0
        assert progress["episodes"] < ended.episodes


def test_a_raised_budget_gives_the_run_the_larger_budget_gives(short_and_long, tmp_path):
    short, long = short_and_long
    run = tmp_path / "run"
    shutil.copytree(short, run)
    before = files(run)
    r = runner.invoke(app, ["train", "--resume", str(run), "--steps", str(LONG), "-q"])
    assert r.exit_code == 0, r.output
    assert f"earlier:    {run / f'ended-at-{SHORT}'}" in r.output
    for name in ("train.mcap", "eval.mcap"):
        assert first_difference(event_stream(run / name), event_stream(long / name)) is None, name
    log = LogReader(run / "train.mcap")
    assert json.loads(log.metadata.config_json)["max_env_steps"] == LONG
    assert not log.truncated
    cfg, _ = load_resume_state(run / RESUME_STATE)
    assert cfg.max_env_steps == LONG
    # what the run had written is kept, byte for byte, as a run folder of its own
    kept = run / f"ended-at-{SHORT}"
    assert files(kept) == {n: before[n] for n in OUTPUTS}
    assert summarize_run(kept).finished and summarize_run(kept).ended.step == SHORT
    # a sweep or results page over the folder sees one run, not the kept one too
    assert find_runs([tmp_path]) == [run]
    assert find_runs([kept]) == [kept]
    # the log says where and to what budget it was resumed
    from mcap.reader import make_reader

    with open(run / "train.mcap", "rb") as f:
        resumed = [m.metadata for m in make_reader(f).iter_metadata() if m.name == "hacaudit.resumed"]
    assert len(resumed) == 1 and resumed[0]["max_env_steps"] == str(LONG)
    assert int(resumed[0]["at_step"]) < SHORT
    # and once it has ended again, resuming is a no-op
    r = runner.invoke(app, ["train", "--resume", str(run), "--steps", str(LONG), "-q"])
    assert r.exit_code == 0 and r.output.startswith("nothing to resume"), r.output


@pytest.mark.parametrize("steps", [SHORT - 500, SHORT])
def test_a_budget_that_does_not_raise_the_one_the_run_ended_on_changes_nothing(short_and_long, tmp_path, steps):
    run = tmp_path / "run"
    shutil.copytree(short_and_long[0], run)
    before = files(run)
    r = runner.invoke(app, ["train", "--resume", str(run), "--steps", str(steps), "-q"])
    if steps == SHORT:  # its own budget: the finished run is left as it is
        assert r.exit_code == 0 and r.output.startswith("nothing to resume"), r.output
    else:
        assert r.exit_code == 2 and one_line_error(r) and "--steps" in r.output, r.output
    assert files(run) == before and [p.name for p in run.iterdir() if p.is_dir()] == []


def test_resume_still_refuses_options_other_than_the_budget(short_and_long):
    r = runner.invoke(app, ["train", "--resume", str(short_and_long[0]), "--steps", "9000", "--seed", "3"])
    assert r.exit_code == 2 and one_line_error(r) and "--seed" in r.output and "--steps" not in r.output


def test_a_failed_start_puts_the_outputs_back(short_and_long, tmp_path, monkeypatch):
    from hacaudit.errors import RecordingError
    from hacaudit.runs import resuming

    run = tmp_path / "run"
    shutil.copytree(short_and_long[0], run)
    before = files(run)

    def no_disk(*args, **kwargs):
        raise RecordingError("cannot write train.mcap.resuming: No space left on device")

    monkeypatch.setattr("hacaudit.recording.open_recorder", no_disk)
    with pytest.raises(RecordingError):
        resuming.resume(run, budget=Budget(max_env_steps=LONG), final_eval=False, warn=None)
    assert files(run) == before and [p.name for p in run.iterdir() if p.is_dir()] == []


# ---- Budget.apply: when a budget can be raised, on hand-made states ---------------------------

CFG = TrainConfig(max_env_steps=1000, max_wall_s=math.inf)


def state(env_steps: int, wall_s: float = 10.0) -> dict:
    return {"trainer": {"progress": {"env_steps": env_steps}, "wall_s": wall_s}}


def ended(reason: str, step: int = 1000) -> RunEnded:
    return RunEnded(step=step, reason=reason, message="", episodes=9, solved_at_step=-1, wall_s=12.0)


def test_a_budget_raised_past_the_end_applies():
    cfg = Budget(max_env_steps=5000).apply(CFG, state(990), ended("env steps"))
    assert (cfg.max_env_steps, cfg.max_wall_s) == (5000, math.inf)
    assert dataclasses.replace(cfg, max_env_steps=1000) == CFG  # nothing else changes
    walled = dataclasses.replace(CFG, max_wall_s=60.0)
    cfg = Budget(max_wall_s=600.0).apply(walled, state(400, wall_s=59.0), ended("wall time", 410))
    assert (cfg.max_env_steps, cfg.max_wall_s) == (1000, 600.0)
    # a killed run (it has not ended) may get any budget past its resume state
    assert Budget(max_env_steps=500).apply(CFG, state(400), None).max_env_steps == 500


@pytest.mark.parametrize(("budget", "at", "end", "says"), [
    (Budget(max_env_steps=5000), 990, ended("solved", 700), "solved"),
    (Budget(max_env_steps=5000), 1000, ended("env steps"), "end of its budget"),
    (Budget(max_env_steps=400), 600, None, "nothing to train"),
    (Budget(max_env_steps=5000), 400, ended("wall time", 410), "--max-wall"),
    (Budget(max_wall_s=5.0), 400, None, "nothing to train"),
])
def test_a_budget_that_cannot_be_raised_is_a_config_error(budget, at, end, says):
    walled = dataclasses.replace(CFG, max_wall_s=60.0) if end is not None and end.reason == "wall time" else CFG
    with pytest.raises(ConfigError, match=says):
        budget.apply(walled, state(at), end)


# ---- sweeps ------------------------------------------------------------------------------------

def test_a_sweep_with_a_larger_budget_trains_its_finished_runs_on(tmp_path):
    from test_sweep import TINY

    base = dataclasses.replace(TINY, max_env_steps=900, resume_every_episodes=1)
    (run,) = plan_runs(base, ["hac-general-teacher"], [0], tmp_path / "sweep")
    assert [r.status for r in run_sweep([run])] == ["done"]
    before = files(run.folder)
    (bigger,) = plan_runs(dataclasses.replace(base, max_env_steps=1500), ["hac-general-teacher"], [0],
                          tmp_path / "sweep")
    assert run_state(bigger) == ("raise", "budget raised from 900 to 1,500 (max_env_steps)")
    other = dataclasses.replace(bigger, config_json=dataclasses.replace(
        base, max_env_steps=1500, seed=0, hac=dataclasses.replace(base.hac, H=7)).to_json())
    assert run_state(other)[0] == "conflict"  # another setting changed too: not a budget raise
    (result,) = run_sweep([bigger])
    assert result.status == "done" and result.message == "resumed", result
    (ref,) = plan_runs(dataclasses.replace(base, max_env_steps=1500), ["hac-general-teacher"], [0],
                       tmp_path / "reference")
    run_sweep([ref])
    for name in ("train.mcap", "eval.mcap"):
        assert first_difference(event_stream(run.folder / name), event_stream(ref.folder / name)) is None
    kept = run.folder / "ended-at-900"
    assert {n: b for n, b in files(kept).items()} == {n: before[n] for n in OUTPUTS}
    assert run_state(bigger)[0] == "finished"
    assert [r.status for r in run_sweep([bigger])] == ["skipped"]


def test_a_sweep_reports_a_budget_it_cannot_raise_and_keeps_the_run(tmp_path):
    from test_sweep import TINY

    base = dataclasses.replace(TINY, max_env_steps=900, resume_every_episodes=1)
    (run,) = plan_runs(base, ["hac-general-teacher"], [0], tmp_path / "sweep")
    run_sweep([run])
    (run.folder / RESUME_STATE).unlink()  # a run saved without resume states
    before = files(run.folder)
    (bigger,) = plan_runs(dataclasses.replace(base, max_env_steps=1500), ["hac-general-teacher"], [0],
                          tmp_path / "sweep")
    (result,) = run_sweep([bigger])
    assert result.status == "failed" and "remove the folder" in result.message, result
    before.pop("config.json")
    after = files(run.folder)
    after.pop("config.json")  # the sweep's record of what was asked
    assert after == before
