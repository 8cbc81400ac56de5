"""A short real training run: train -> MCAP -> read back, and the log agrees with itself."""

import dataclasses
import json
from collections import Counter

import numpy as np
import pytest

from hacaudit import runs
from hacaudit.config import EvalConfig, TrainConfig
from hacaudit.errors import ConfigError
from hacaudit.events import (
    Actor,
    EnvStep,
    EpisodeSummary,
    EvalResult,
    GoalOutcome,
    GoalProposed,
    HindsightAction,
    HindsightGoal,
    Plan,
    RunStarted,
    SubgoalPenalty,
    TrainMetrics,
)
from hacaudit.recording import LogReader


@pytest.fixture(scope="module")
def trained(short_run):
    """The session's short run (tests/conftest.py): 1,500 env steps, a 2-episode final evaluation."""
    return short_run.cfg, short_run.outcome


def events_of(path):
    return list(LogReader(path).events())


def test_train_log_holds_every_env_step_once(trained):
    cfg, outcome = trained
    events = events_of(outcome.train_log)
    assert isinstance(events[0], RunStarted)
    assert TrainConfig.from_json(events[0].config_json) == cfg
    steps = [e for e in events if isinstance(e, EnvStep)]
    assert [e.step for e in steps] == list(range(outcome.progress.env_steps))
    assert outcome.progress.env_steps == 1500


def test_episode_summaries_match_their_steps(trained):
    _, outcome = trained
    events = events_of(outcome.train_log)
    steps = [e for e in events if isinstance(e, EnvStep)]
    summaries = [e for e in events if isinstance(e, EpisodeSummary)]
    assert summaries, "at least one episode must have finished"
    for s in summaries:
        mine = [e for e in steps if e.episode == s.episode]
        assert len(mine) == s.length
        assert sum(e.reward for e in mine) == pytest.approx(s.episode_return)
        actors = Counter(e.actor for e in mine)
        assert actors[Actor.TEACHER] == s.teacher_steps
        assert actors[Actor.AGENT] == s.agent_steps


def test_goals_and_relabellings_are_consistent(trained):
    _, outcome = trained
    events = events_of(outcome.train_log)
    proposed = [e for e in events if isinstance(e, GoalProposed)]
    outcomes = [e for e in events if isinstance(e, GoalOutcome)]
    assert len(proposed) == len(outcomes)
    assert {(e.episode, e.goal_index) for e in proposed} == {(e.episode, e.goal_index) for e in outcomes}
    # a teacher goal is where the teacher's window ended, so it is reached
    assert all(o.reached for o in outcomes if o.proposer == Actor.TEACHER)
    assert any(o.proposer == Actor.TEACHER for o in outcomes)
    missed = [o for o in outcomes if not o.reached]
    assert len([e for e in events if isinstance(e, HindsightAction)]) == len(missed)
    tested = {(e.episode, e.goal_index) for e in proposed if e.subgoal_test}
    penalties = [e for e in events if isinstance(e, SubgoalPenalty)]
    assert {(p.episode, p.goal_index) for p in penalties} <= tested
    assert len([e for e in events if isinstance(e, HindsightGoal)]) >= len(outcomes)
    # the goal in force on each step is the one proposed for it
    goal_of = {(e.episode, e.goal_index): e for e in proposed}
    for s in (e for e in events if isinstance(e, EnvStep)):
        g = goal_of[(s.episode, s.goal_index)]
        assert np.array_equal(s.goal_state, g.goal_state)


def test_training_metrics_and_plans_are_recorded(trained):
    _, outcome = trained
    events = events_of(outcome.train_log)
    metrics = [e for e in events if isinstance(e, TrainMetrics)]
    assert {m.level for m in metrics} == {0, 1}
    assert all(np.isfinite(m.critic_loss) for m in metrics)
    plans = [e for e in events if isinstance(e, Plan)]
    assert [p.step for p in plans] == list(range(50, 1501, 50))
    assert all(1 <= len(p.goal_rewards) <= 10 for p in plans)


def test_eval_log_has_a_plan_at_every_step(trained):
    _, outcome = trained
    events = events_of(outcome.eval_log)
    steps = [e for e in events if isinstance(e, EnvStep)]
    plans = [e for e in events if isinstance(e, Plan)]
    assert [p.step for p in plans] == [s.step for s in steps]
    assert all(s.actor == Actor.AGENT for s in steps)
    result = [e for e in events if isinstance(e, EvalResult)]
    assert len(result) == 1 and result[0].episodes == 2
    assert result[0].train_steps == 1500


