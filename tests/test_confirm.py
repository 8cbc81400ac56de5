"""Confirming evaluations (``eval.confirm_episodes``): a full evaluation that clears every
bar stops training only if the same weights clear them again on episodes that no
evaluation of the run has seen.

The env here pays each episode a return read off its reset seed, so which episodes an
evaluation saw, and whether it passes, is known by construction.
"""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from hacaudit.agent.hierarchy import Goal
from hacaudit.algo.evaluate import confirmation_seed, evaluate_during_training
from hacaudit.algo.progress import TrainProgress, load_trainer_state, trainer_state
from hacaudit.audit.results.runs import learning_curve
from hacaudit.config import EvalConfig, TrainConfig
from hacaudit.errors import ConfigError
from hacaudit.events import EvalResult

FULL, CONFIRM = 10, 4
SEEDS = 1_000_000


class SeedPaysEnv:
    """One-step episodes whose reward is ``pay(seed)``; it notes every reset seed."""

    def __init__(self, pay):
        self.pay, self.seeds = pay, []

    def reset(self, seed):
        self.seeds.append(seed)
        self.seed = seed
        return np.zeros(1), {}

    def step(self, action):
        return np.zeros(1), float(self.pay(self.seed)), True, False, {}


class StayAgent:
    """Proposes the state it is in, with no reward demand: every goal is reached."""

    goal = SimpleNamespace(dims=np.array([0]), thresholds=np.array([0.1]))

    def propose(self, state):
        return Goal(state=state[self.goal.dims].copy(), reward=-1e9)

    def act(self, state, goal, reward):
        return np.zeros(1)

    def env_action(self, action):
        return action


class Sink:
    def __init__(self):
        self.events = []

    def emit(self, event):
        self.events.append(event)


def config(confirm: int = CONFIRM) -> TrainConfig:
    cfg = TrainConfig()
    return dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, solved_return=1.0), eval=dataclasses.replace(
        cfg.eval, screen_episodes=3, episodes=FULL, confirm_episodes=confirm, min_reach_rate=0.9,
        min_nontrivial_reach_rate=0.0, min_reliability_k2=0.0, min_reliability_k3=0.0, seed_offset=SEEDS))


def evaluate_once(env, cfg, progress):
    sink = Sink()
    stop = evaluate_during_training(StayAgent(), env, cfg, progress, sink)
    return stop, sink.events


def test_a_full_evaluation_that_clears_the_bars_is_confirmed_on_other_episodes():
    """Every episode of the full evaluation pays 1 (the bar); those after it pay 0: the
    confirmation fails, training goes on, and the log says what it saw."""
    env = SeedPaysEnv(lambda seed: 1.0 if seed < SEEDS + FULL else 0.0)
    p = TrainProgress(env_steps=500)
    stop, events = evaluate_once(env, config(), p)
    assert not stop and p.solved_at_step is None and p.stop_reason == ""
    screen, full, confirm = events
    assert [e.confirmation for e in events] == [False, False, True]
    assert (screen.first_seed, full.first_seed, confirm.first_seed) == (SEEDS, SEEDS, SEEDS + FULL)
    assert (full.episodes, full.mean_return, confirm.episodes, confirm.mean_return) == (FULL, 1.0, CONFIRM, 0.0)
    assert {e.step for e in events} == {e.train_steps for e in events} == {500}
    assert env.seeds[-CONFIRM:] == list(range(SEEDS + FULL, SEEDS + FULL + CONFIRM))
    assert p.confirmations == 1


def test_each_confirmation_sees_episodes_no_evaluation_of_the_run_saw():
    """The first confirmation's episodes pay 0 and the second's 1: the run is solved at the
    second, which did not look at the first's episodes again."""
    first = range(SEEDS + FULL, SEEDS + FULL + CONFIRM)
    env = SeedPaysEnv(lambda seed: 0.0 if seed in first else 1.0)
    p = TrainProgress(env_steps=500)
    assert not evaluate_once(env, config(), p)[0]
    p.env_steps = 700
    stop, events = evaluate_once(env, config(), p)
    assert stop and p.solved_at_step == 700 and p.stop_reason == "solved" and p.confirmations == 2
    assert events[-1].confirmation and events[-1].first_seed == SEEDS + FULL + CONFIRM
    confirmed = [s for s in env.seeds if s >= SEEDS + FULL]
    assert confirmed == list(range(SEEDS + FULL, SEEDS + FULL + 2 * CONFIRM))  # each seed once


def test_without_confirmations_a_full_evaluation_that_clears_the_bars_stops_training():
    env = SeedPaysEnv(lambda seed: 1.0 if seed < SEEDS + FULL else 0.0)
    p = TrainProgress(env_steps=500)
    stop, events = evaluate_once(env, config(confirm=0), p)
    assert stop and p.solved_at_step == 500 and p.confirmations == 0
    assert [e.confirmation for e in events] == [False, False]


