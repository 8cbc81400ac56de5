"""Named presets of the built-in envs (``--preset``): the paper's setting and plans that
come true, tested."""

from __future__ import annotations

import dataclasses
import math

import tomllib
from cli_helpers import invoke, one_line_error

from hacaudit.config import TrainConfig, config_for_env, with_preset
from hacaudit.envs.lunar_lander import LUNAR_LANDER
from hacaudit.envs.registry import spec_for


def test_the_paper_preset_of_lunarlander_is_the_papers_setting():
    cfg = with_preset(config_for_env(LUNAR_LANDER), "paper")
    defaults = config_for_env(LUNAR_LANDER)
    assert (cfg.hac.H, cfg.hac.teacher_prob) == (40, 0.5)
    assert cfg.hac.top.bc_weight == cfg.hac.bottom.bc_weight == 0.0
    assert cfg.hac.top.smooth_weight == 0.0 < defaults.hac.top.smooth_weight  # the paper has no such term
    assert cfg.env.thresholds == defaults.env.thresholds == (0.2, 0.1, 0.2, 0.1, 0.3, 0.5, 1.0, 1.0)
    # nothing else moves: the preset is those four settings on top of the defaults
    h = defaults.hac
    back = dataclasses.replace(cfg.hac, H=h.H, bottom=dataclasses.replace(cfg.hac.bottom, bc_weight=h.bottom.bc_weight),
                               top=dataclasses.replace(cfg.hac.top, bc_weight=h.top.bc_weight,
                                                       smooth_weight=h.top.smooth_weight))
    assert dataclasses.replace(cfg, hac=back) == defaults
    from hacaudit.algo.registry import algorithm_name
    assert algorithm_name(cfg) == "hac-general-teacher"
    assert algorithm_name(defaults) == "hac-general-teacher+bc"


def test_the_paper_preset_of_mountaincar_turns_off_the_smoothness_term_only():
    defaults = config_for_env(spec_for("MountainCarContinuous-v0"))
    cfg = with_preset(defaults, "paper")
    assert cfg.hac.top.smooth_weight == 0.0 < defaults.hac.top.smooth_weight
    top = dataclasses.replace(cfg.hac.top, smooth_weight=defaults.hac.top.smooth_weight)
    assert dataclasses.replace(cfg, hac=dataclasses.replace(cfg.hac, top=top)) == defaults
    # the agent is then TrainConfig's own (its solved bars stay the env's)
    assert dataclasses.replace(cfg, eval=TrainConfig().eval) == TrainConfig()
    from hacaudit.algo.registry import algorithm_name
    assert algorithm_name(cfg) == "hac-general-teacher"


def test_config_show_prints_the_preset_as_a_file_train_takes(tmp_path):
    r = invoke("config", "show", "LunarLander-v3", "--preset", "paper")
    assert r.exit_code == 0, r.output
    data = tomllib.loads(r.stdout)
    assert data["hac"]["H"] == 40 and data["hac"]["top"]["bc_weight"] == 0.0
    path = tmp_path / "paper.toml"
    path.write_text(r.stdout)
    from hacaudit.config.files import load_config_file
    assert load_config_file(path) == with_preset(config_for_env(LUNAR_LANDER), "paper")


def test_train_with_the_preset_logs_the_papers_algorithm(tmp_path):
    from hacaudit.audit.results.runs import summarize_run

    folder = tmp_path / "run"
    r = invoke("train", "--env", "LunarLander-v3", "--preset", "paper", "--steps", "120",
               "--eval-episodes", "1", "--out", folder, "--quiet")
    assert r.exit_code == 0, r.output
    summary = summarize_run(folder)
    assert summary.algorithm == "hac-general-teacher"
    assert TrainConfig.from_json(summary.config_json).hac.H == 40


def test_sweep_runs_start_from_the_preset(tmp_path):
    from hacaudit_cli.flags import config_from_flags

    from hacaudit.runs import sweep

    cfg = config_from_flags(None, "LunarLander-v3", preset="paper", steps=1000)
    runs = sweep.plan_runs(cfg, ["hac-general-teacher", "hac-general"], range(2), tmp_path)
    assert len(runs) == 4
    assert {TrainConfig.from_json(r.config_json).hac.H for r in runs} == {40}


def test_an_unknown_preset_is_one_line_naming_the_known_ones(tmp_path):
    r = invoke("train", "--env", "LunarLander-v3", "--preset", "fast", "--out", tmp_path / "run")
    assert r.exit_code == 2 and one_line_error(r)
    assert "'fast'" in r.stderr and "paper" in r.stderr
    assert not (tmp_path / "run").exists()
    r = invoke("config", "show", "Pendulum-v1", "--preset", "paper")
    assert r.exit_code == 2 and one_line_error(r) and "none" in r.stderr
    r = invoke("train", "--resume", tmp_path, "--preset", "paper")
    assert r.exit_code == 2 and one_line_error(r) and "--preset" in r.stderr