def test_evaluation_is_deterministic(trained, tmp_path):
    _, outcome = trained
    a = runs.evaluate_checkpoint(outcome.checkpoint, tmp_path / "a.mcap", episodes=2)
    b = runs.evaluate_checkpoint(outcome.checkpoint, tmp_path / "b.mcap", episodes=2)
    assert a.returns.tolist() == b.returns.tolist()
    ea = [e for e in events_of(tmp_path / "a.mcap") if not isinstance(e, RunStarted)]
    eb = [e for e in events_of(tmp_path / "b.mcap") if not isinstance(e, RunStarted)]
    assert len(ea) == len(eb)
    for x, y in zip(ea, eb):
        assert type(x) is type(y)
        for f in dataclasses.fields(x):
            assert np.array_equal(np.asarray(getattr(x, f.name)), np.asarray(getattr(y, f.name)), equal_nan=True)


def test_same_seed_trains_the_same(trained, tmp_path):
    """Two runs with one seed write the same decoded event stream (wall-clock fields aside)."""
    from hacaudit.recording.compare import event_stream, first_difference

    cfg, outcome = trained
    again = runs.train(cfg, tmp_path / "again", final_eval=False)
    assert first_difference(event_stream(outcome.train_log), event_stream(again.train_log)) is None
    other = runs.train(dataclasses.replace(cfg, seed=cfg.seed + 1), tmp_path / "other", final_eval=False)
    assert first_difference(event_stream(outcome.train_log), event_stream(other.train_log)) is not None


