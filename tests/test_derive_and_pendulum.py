"""Goal spaces derived for envs without a built-in spec; the built-in Pendulum and its teacher."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from rollouts import episode_return

from hacaudit import runs
from hacaudit.config import TrainConfig, config_for_env
from hacaudit.envs.derive import complete_spec
from hacaudit.envs.pendulum import PENDULUM
from hacaudit.envs.registry import builtin_spec, spec_for
from hacaudit.envs.spec import EnvSpec
from hacaudit.errors import ConfigError
from hacaudit.teachers import make_teacher


def test_pendulum_is_built_in_with_a_swing_up_teacher():
    assert builtin_spec("Pendulum-v1") is PENDULUM and PENDULUM.end_goal is None
    env = gym.make("Pendulum-v1")
    teacher = make_teacher("heuristic", "Pendulum-v1", env)
    returns = [episode_return(env, teacher, 1_000_000 + i) for i in range(20)]
    assert np.mean(returns) > -200  # measured: -156 over these 20 seeds, -161 over 100


def test_pendulum_teacher_goals_fit_the_reward_box():
    """Teacher goals ask for at least the H-step reward collected: the box must hold the worst window."""
    worst_step = -(np.pi**2 + 0.1 * 8**2 + 0.001 * 2**2)
    assert PENDULUM.reward_low <= config_for_env(PENDULUM).hac.H * worst_step


def test_a_bounded_env_takes_its_bounds_from_the_space_and_widens_the_reward_box():
    spec = spec_for("Pendulum-v1")
    blank = EnvSpec(env_id="Pendulum-v1")
    assert spec.complete and not blank.complete
    d = complete_spec(blank, lambda: gym.make("Pendulum-v1"), H=20, seed=0)
    s = d.spec
    assert s.goal_dims == (0, 1, 2)
    assert s.goal_low == (-1.0, -1.0, -8.0) and s.goal_high == (1.0, 1.0, 8.0)
    assert s.thresholds == pytest.approx((0.1, 0.1, 0.8))
    # random swinging collects down to about -16 per step: 20 of them, reduced by half again
    assert s.reward_low < -200 and s.reward_high >= 0
    assert "reward box" in d.warning() and "\n" not in d.warning()


def test_a_complete_spec_is_left_alone():
    d = complete_spec(PENDULUM, lambda: pytest.fail("no env needed"), H=20)
    assert d.spec is PENDULUM and d.warning() is None


def test_unbounded_dims_come_from_a_seeded_rollout():
    from fake_envs import make_env, teacher

    spec = EnvSpec(env_id="PM")
    a = complete_spec(spec, make_env, H=20, seed=3, teacher=teacher).spec
    b = complete_spec(spec, make_env, H=20, seed=3, teacher=teacher).spec
    assert a == b  # seeded: the same bounds every time
    assert all(lo < -0.1 for lo in a.goal_low) and all(hi > 1.0 for hi in a.goal_high)
    random_only = complete_spec(spec, make_env, H=20, seed=3).spec
    # the teacher's rollout adds to the random one: a box at least as large, larger somewhere
    assert all(x >= y for x, y in zip(a.goal_high, random_only.goal_high))
    assert any(x > y for x, y in zip(a.goal_high, random_only.goal_high))


def test_partial_specs_keep_what_they_give():
    from fake_envs import make_env

    spec = EnvSpec(env_id="PM", goal_dims=(1,), goal_low=(-3.0,), goal_high=(float("inf"),))
    s = complete_spec(spec, make_env, H=20).spec
    assert s.goal_dims == (1,) and s.goal_low == (-3.0,) and np.isfinite(s.goal_high[0])
    assert s.thresholds == pytest.approx((0.05 * (s.goal_high[0] + 3.0),), rel=0.01)


def test_incomplete_specs_cannot_be_used_directly():
    with pytest.raises(ConfigError, match="incomplete"):
        EnvSpec(env_id="X").arrays()
    with pytest.raises(ConfigError, match="thresholds has 1 values, goal_dims has 0"):
        EnvSpec(env_id="X", thresholds=(0.1,))


def test_a_derived_run_records_its_goal_space(tmp_path):
    cfg = TrainConfig(env=EnvSpec(env_id="PM", entry_point="fake_envs:make_env"), teacher="fake_envs:teacher",
                      max_env_steps=60)
    messages = []
    outcome = runs.train(cfg, tmp_path / "run", record=False, final_eval=False, warn=messages.append)
    assert len(messages) == 1 and outcome.config.env.complete
    from hacaudit.persist.checkpoint import load_checkpoint

    saved, _ = load_checkpoint(outcome.checkpoint)
    assert saved == outcome.config


def test_tensorboard_without_the_package_is_a_one_line_usage_error(tmp_path, monkeypatch):
    from hacaudit_cli.main import app
    from typer.testing import CliRunner

    import hacaudit.sinks.tensorboard

    monkeypatch.setattr(hacaudit.sinks.tensorboard, "tensorboard_available", lambda: False)
    r = CliRunner().invoke(app, ["train", "--steps", "50", "--tensorboard", str(tmp_path / "tb"),
                                 "--out", str(tmp_path / "run"), "-q"])
    assert r.exit_code == 2
    text = r.stderr.strip()
    assert text.startswith("error:") and "\n" not in text and "pip install" in text
    assert not (tmp_path / "run").exists() and not (tmp_path / "tb").exists()
