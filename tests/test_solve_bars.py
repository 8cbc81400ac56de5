"""When an evaluation counts as solved: the return, the reach rate, the reach rate of the
goals not satisfied at proposal (``eval.min_nontrivial_reach_rate``) and the reliability
of its plans at goals 2 and 3 (``eval.min_reliability_k2``, ``eval.min_reliability_k3``)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from samples import LUNARLANDER, MOUNTAINCAR

from hacaudit.algo.evaluate import evaluate, evaluate_during_training
from hacaudit.algo.progress import TrainProgress
from hacaudit.config import EvalConfig, TrainConfig
from hacaudit.errors import ConfigError
from hacaudit.events import EvalResult
from hacaudit.solved import passes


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
    with pytest.raises(ConfigError, match="eval.min_nontrivial_share must be in"):
        EvalConfig(min_nontrivial_share=bad)


def test_the_share_bar_counts_how_often_goals_ask_for_a_move():
    """20 of 100 goals were not satisfied at proposal: 20%, whatever became of them."""
    r = result()
    assert r.nontrivial_share == 0.2
    assert passes(r, 200.0, EvalConfig(min_reach_rate=0.85, min_nontrivial_share=0.2))
    assert not passes(r, 200.0, EvalConfig(min_reach_rate=0.85, min_nontrivial_share=0.21))
    # reaching every such goal does not make up for proposing too few
    assert not passes(result(nontrivial_reached=20), 200.0, EvalConfig(min_reach_rate=0.85, min_nontrivial_share=0.5))
    # an evaluation that counted no goal (a log of schema 1.2) fails a bar above 0, not one of 0
    old = result(goals=0, nontrivial_goals=0, nontrivial_reached=0)
    assert math.isnan(old.nontrivial_share)
    assert not passes(old, 200.0, EvalConfig(min_reach_rate=0.85, min_nontrivial_share=0.01))
    assert passes(old, 200.0, EvalConfig(min_reach_rate=0.85))


def test_the_results_page_says_which_runs_had_the_share_bar():
    import json
    from types import SimpleNamespace

    from hacaudit.audit.results.words import bars as _bars

    def run(algo, **ev):
        return SimpleNamespace(algorithm=algo, config_json=json.dumps({"eval": ev}))

    assert _bars([run("hac"), run("hac-general", min_nontrivial_share=0.0)], "share") == ""
    assert _bars([run("hac"), run("hac-general-teacher+bc", min_nontrivial_share=0.4)], "share") == (
        " Runs of hac-general-teacher+bc were solved only when at least 40% of their goals were not satisfied "
        "at proposal.")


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
                                                              min_reach_rate=0.0, min_nontrivial_reach_rate=bar,
                                                              confirm_episodes=0))  # tests/test_confirm.py
        p, sink = TrainProgress(env_steps=1234), _Sink()
        assert evaluate_during_training(agent, env, c, p, sink) is solved
        assert (p.stop_reason == "solved") is solved
        assert all(e.nontrivial_reach_rate == rate for e in sink.events)


def test_training_stops_only_when_the_share_bar_is_met_too():
    """A bar on the share of the LunarLander sample's goals not satisfied at proposal above
    that share keeps it training; at exactly that share it stops."""
    cfg, env, agent = _loaded(LUNARLANDER)
    share = evaluate(agent, env, cfg, episodes=cfg.eval.screen_episodes).nontrivial_share
    assert 0 < share < 1
    for bar, solved in ((share, True), (np.nextafter(share, 1.0), False)):
        c = dataclasses.replace(cfg, eval=dataclasses.replace(
            cfg.eval, episodes=cfg.eval.screen_episodes, min_reach_rate=0.0, min_nontrivial_reach_rate=0.0,
            min_reliability_k2=0.0, min_reliability_k3=0.0, min_nontrivial_share=bar, confirm_episodes=0))
        p, sink = TrainProgress(env_steps=1234), _Sink()
        assert evaluate_during_training(agent, env, c, p, sink) is solved
        assert all(e.nontrivial_share == share for e in sink.events)


def test_the_commands_say_how_often_goals_not_satisfied_at_proposal_were_reached():
    from hacaudit_cli.terminal import eval_line

    assert "(75.0% of the 20 goals not satisfied at proposal)" in eval_line(result(), TrainConfig())
    assert "not satisfied" not in eval_line(result(nontrivial_goals=0, nontrivial_reached=0), TrainConfig())  # an older log


def tensorboard_of(folder, event):
    """The scalars TensorBoard reads back after a sink was told ``event``."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from hacaudit.sinks.tensorboard import TensorBoardSink

    sink = TensorBoardSink(folder)
    sink.emit(event)
    sink.close()
    acc = EventAccumulator(str(folder))
    acc.Reload()
    return acc