def test_the_reliable_plans_preset_is_the_defaults_of_both_envs():
    for spec in (spec_for("MountainCarContinuous-v0"), LUNAR_LANDER):
        defaults = config_for_env(spec)
        assert with_preset(defaults, "reliable-plans") == defaults
        assert (defaults.eval.min_reliability_k2, defaults.eval.min_reliability_k3) == (0.7, 0.5)
        assert defaults.eval.plan_positions == 3  # its evaluations plan


def test_steps_given_on_the_command_line_win_over_a_presets_budget(monkeypatch):
    from hacaudit_cli.flags import config_from_flags

    from hacaudit.envs import mountain_car

    # no built-in preset sets a budget now; one that did would still lose to --steps
    monkeypatch.setitem(mountain_car.PRESETS, "longer", {"max_env_steps": 60_000, "hac": {"H": 10}})
    cfg = config_from_flags(None, "MountainCarContinuous-v0", preset="longer", steps=1000)
    assert (cfg.max_env_steps, cfg.hac.H) == (1000, 10)
    assert config_from_flags(None, "MountainCarContinuous-v0", preset="longer").max_env_steps == 60_000
    cfg = config_from_flags(None, "LunarLander-v3", preset="paper", steps=1000)
    assert (cfg.max_env_steps, cfg.hac.H, cfg.eval.min_reliability_k2) == (1000, 40, 0.7)


def test_the_paper_code_preset_is_the_paper_setting_with_its_codes_learner_and_boxes():
    cfg = with_preset(config_for_env(LUNAR_LANDER), "paper-code")
    paper = with_preset(config_for_env(LUNAR_LANDER), "paper")
    h = cfg.hac
    assert (h.H, h.teacher_prob, h.top.bc_weight, h.bottom.bc_weight, h.top.smooth_weight) == (40, 0.5, 0.0, 0.0, 0.0)
    for lr in (h.top, h.bottom):  # FACTS.md: SAC, alpha 0.01, Adam 3e-4, polyak 0.995, batch 128
        assert (lr.algo, lr.sac_alpha, lr.lr_actor, lr.lr_critic, lr.tau, lr.batch_size, lr.preact_penalty) == (
            "sac", 0.01, 3e-4, 3e-4, 0.005, 128, 0.0)
        assert lr.hidden == (256, 256)
    # 40 gradient steps per level after each episode, and no per-step or per-goal rate
    assert (h.updates_per_episode, h.bottom_updates_per_step, h.top_updates_per_goal) == (40, 0.0, 0.0)
    assert (h.hindsight_goals, h.final_hindsight_goal, h.bottom_terminal_reward) == (1, False, -1.0)
    assert cfg.env.goal_low == (-2.0, -5.0, -3.0, -3.0, -5.0, -5.0, 0.0, 0.0)
    assert cfg.env.goal_high == (2.0, 5.0, 3.0, 3.0, 5.0, 5.0, 1.0, 1.0)
    assert (cfg.env.reward_low * cfg.env.reward_scale, cfg.env.reward_high * cfg.env.reward_scale) == (-10.0, 2.0)
    # the paper's thresholds, teacher and bars are the paper preset's
    assert (cfg.env.thresholds, cfg.eval, h.subgoal_penalty) == (paper.env.thresholds, paper.eval, paper.hac.subgoal_penalty)
    from hacaudit.algo.registry import algorithm_name
    assert algorithm_name(cfg) == "hac-general-teacher"


def test_updates_per_episode_adds_a_fixed_count_of_gradient_steps_per_level():
    from hacaudit import runs
    from hacaudit.algo.hac_general import HACGeneral
    from hacaudit.config import EvalConfig
    from hacaudit.events import EpisodeSummary, ListSink, TrainMetrics

    def rounds(**hac):
        base = TrainConfig()
        cfg = dataclasses.replace(base, seed=0, max_env_steps=400, eval=EvalConfig(every_episodes=1000),
                                  env=dataclasses.replace(base.env, env_kwargs={"max_episode_steps": 200}),
                                  hac=dataclasses.replace(base.hac, warmup_steps=0, **hac,
                                                          top=dataclasses.replace(base.hac.top, batch_size=4),
                                                          bottom=dataclasses.replace(base.hac.bottom, batch_size=4)))
        env = runs.make_env(cfg)
        sink = ListSink()
        HACGeneral(cfg, runs.build_agent(cfg, env), env, runs.make_env(cfg), None, sink).train()
        return sink.of(EpisodeSummary), sink.of(TrainMetrics)

    episodes, metrics = rounds(updates_per_episode=7, bottom_updates_per_step=0.0, top_updates_per_goal=0.0)
    assert len(episodes) == 2 and [m.updates for m in metrics] == [7, 7] * 2  # top then bottom, each episode
    episodes, metrics = rounds(updates_per_episode=3, bottom_updates_per_step=0.05, top_updates_per_goal=0.0)
    assert [m.updates for m in metrics if m.level == 0] == [math.ceil(0.05 * e.length) + 3 for e in episodes]
    assert [m.updates for m in metrics if m.level == 1] == [3, 3]
