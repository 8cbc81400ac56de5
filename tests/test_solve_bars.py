"""When an evaluation counts as solved: the return, the reach rate, and the reach rate of
the goals not satisfied at proposal (``eval.min_nontrivial_reach_rate``)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from samples import LUNARLANDER

from hacaudit.algo.evaluate import evaluate, evaluate_during_training, passes
from hacaudit.algo.progress import TrainProgress
from hacaudit.config import EvalConfig
from hacaudit.errors import ConfigError
from hacaudit.events import EvalResult


def result(**kw) -> EvalResult:
    base = dict(step=0, episodes=5, mean_return=250.0, std_return=1.0, mean_reach_rate=0.9, solved=True,
                goals=100, nontrivial_goals=20, nontrivial_reached=15)
    return EvalResult(**{**base, **kw})


def test_the_nontrivial_bar_is_met_counted_on_goals_not_satisfied_at_proposal():
    r = result()  # 15 of 20 goals not satisfied at proposal were reached: 75%
    assert r.nontrivial_reach_rate == 0.75
    assert passes(r, 200.0, EvalConfig(min_reach_rate=0.85, min_nontrivial_reach_rate=0.75))
    assert not passes(r, 200.0, EvalConfig(min_reach_rate=0.85, min_nontrivial_reach_rate=0.76))
    # the other bars still hold on their own
    assert not passes(r, 251.0, EvalConfig(min_reach_rate=0.85, min_nontrivial_reach_rate=0.5))
    assert not passes(r, 200.0, EvalConfig(min_reach_rate=0.95, min_nontrivial_reach_rate=0.5))


def test_an_agent_whose_goals_all_hold_at_proposal_fails_the_bar_and_only_that_bar():
    r = result(nontrivial_goals=0, nontrivial_reached=0)
    assert math.isnan(r.nontrivial_reach_rate)
    assert not passes(r, 200.0, EvalConfig(min_reach_rate=0.85, min_nontrivial_reach_rate=0.01))
    assert passes(r, 200.0, EvalConfig(min_reach_rate=0.85, min_nontrivial_reach_rate=0.0))  # 0: not asked


@pytest.mark.parametrize("bad", [-0.1, 1.5])
def test_the_bar_is_a_share(bad):
    with pytest.raises(ConfigError, match="eval.min_nontrivial_reach_rate must be in"):
        EvalConfig(min_nontrivial_reach_rate=bad)


def _loaded(folder):
    from hacaudit.persist.checkpoint import load_checkpoint
    from hacaudit.runs.setup import build_agent, make_env

    cfg, state = load_checkpoint(folder / "checkpoint.pt")
    env = make_env(cfg)
    agent = build_agent(cfg, env)
    agent.load_state_dict(state["agent"])
    return cfg, env, agent


def test_an_evaluations_counts_are_the_reports_goal_lead(tmp_path):
    """The counts an evaluation solves on are the ones `hacaudit report` prints for its log."""
    from hacaudit.audit import audit_log
    from hacaudit.runs.evaluation import evaluate_checkpoint

    log = tmp_path / "eval.mcap"
    got = evaluate_checkpoint(LUNARLANDER / "checkpoint.pt", log, episodes=3, plans=False)
    agent = audit_log(log).goal_lead.by_proposer["agent"]
    assert got.goals == agent.goals > got.nontrivial_goals > 0  # this agent proposes trivial goals too
    assert got.nontrivial_goals == agent.reach_nontrivial.n
    assert got.nontrivial_reach_rate == pytest.approx(agent.reach_nontrivial.value)
    from hacaudit.events import EvalResult as Logged
    from hacaudit.recording import LogReader

    logged = [e for e in LogReader(log).events(Logged) if isinstance(e, Logged)][-1]
    assert (logged.goals, logged.nontrivial_goals, logged.nontrivial_reached) == (
        got.goals, got.nontrivial_goals, got.nontrivial_reached)


class _Sink:
    def __init__(self):
        self.events = []

    def emit(self, event):
        self.events.append(event)


def test_training_stops_only_when_the_nontrivial_bar_is_met_too():
    """The LunarLander sample solves on return and reach; a bar on its goals that were not
    satisfied at proposal above what they reach keeps it training."""
    cfg, env, agent = _loaded(LUNARLANDER)
    probe = evaluate(agent, env, cfg, episodes=cfg.eval.screen_episodes)
    rate = probe.nontrivial_reach_rate
    assert 0 < rate < 1 and probe.mean_return >= cfg.env.solved_return
    for bar, solved in ((rate, True), (np.nextafter(rate, 1.0), False)):
        c = dataclasses.replace(cfg, eval=dataclasses.replace(cfg.eval, episodes=cfg.eval.screen_episodes,
                                                              min_reach_rate=0.0, min_nontrivial_reach_rate=bar))
        p, sink = TrainProgress(env_steps=1234), _Sink()
        assert evaluate_during_training(agent, env, c, p, sink) is solved
        assert (p.stop_reason == "solved") is solved
        assert all(e.nontrivial_reach_rate == rate for e in sink.events)


def test_the_commands_say_how_often_goals_not_satisfied_at_proposal_were_reached():
    from hacaudit_cli.terminal import eval_line

    assert "(75.0% of the 20 goals not satisfied at proposal)" in eval_line(result())
    assert "not satisfied" not in eval_line(result(nontrivial_goals=0, nontrivial_reached=0))  # an older log


def test_tensorboard_shows_the_reach_of_goals_not_satisfied_at_proposal(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from hacaudit.sinks.tensorboard import TensorBoardSink

    for name, ev in (("new", result(train_steps=500)), ("old", result(nontrivial_goals=0, nontrivial_reached=0))):
        sink = TensorBoardSink(tmp_path / name)
        sink.emit(ev)
        sink.close()
        acc = EventAccumulator(str(tmp_path / name))
        acc.Reload()
        tags = set(acc.Tags()["scalars"])
        assert "eval/reach_rate" in tags
        if name == "new":
            [point] = acc.Scalars("eval/nontrivial_reach_rate")
            assert (point.step, point.value) == (500, 0.75)
        else:  # a log that does not count them has no such curve (not a curve at 0)
            assert "eval/nontrivial_reach_rate" not in tags


def test_the_results_page_says_which_runs_had_the_bar():
    import json
    from types import SimpleNamespace

    from hacaudit.audit.results import _nontrivial_bar

    def run(algo, bar=None):
        cfg = {"eval": {} if bar is None else {"min_nontrivial_reach_rate": bar}}
        return SimpleNamespace(algorithm=algo, config_json=json.dumps(cfg))

    assert _nontrivial_bar([run("hac"), run("hac-general", 0.0)]) == ""  # logs without the key: no bar
    said = _nontrivial_bar([run("hac"), run("hac-general-teacher+bc", 0.85), run("hac-general-teacher+bc", 0.85)])
    assert said == (" Runs of hac-general-teacher+bc were solved only when 85% of their goals not satisfied "
                    "at proposal were reached too.")