def test_tensorboard_shows_the_reach_of_goals_not_satisfied_at_proposal(tmp_path):
    for name, ev in (("new", result(train_steps=500)), ("old", result(nontrivial_goals=0, nontrivial_reached=0))):
        acc = tensorboard_of(tmp_path / name, ev)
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

    from hacaudit.audit.results.words import bars as _bars

    def run(algo, bar=None):
        cfg = {"eval": {} if bar is None else {"min_nontrivial_reach_rate": bar}}
        return SimpleNamespace(algorithm=algo, config_json=json.dumps(cfg))

    assert _bars([run("hac"), run("hac-general", 0.0)], "nontrivial") == ""  # logs without the key: no bar
    said = _bars([run("hac"), run("hac-general-teacher+bc", 0.85), run("hac-general-teacher+bc", 0.85)], "nontrivial")
    assert said == (" Runs of hac-general-teacher+bc were solved only when 85% of their goals not satisfied "
                    "at proposal were reached too.")


# ---------------------------------------------------------------- plan reliability bars

def planned(**kw) -> EvalResult:
    """Goal 2 realised 6 of 8 (75%), goal 3 3 of 6 (50%)."""
    return result(plan_goals_evaluated=(10, 8, 6, 0), plan_goals_realised=(9, 6, 3, 0), **kw)


@pytest.mark.parametrize("terminated, want", [
    (False, ([3, 1, 0, 0], [2, 1, 0, 0])),  # windows past a time-limit end do not count
    (True, ([3, 3, 1, 0], [2, 2, 0, 0])),  # after termination every goal of a plan counts
])
def test_reliability_counts_by_hand(terminated, want):
    """A walk s_t = t (thresholds 0.5, H = 2, T = 6) and three plans whose fate is known:
    from t = 0 [2, 4, 9] (goals 1 and 2 come true at t = 2 and 4; 9 never), from t = 1
    [6, 7] (6 is due by t = 5 and comes at t = 6: the plan breaks at goal 1), from t = 2
    [3, 5] (true at t = 3 and 5; goal 2's window (2, 8] runs past T)."""
    from hacaudit.envs.plan_goals import (
        plan_goals_evaluated,
        plan_goals_in_order,
        reliability_counts,
    )

    nan = np.nan
    states = np.arange(7.0)[:, None]
    goals = np.array([[2, 4, 9], [6, 7, nan], [3, 5, nan]])[:, :, None]
    times, lengths = np.array([0, 1, 2]), np.array([3, 2, 2])
    tau, _ = plan_goals_in_order(states, np.zeros(7), times, goals, np.full((3, 3), nan), lengths, 2,
                                 np.array([0.5]))
    assert tau.tolist() == [[2, 4, -1], [-1, -1, -1], [3, 5, -1]]
    evaluated = plan_goals_evaluated(times, lengths, 3, 2, 6, terminated)
    got = reliability_counts(tau, evaluated, 4)
    assert (got[0].tolist(), got[1].tolist()) == want


def test_reliability_is_realised_over_evaluated_by_position():
    r = planned()
    assert (r.reliability(1), r.reliability(2), r.reliability(3)) == (0.9, 0.75, 0.5)
    assert math.isnan(r.reliability(4))  # no goal 4 evaluated
    assert math.isnan(r.reliability(5)) and math.isnan(result().reliability(2))  # not counted: no plans