def test_a_full_evaluation_that_fails_is_not_confirmed():
    env = SeedPaysEnv(lambda seed: 1.0 if seed < SEEDS + 3 else 0.0)  # the screen passes, the full one not
    p = TrainProgress(env_steps=500)
    stop, events = evaluate_once(env, config(), p)
    assert not stop and len(events) == 2 and p.confirmations == 0


def test_confirmation_seeds_follow_the_full_evaluations_and_each_other():
    bars = EvalConfig(episodes=100, confirm_episodes=100)
    firsts = [confirmation_seed(bars, n) for n in range(3)]
    assert firsts == [bars.seed_offset + 100, bars.seed_offset + 200, bars.seed_offset + 300]


def test_the_count_of_confirmations_survives_a_resume():
    """A resumed run does not confirm on episodes it confirmed on before the interruption."""
    def trainer():
        gen = lambda: np.random.default_rng(0)  # noqa: E731
        level = lambda: SimpleNamespace(buffer=SimpleNamespace(rng=gen()), generator_state=lambda: None,  # noqa: E731
                                        set_generator_state=lambda state: None)
        return SimpleNamespace(progress=TrainProgress(env_steps=9, episodes=3, confirmations=2), wall_s=1.0,
                               rng=gen(), env_rng=gen(), agent=SimpleNamespace(top=level(), bottom=level()),
                               set_wall_s=lambda s: None)

    state = trainer_state(trainer())
    again = trainer()
    again.progress = TrainProgress()
    load_trainer_state(again, state)
    assert again.progress.confirmations == 2
    del state["progress"]["confirmations"]  # a state saved before confirmations existed
    load_trainer_state(again, state)
    assert again.progress.confirmations == 0


def test_a_confirmation_is_no_point_of_the_learning_curve():
    def ev(step, ret, n, confirmation=False):
        return EvalResult(step=step, episodes=n, mean_return=ret, std_return=0.0, mean_reach_rate=1.0,
                          solved=False, train_steps=step, confirmation=confirmation)

    curve = learning_curve([ev(10, 1.0, 5), ev(20, 9.0, 5), ev(20, 8.0, 100), ev(20, 3.0, 100, True)])
    assert [(p.step, p.mean_return, p.episodes) for p in curve] == [(10, 1.0, 5), (20, 8.0, 100)]


def test_confirm_episodes_is_a_count():
    with pytest.raises(ConfigError, match="eval.confirm_episodes must be 0"):
        EvalConfig(confirm_episodes=-1)


def test_the_results_page_says_which_runs_were_confirmed():
    import json

    from hacaudit.audit.results.words import bars as _bars

    def run(algo, **ev):
        return SimpleNamespace(algorithm=algo, config_json=json.dumps({"eval": ev}))

    assert _bars([run("hac"), run("hac-general", confirm_episodes=0)], "confirm") == ""  # older logs: none
    assert _bars([run("hac"), run("hac-general", confirm_episodes=100)], "confirm") == (
        " Runs of hac-general were solved only when the same weights cleared every bar again on 100 other "
        "episodes (a confirming evaluation).")
    assert _bars([run("hac", confirm_episodes=100), run("hac-general", confirm_episodes=100)], "confirm") == (
        " Runs of every algorithm were solved only when the same weights cleared every bar again on 100 other episodes "
        "(a confirming evaluation).")


