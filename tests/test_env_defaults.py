"""Per-env defaults (each built-in env module's DEFAULTS) and the LunarLander options they set."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch
from hacaudit_cli.main import app
from typer.testing import CliRunner

from hacaudit.agent.hierarchy import HierarchicalAgent
from hacaudit.agent.learner import Learner
from hacaudit.algo.transitions import Window, bottom_transitions
from hacaudit.config import HACConfig, LearnerConfig, TrainConfig, config_for_env
from hacaudit.config.data import to_dict
from hacaudit.config.files import config_from_data
from hacaudit.envs import lunar_lander, mountain_car, pendulum
from hacaudit.envs.lunar_lander import LUNAR_LANDER
from hacaudit.envs.mountain_car import MOUNTAIN_CAR
from hacaudit.envs.pendulum import PENDULUM
from hacaudit.envs.registry import BUILTIN
from hacaudit.envs.spec import EnvSpec
from hacaudit.errors import ConfigError
from hacaudit.events import Actor, GoalOutcome, RunEnded, RunStarted
from hacaudit.recording import LogReader

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

runner = CliRunner()


def test_every_entry_names_a_built_in_env_and_real_keys():
    for env in BUILTIN.values():
        config_for_env(env.spec)  # unknown keys or bad values would raise


def test_mountain_car_adds_a_smooth_goal_picker_and_the_plan_bars_to_the_plain_defaults():
    cfg = config_for_env(MOUNTAIN_CAR)
    assert cfg.hac.top.smooth_weight == mountain_car.DEFAULTS["hac"]["top"]["smooth_weight"] > 0
    assert TrainConfig().hac.top.smooth_weight == 0
    assert (cfg.eval.min_reliability_k2, cfg.eval.min_reliability_k3) == (0.7, 0.5)
    # nothing else: the bottom level, the top level's other settings, H, the env
    top = dataclasses.replace(cfg.hac.top, smooth_weight=0.0)
    plain = dataclasses.replace(cfg, hac=dataclasses.replace(cfg.hac, top=top),
                                eval=dataclasses.replace(cfg.eval, min_reliability_k2=0.0, min_reliability_k3=0.0))
    assert plain == TrainConfig()


def test_lunar_lander_gets_its_defaults_and_nothing_else_changes():
    cfg = config_for_env(LUNAR_LANDER)
    want = lunar_lander.DEFAULTS
    assert cfg.env == LUNAR_LANDER
    assert cfg.hac.H == want["hac"]["H"] and cfg.hac.teacher_prob == want["hac"]["teacher_prob"]
    # solved only when the goals that ask for a move are reached too
    assert cfg.eval.min_nontrivial_reach_rate == want["eval"]["min_nontrivial_reach_rate"] > 0
    assert TrainConfig().eval.min_nontrivial_reach_rate == 0
    # ... and only when its plans come true (goal 2 and goal 3)
    assert (cfg.eval.min_reliability_k2, cfg.eval.min_reliability_k3) == (
        want["eval"]["min_reliability_k2"], want["eval"]["min_reliability_k3"]) == (0.7, 0.5)
    assert TrainConfig().eval.plan_positions == 0
    plain = to_dict(TrainConfig(env=LUNAR_LANDER))
    got = to_dict(cfg)
    changed = {k for k in got if got[k] != plain[k]}
    assert changed == set(want)


def test_pendulum_gets_its_defaults_and_a_solved_return():
    cfg = config_for_env(PENDULUM)
    want = pendulum.DEFAULTS
    assert math.isfinite(cfg.env.solved_return) and cfg.env.solved_return == PENDULUM.solved_return
    assert cfg.hac.H == want["hac"]["H"] and cfg.hac.teacher_prob == want["hac"]["teacher_prob"]
    assert cfg.hac.top.bc_weight > 0 and cfg.hac.bottom.bc_weight > 0
    assert cfg.eval.min_reach_rate == want["eval"]["min_reach_rate"]
    # the nested tables merge: the top learner keeps its other defaults
    assert cfg.hac.top.preact_penalty == TrainConfig().hac.top.preact_penalty
    plain, got = to_dict(TrainConfig(env=PENDULUM)), to_dict(cfg)
    assert {k for k in got if got[k] != plain[k]} == set(want)
    # the goal box holds the upright state (cos = 1) strictly inside, off the tanh's edge
    assert PENDULUM.goal_high[0] > 1.0 and PENDULUM.goal_low[0] < -1.0


def test_config_show_prints_pendulums_defaults():
    r = runner.invoke(app, ["config", "show", "Pendulum-v1", "--no-comments"])
    assert r.exit_code == 0, r.output
    data = tomllib.loads(r.stdout)
    assert data["env"]["solved_return"] == PENDULUM.solved_return
    assert data["hac"]["H"] == pendulum.DEFAULTS["hac"]["H"]
    assert data["hac"]["top"]["bc_weight"] == pendulum.DEFAULTS["hac"]["top"]["bc_weight"]
    assert data["eval"]["min_reach_rate"] == pendulum.DEFAULTS["eval"]["min_reach_rate"]
    assert config_from_data(data) == config_for_env(PENDULUM)


def test_a_short_pendulum_run_trains_with_its_defaults(tmp_path):
    """A few hundred steps with gradient steps at both levels, cloning included (not a benchmark)."""
    out = tmp_path / "run"
    r = runner.invoke(app, ["train", "--env", "Pendulum-v1", "--steps", "400", "--eval-episodes", "1",
                            "--out", str(out), "--quiet", "--set", "hac.warmup_steps=200"])
    assert r.exit_code == 0, r.output
    reader = LogReader(out / "train.mcap")
    logged = TrainConfig.from_json(next(reader.events(RunStarted)).config_json)
    want = config_for_env(PENDULUM)
    assert logged.hac == dataclasses.replace(want.hac, warmup_steps=200)
    assert logged.env == want.env and logged.eval == dataclasses.replace(want.eval, episodes=1)
    outcomes = list(reader.events(GoalOutcome))
    assert outcomes and all(o.steps_used <= want.hac.H for o in outcomes)
    assert any(o.proposer == Actor.TEACHER for o in outcomes)  # the teacher acted: demos to clone
    ended = next(reader.events(RunEnded))
    assert ended.reason == "env steps"


def test_an_entry_point_env_with_a_built_in_name_gets_no_defaults():
    spec = EnvSpec(env_id="LunarLander-v3", entry_point="my_envs:make")
    assert config_for_env(spec) == TrainConfig(env=spec)


def test_a_config_file_naming_the_env_starts_from_its_defaults_and_wins():
    cfg = config_from_data({"env": {"env_id": "LunarLanderContinuous-v3"}, "hac": {"H": 30}})
    assert cfg.hac.H == 30  # the file's own key
    assert cfg.hac.teacher_prob == lunar_lander.DEFAULTS["hac"]["teacher_prob"]
    assert config_from_data({"env": {"env_id": "LunarLander-v3"}}) == config_for_env(LUNAR_LANDER)
    assert config_from_data({}) == config_for_env(MOUNTAIN_CAR)  # no [env]: the default env, its defaults


def test_config_show_prints_the_defaults():
    r = runner.invoke(app, ["config", "show", "LunarLander-v3"])
    assert r.exit_code == 0, r.output
    assert f"H = {lunar_lander.DEFAULTS['hac']['H']}" in r.stdout
    assert config_from_data(tomllib.loads(r.stdout)) == config_for_env(LUNAR_LANDER)


def test_train_uses_the_defaults_and_logs_them(tmp_path):
    out = tmp_path / "run"
    r = runner.invoke(app, ["train", "--env", "LunarLander-v3", "--steps", "60", "--eval-episodes", "1",
                            "--out", str(out), "--quiet", "--set", "hac.warmup_steps=100000"])
    assert r.exit_code == 0, r.output
    started = next(LogReader(out / "train.mcap").events(RunStarted))
    logged = TrainConfig.from_json(started.config_json)
    want = config_for_env(LUNAR_LANDER)
    assert logged.hac == dataclasses.replace(want.hac, warmup_steps=100000)
    assert logged.eval == dataclasses.replace(want.eval, episodes=1)


# ---- the options LunarLander's defaults use --------------------------------------------


def test_terminal_reward_applies_only_to_a_missed_last_step_of_an_ended_episode():
    w = Window(np.array([[0.0], [0.25], [0.5]]), np.zeros((2, 1)), np.array([-1.0, -1.0]), True)
    dims, thr = np.array([0]), np.array([0.1])
    missed = bottom_transitions(w, dims, thr, np.array([9.0]), -5.0, gamma=0.9, terminal_reward=-40.0)
    assert missed.rewards.tolist() == [-1.0, -40.0] and missed.discounts.tolist() == [0.9, 0.0]
    hit = bottom_transitions(w, dims, thr, np.array([0.5]), -5.0, gamma=0.9, terminal_reward=-40.0)
    assert hit.rewards.tolist() == [-1.0, 0.0]
    w_open = Window(w.states, w.actions, w.rewards, False)
    assert bottom_transitions(w_open, dims, thr, np.array([9.0]), -5.0, 0.9, terminal_reward=-40.0).rewards.tolist() == [-1.0, -1.0]



def test_state_half_width_and_offset_units():
    low = np.array([-2.5, -2.5, -10, -10, -6.28, -10, 0, 0])
    high = np.array([2.5, 2.5, 10, 10, 6.28, 10, 1, 1])
    half = (1.0, 1.0, 2.0, 2.0, 1.0, 2.0, 0.5, 0.5)
    agent = HierarchicalAgent(LUNAR_LANDER, HACConfig(state_half_width=half, goal_offset_thresholds=10.0),
                              low, high, -np.ones(2), np.ones(2), np.random.default_rng(0))
    s = np.array([0.5, 1.0, -1.0, 0.5, 0.2, 0.0, 1.0, 0.0])
    g = s.copy()
    g[1] += 0.05  # half a threshold of y
    x = agent.bottom_input(s, g, 0.0)
    assert np.allclose(x[:8], (s - agent.obs_centre) / np.array(half))
    assert x[9] == pytest.approx(0.05 / (10 * 0.1)) and np.allclose(np.delete(x[8:16], 1), 0)
    batch = agent.bottom_inputs(s[None], g, np.zeros(1))
    assert np.allclose(batch[0], x)
    plain = HierarchicalAgent(LUNAR_LANDER, HACConfig(), low, high, -np.ones(2), np.ones(2),
                              np.random.default_rng(0))
    assert np.allclose(plain.bottom_input(s, g, 0.0)[:8], (s - plain.obs_centre) / ((high - low) / 2))
    with pytest.raises(ConfigError, match="state_half_width"):
        HierarchicalAgent(LUNAR_LANDER, HACConfig(state_half_width=(1.0, 1.0)), low, high,
                          -np.ones(2), np.ones(2), np.random.default_rng(0))
    with pytest.raises(ConfigError):
        HACConfig(state_half_width=(1.0, 0.0))
    with pytest.raises(ConfigError):
        LearnerConfig(bc_weight=-1.0)


def test_behaviour_cloning_pulls_the_actor_to_the_teachers_actions():
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    learner = Learner(3, 1, LearnerConfig(batch_size=32, bc_weight=5.0, policy_delay=1), rng, -10.0, 0.0)
    assert Learner(3, 1, LearnerConfig(), rng).demos is None
    obs = rng.uniform(-1, 1, size=(256, 3)).astype(np.float32)
    teacher = np.full((256, 1), 0.6, dtype=np.float32)
    zeros = np.zeros(256, dtype=np.float32)
    learner.buffer.add_batch(obs, rng.uniform(-1, 1, size=(256, 1)), zeros - 1, obs, zeros)
    learner.demos.add_batch(obs, teacher, zeros - 1, obs, zeros)
    learner.train(300)
    assert np.abs(learner.act(obs[0]) - 0.6).max() < 0.15