def test_each_reliability_bar_holds_on_its_own():
    base = dict(min_reach_rate=0.85)
    assert passes(planned(), 200.0, EvalConfig(**base, min_reliability_k2=0.75, min_reliability_k3=0.5))
    assert not passes(planned(), 200.0, EvalConfig(**base, min_reliability_k2=np.nextafter(0.75, 1.0)))
    assert not passes(planned(), 200.0, EvalConfig(**base, min_reliability_k3=np.nextafter(0.5, 1.0)))
    assert passes(planned(), 200.0, EvalConfig(**base, min_reliability_k3=0.5))  # goal 2 not asked
    # the other bars still hold on their own
    assert not passes(planned(), 251.0, EvalConfig(**base, min_reliability_k2=0.5))
    assert not passes(planned(mean_reach_rate=0.8), 200.0, EvalConfig(**base, min_reliability_k2=0.5))


def test_an_evaluation_that_could_not_measure_its_plans_fails_a_reliability_bar():
    assert passes(result(), 200.0, EvalConfig(min_reach_rate=0.85))  # no plans, no bar: solved
    assert not passes(result(), 200.0, EvalConfig(min_reach_rate=0.85, min_reliability_k2=0.01))
    no_goal3 = result(plan_goals_evaluated=(10, 8, 0), plan_goals_realised=(9, 8, 0))
    assert passes(no_goal3, 200.0, EvalConfig(min_reach_rate=0.85, min_reliability_k2=1.0))
    assert not passes(no_goal3, 200.0, EvalConfig(min_reach_rate=0.85, min_reliability_k3=0.01))


@pytest.mark.parametrize("name", ["min_reliability_k2", "min_reliability_k3"])
@pytest.mark.parametrize("bad", [-0.1, 1.5])
def test_the_reliability_bars_are_shares(name, bad):
    with pytest.raises(ConfigError, match=f"eval.{name} must be in"):
        EvalConfig(**{name: bad})


def test_only_a_reliability_bar_makes_an_unrecorded_evaluation_plan():
    assert EvalConfig().plan_positions == 0
    assert EvalConfig(min_reliability_k2=0.7).plan_positions == 2
    assert EvalConfig(min_reliability_k3=0.5).plan_positions == 3


@pytest.mark.parametrize("sample", [LUNARLANDER, MOUNTAINCAR], ids=["lunarlander", "mountaincar"])
def test_an_evaluations_plan_counts_are_the_reports_reliability(tmp_path, sample):
    """The counts an evaluation solves on are the ones `hacaudit report` prints for its log,
    at every plan position, and an evaluation that records nothing counts the same."""
    from hacaudit.audit import audit_log
    from hacaudit.events import EvalResult as Logged
    from hacaudit.recording import LogReader
    from hacaudit.runs.evaluation import evaluate_checkpoint

    log = tmp_path / "eval.mcap"
    got = evaluate_checkpoint(sample / "checkpoint.pt", log, episodes=3)
    per_k = audit_log(log).reliability.per_k
    assert len(got.plan_goals_evaluated) >= len(per_k) >= 3
    for k, at in enumerate(per_k, start=1):
        assert (got.plan_goals_evaluated[k - 1], got.plan_goals_realised[k - 1]) == (at.realised.n, at.realised.total)
    assert 0 < got.plan_goals_realised[1] < got.plan_goals_evaluated[1]  # goal 2 neither always nor never
    [logged] = [e for e in LogReader(log).events(Logged) if isinstance(e, Logged)]
    assert (logged.plan_goals_evaluated, logged.plan_goals_realised) == (
        got.plan_goals_evaluated, got.plan_goals_realised)

    cfg, env, agent = _loaded(sample)
    bare = dataclasses.replace(cfg, eval=dataclasses.replace(cfg.eval, min_reliability_k2=0.5))
    alone = evaluate(agent, env, bare, episodes=3)  # no sink: plans made for the bar only
    assert (alone.plan_goals_evaluated, alone.plan_goals_realised) == (
        got.plan_goals_evaluated, got.plan_goals_realised)
    no_bars = dataclasses.replace(cfg, eval=dataclasses.replace(cfg.eval, min_reliability_k2=0.0,
                                                                  min_reliability_k3=0.0))
    assert evaluate(agent, env, no_bars, episodes=1).plan_goals_evaluated == ()  # no bar, no sink: no plans