def test_tensorboard_draws_confirmations_apart(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from hacaudit.sinks.tensorboard import TensorBoardSink

    sink = TensorBoardSink(tmp_path)
    for ret, confirmation in ((5.0, False), (2.0, True)):
        sink.emit(EvalResult(step=300, episodes=10, mean_return=ret, std_return=0.0, mean_reach_rate=1.0,
                             solved=False, train_steps=300, confirmation=confirmation))
    sink.close()
    acc = EventAccumulator(str(tmp_path))
    acc.Reload()
    assert [(p.step, p.value) for p in acc.Scalars("eval/mean_return")] == [(300, 5.0)]
    assert [(p.step, p.value) for p in acc.Scalars("eval_confirm/mean_return")] == [(300, 2.0)]


def test_a_config_saved_before_confirmations_existed_reads_as_a_run_that_did_not_confirm():
    """A log or checkpoint of an older run has no ``eval.confirm_episodes``: it stopped without
    confirming, so its config says 0 (and a resume of it goes on so); a new run's is 100."""
    import json

    saved = json.loads(TrainConfig().to_json())
    assert saved["eval"]["confirm_episodes"] == 100
    assert TrainConfig.from_json(json.dumps(saved)).eval.confirm_episodes == 100
    del saved["eval"]["confirm_episodes"]
    assert TrainConfig.from_json(json.dumps(saved)).eval.confirm_episodes == 0


def test_the_shipped_samples_were_trained_on_their_envs_defaults():
    """scripts/make_sample_logs.py trains each sample on its env's built-in config and a seed:
    a default that changed (the confirmations, say) without the samples made again fails here."""
    from samples import LUNARLANDER, MOUNTAINCAR

    from hacaudit.persist.checkpoint import load_checkpoint
    from hacaudit.runs import starting_config

    for folder in (MOUNTAINCAR, LUNARLANDER):
        cfg, _ = load_checkpoint(folder / "checkpoint.pt")
        want = dataclasses.replace(starting_config(cfg.env.env_id), seed=cfg.seed)
        assert cfg == want, f"{folder}: regenerate with python scripts/make_sample_logs.py"


def test_the_report_of_a_training_log_counts_its_confirmations_and_says_the_last_is_one():
    """The MountainCar sample stopped at a confirmed evaluation: its report counts the
    confirming EvalResults as the log holds them, and names the last one for what it is."""
    from pathlib import Path

    from hacaudit.audit.engine.aggregate import audit_log
    from hacaudit.audit.render.text import report_sections, to_markdown
    from hacaudit.recording.reader import LogReader

    log = Path(__file__).parents[1] / "sample_logs" / "mountaincar" / "train.mcap"
    results = [e for e in LogReader(log).events(EvalResult) if isinstance(e, EvalResult)]
    report = audit_log(log)
    ev = report.evals
    assert (ev.results, ev.confirmations) == (len(results), sum(e.confirmation for e in results))
    assert ev.confirmations >= 1 and ev.last_confirmation is results[-1].confirmation is True
    text = to_markdown(report_sections(report))
    assert f"{ev.confirmations} of them confirming; last (a confirmation, on fresh episodes)" in text


def test_the_report_of_a_log_without_confirmations_says_none():
    from pathlib import Path

    from hacaudit.audit.engine.aggregate import audit_log

    ev = audit_log(Path(__file__).parent / "golden" / "files" / "mc" / "train.mcap").evals
    assert (ev.confirmations, ev.last_confirmation) == (0, False)


# ---- eval.return_confidence: the solved bar on the mean return's lower confidence bound ----

def paying(full: list[float], confirm: list[float]):
    """Episode i of the full evaluation pays ``full[i]``, of the confirmation ``confirm[i]``."""
    returns = {SEEDS + i: r for i, r in enumerate([*full, *confirm])}
    return SeedPaysEnv(lambda seed: returns.get(seed, 0.0))


def with_confidence(level: float) -> TrainConfig:
    cfg = config()
    return dataclasses.replace(cfg, eval=dataclasses.replace(cfg.eval, return_confidence=level))


# mean 2.0, standard deviation 2.108 over 10 episodes: the one-sided bound is 2 - z 0.667,
# 0.903 at 95% (under the bar of 1) and 1.146 at 90% (over it)
SPREAD = [4.0, 4.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0, 4.0, 4.0]


@pytest.mark.parametrize(("level", "solved"), [(0.0, True), (0.9, True), (0.95, False)])
def test_a_full_evaluation_clears_the_return_bar_with_the_confidence_asked(level, solved):
    env = paying(SPREAD, [1.0] * CONFIRM)
    p = TrainProgress(env_steps=500)
    stop, events = evaluate_once(env, with_confidence(level), p)
    assert stop is solved and (p.stop_reason == "solved") is solved
    assert events[1].mean_return == 2.0 and events[1].episodes == FULL
    assert len(events) == (3 if solved else 2)  # a full evaluation that fails is not confirmed


@pytest.mark.parametrize(("level", "solved"), [(0.0, True), (0.9, False)])
def test_the_confirming_evaluation_is_held_to_the_same_confidence(level, solved):
    # the full evaluation pays 4 every time (no spread); the confirmation 0, 2, 0, 2:
    # mean 1, the bar, and a bound of 1 - 1.2816 * 0.577 = 0.26 at 90%
    env = paying([4.0] * FULL, [0.0, 2.0, 0.0, 2.0])
    p = TrainProgress(env_steps=500)
    stop, events = evaluate_once(env, with_confidence(level), p)
    assert stop is solved and events[-1].confirmation and events[-1].mean_return == 1.0


def test_the_screen_keeps_the_plain_mean():
    """A 3-episode screen paying 4, 1, 1 (mean 2, bound 0.36 at 95%) still leads to the full evaluation."""
    env = paying([4.0, 1.0, 1.0] + [4.0] * (FULL - 3), [4.0] * CONFIRM)
    stop, events = evaluate_once(env, with_confidence(0.95), TrainProgress(env_steps=500))
    assert stop and [e.episodes for e in events] == [3, FULL, CONFIRM]


@pytest.mark.parametrize("level", [-0.1, 1.0, 1.5])
def test_return_confidence_is_a_level_below_one(level):
    with pytest.raises(ConfigError, match="return_confidence"):
        EvalConfig(return_confidence=level)