def test_explain_prints_a_plan_without_the_env(trained):
    import json

    from hacaudit_cli.main import app
    from typer.testing import CliRunner

    _, outcome = trained
    r = CliRunner().invoke(app, ["explain", str(outcome.checkpoint), "--state", "-0.5,0.0", "--goals", "4", "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert 1 <= len(doc["goals"]) <= 4
    assert all(len(g["state"]) == 2 for g in doc["goals"])
    r = CliRunner().invoke(app, ["explain", str(outcome.checkpoint), "--state", "-0.5"])
    assert r.exit_code == 2 and "observations have 2" in r.output


def test_a_non_finite_loss_rolls_back_and_stops(tmp_path, monkeypatch):
    import torch

    from hacaudit.agent.learner import Learner
    from hacaudit.events import RunEnded
    from hacaudit.persist.checkpoint import load_checkpoint

    def exploding_train(self, n_updates):
        with torch.no_grad():
            for p in self.critic.parameters():
                p.mul_(float("nan"))  # what a diverged update leaves behind
        return {"updates": n_updates, "critic_loss": float("nan"), "actor_loss": 0.0,
                "q_mean": float("nan"), "q_min": float("nan"), "q_max": float("nan")}

    monkeypatch.setattr(Learner, "train", exploding_train)
    cfg = TrainConfig(seed=0, max_env_steps=3000, eval=EvalConfig(episodes=1, every_episodes=1000))
    cfg = dataclasses.replace(cfg, hac=dataclasses.replace(cfg.hac, warmup_steps=100))
    outcome = runs.train(cfg, tmp_path / "run", final_eval=True)
    assert outcome.progress.stop_reason == "non-finite"
    assert outcome.final_eval is None and not (tmp_path / "run" / runs.EVAL_LOG).exists(), "no final evaluation"
    assert "level" in outcome.fault and "rolled back" in outcome.fault
    _, state = load_checkpoint(outcome.checkpoint)
    for level in ("top", "bottom"):
        for tensor in state["agent"][level]["critic"].values():
            assert torch.isfinite(tensor).all()
    end = list(LogReader(outcome.train_log).events(RunEnded))
    assert len(end) == 1 and end[0].reason == "non-finite"


def test_the_final_evaluation_follows_training_with_its_own_watchers(tmp_path):
    seen = []

    class Watch:
        def __init__(self, name):
            self.name = name

        def emit(self, event):
            seen.append((self.name, type(event).__name__))

        def close(self):
            pass

    cfg = TrainConfig(seed=0, max_env_steps=300, eval=EvalConfig(episodes=1, every_episodes=1000))
    final = runs.FinalEval(watchers=(Watch("eval"),),
                           on_trained=lambda o: seen.append(("trained", o.progress.env_steps)))
    outcome = runs.train(cfg, tmp_path / "run", final_eval=final, watchers=(Watch("train"),), warn=None)
    i = seen.index(("trained", 300))
    assert {n for n, _ in seen[:i]} == {"train"} and seen[i - 1] == ("train", "RunEnded")
    assert {n for n, _ in seen[i + 1:]} == {"eval"} and seen[-1] == ("eval", "EvalResult")
    assert outcome.final_eval is not None and outcome.eval_log == tmp_path / "run" / runs.EVAL_LOG


def test_a_run_can_judge_its_checkpoint_on_held_out_seeds(tmp_path):
    """eval.held_out_episodes: the checkpoint evaluated again, on env seeds 2**31 + i, into
    held_out.mcap; the train command says so. Without it no such file is written."""
    from cli_helpers import invoke

    from hacaudit.audit.results.runs import summarize_run
    from hacaudit.run_files import HELD_OUT_LOG
    folder = tmp_path / "run"
    r = invoke("train", "--steps", "300", "--eval-episodes", "1", "--set", "eval.held_out_episodes=2",
               "--out", folder, "--quiet")
    assert r.exit_code == 0, r.output
    assert f"held out:   {folder / HELD_OUT_LOG}" in r.stdout.replace("\n", "")
    log = LogReader(folder / HELD_OUT_LOG)
    assert TrainConfig.from_json(log.metadata.config_json).eval.seed_offset == runs.HELD_OUT_SEEDS
    [held] = [e for e in log.events(EvalResult) if isinstance(e, EvalResult)]
    assert held.episodes == 2
    assert sum(isinstance(e, Plan) for e in log.events()) > 0  # recorded with its plans, as eval.mcap is
    assert summarize_run(folder, explain=True).held_out[1].episodes == 2
    # the file is one of the run's outputs: a new run into the folder must not replace it silently
    for p in folder.iterdir():
        if p.name != HELD_OUT_LOG:
            p.unlink()
    again = invoke("train", "--steps", "300", "--eval-episodes", "1", "--out", folder, "--quiet")
    assert again.exit_code == 2 and HELD_OUT_LOG in again.stderr
    plain = tmp_path / "plain"
    assert invoke("train", "--steps", "300", "--eval-episodes", "1", "--out", plain, "--quiet").exit_code == 0
    assert not (plain / HELD_OUT_LOG).exists()
    # --overwrite without held-out episodes: the old held-out log, of other weights, goes
    again = invoke("train", "--steps", "300", "--eval-episodes", "1", "--out", folder, "--quiet", "--overwrite")
    assert again.exit_code == 0 and not (folder / HELD_OUT_LOG).exists()
    assert summarize_run(folder, explain=True).held_out is None


def test_a_run_can_probe_its_final_evaluation(tmp_path):
    """eval.probe_samples: after the final evaluation, eval.mcap is probed into
    eval.probe.mcap, exactly as ``hacaudit probe CKPT eval.mcap --samples N --seed 0`` does,
    and its report has the sensitivity section. A new run into the folder (--overwrite)
    without a probe removes the old one, which would otherwise be read as the new
    evaluation's."""
    from cli_helpers import invoke
    from test_golden import events

    from hacaudit.run_files import EVAL_PROBE_LOG

    folder = tmp_path / "run"
    r = invoke("train", "--steps", "300", "--eval-episodes", "1", "--set", "eval.probe_samples=7",
               "--out", folder, "--quiet")
    assert r.exit_code == 0, r.output
    assert f"probe:      {folder / EVAL_PROBE_LOG}" in r.stdout.replace("\n", "")
    probed = [e for e in LogReader(folder / EVAL_PROBE_LOG).events() if type(e).__name__ == "ProbeResult"]
    assert len(probed) == 7 * 3  # each sampled state at the three default noise scales
    again = invoke("probe", folder / "checkpoint.pt", folder / "eval.mcap", "--samples", "7", "--seed", "0",
                   "--out", tmp_path / "again.probe.mcap")
    assert again.exit_code == 0, again.output
    assert events(folder / EVAL_PROBE_LOG)[1:] == events(tmp_path / "again.probe.mcap")[1:]  # RunStarted aside
    rep = invoke("report", folder / "eval.mcap", "--format", "json")
    assert rep.exit_code == 0 and json.loads(rep.stdout)["sensitivity"] is not None
    # a probe is one of the run's outputs: kept from a new run, removed by --overwrite
    assert invoke("train", "--steps", "300", "--eval-episodes", "1", "--out", folder, "--quiet").exit_code == 2
    plain = invoke("train", "--steps", "300", "--eval-episodes", "1", "--out", folder, "--quiet", "--overwrite")
    assert plain.exit_code == 0, plain.output
    assert not (folder / EVAL_PROBE_LOG).exists() and "probe:" not in plain.stdout
    with pytest.raises(ConfigError, match="eval.probe_samples must be 0"):
        EvalConfig(probe_samples=-1)


def test_held_out_episodes_cannot_be_negative():
    from hacaudit.errors import ConfigError

    with pytest.raises(ConfigError, match="eval.held_out_episodes must be 0"):
        EvalConfig(held_out_episodes=-1)