def test_training_stops_only_when_its_plans_come_true_often_enough():
    """A bar on goal 2 of the LunarLander sample's plans above what they realise keeps it
    training; at exactly that share it stops."""
    cfg, env, agent = _loaded(LUNARLANDER)
    n = cfg.eval.screen_episodes
    probe = evaluate(agent, env, dataclasses.replace(cfg, eval=dataclasses.replace(cfg.eval, min_reliability_k2=0.5)),
                     episodes=n)
    rate = probe.reliability(2)
    assert 0 < rate < 1 and probe.mean_return >= cfg.env.solved_return
    for bar, solved in ((rate, True), (np.nextafter(rate, 1.0), False)):
        c = dataclasses.replace(cfg, eval=dataclasses.replace(cfg.eval, episodes=n, min_reach_rate=0.0,
                                                              min_nontrivial_reach_rate=0.0,
                                                              min_reliability_k2=bar, confirm_episodes=0))
        p, sink = TrainProgress(env_steps=1234), _Sink()
        assert evaluate_during_training(agent, env, c, p, sink) is solved
        assert (p.stop_reason == "solved") is solved
        # the screen, and only when it passes the full evaluation (the same episodes here)
        assert [e.reliability(2) for e in sink.events] == [rate] * (2 if solved else 1)


def test_the_commands_say_how_often_plan_goals_came_true():
    from hacaudit_cli.terminal import eval_line

    assert "plan goal 2 75.0% (n = 8), goal 3 50.0% (n = 6) realised" in eval_line(planned(), TrainConfig())
    assert "plan goal" not in eval_line(result(), TrainConfig())  # no plans made (or an older log)


def test_tensorboard_shows_plan_reliability_where_plans_were_made(tmp_path):
    for name, ev in (("plans", planned(train_steps=500)), ("none", result(train_steps=500))):
        acc = tensorboard_of(tmp_path / name, ev)
        tags = set(acc.Tags()["scalars"])
        if name == "plans":
            assert [(p.step, p.value) for p in acc.Scalars("eval/reliability_k2")] == [(500, 0.75)]
            assert [(p.step, p.value) for p in acc.Scalars("eval/reliability_k3")] == [(500, 0.5)]
        else:
            assert not {"eval/reliability_k2", "eval/reliability_k3"} & tags


def test_the_results_page_says_which_runs_had_plan_bars():
    import json
    from types import SimpleNamespace

    from hacaudit.audit.results.words import bars as _bars

    def run(algo, **bars):
        return SimpleNamespace(algorithm=algo, config_json=json.dumps({"eval": bars}))

    assert _bars([run("hac"), run("hac-general", min_reliability_k2=0.0)], "plans") == ""
    said = _bars([run("hac"), run("hac-general-teacher+bc", min_reliability_k2=0.7, min_reliability_k3=0.5)], "plans")
    assert said == (" Runs of hac-general-teacher+bc were solved only when their plans came true too: "
                    "goal 2 70% of the time and goal 3 50% of the time (plan reliability).")
    assert _bars([run("hac", min_reliability_k3=0.5)], "plans") == (  # every run of the section had it
        " Runs of every algorithm were solved only when their plans came true too: goal 3 50% of the time (plan reliability).")


def test_the_results_page_says_the_bars_every_run_had_in_one_sentence():
    import json
    from types import SimpleNamespace

    from hacaudit.audit.results.words import bars as _bars

    def run(algo, **bars):
        return SimpleNamespace(algorithm=algo, config_json=json.dumps({"eval": bars}))

    both = {"min_nontrivial_share": 0.4, "confirm_episodes": 100}
    said = _bars([run("hac", **both), run("hac-general", min_reliability_k2=0.7, **both)])
    assert said == (
        " Runs of every algorithm were solved only when at least 40% of their goals were not satisfied at "
        "proposal; and the same weights cleared every bar again on 100 other episodes (a confirming evaluation)."
        " Runs of hac-general were solved only when their plans came true too: goal 2 70% of the time "
        "(plan reliability).")
    assert _bars([run("hac"), run("hac-general")]) == ""
