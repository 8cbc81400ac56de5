import gymnasium as gym
import numpy as np
import pytest
from rollouts import episode_return

from hacaudit.errors import ConfigError
from hacaudit.teachers import make_teacher


def test_mountain_car_pump_solves_the_env():
    env = gym.make("MountainCarContinuous-v0")
    teacher = make_teacher("heuristic", "MountainCarContinuous-v0", env)
    returns = [episode_return(env, teacher, s) for s in range(5)]
    assert min(returns) > 90


def test_lunar_lander_heuristic_lands():
    env = gym.make("LunarLander-v3", continuous=True)
    teacher = make_teacher("heuristic", "LunarLander-v3", env)
    returns = [episode_return(env, teacher, s) for s in range(3)]
    assert np.mean(returns) > 200


def test_module_callable_teacher_is_imported():
    t = make_teacher("math:copysign", "MountainCarContinuous-v0", None)
    assert t(1.0, -2.0) == -1.0  # any callable will do; this one is from the standard library


def test_none_means_no_teacher():
    assert make_teacher("none", "MountainCarContinuous-v0", None) is None


@pytest.mark.parametrize("name, match", [
    ("nope", "heuristic, none or module:callable"),
    ("no_such_mod_q:f", "cannot import"),
    ("math:no_such_fn", "has no"),
    ("math:pi", "not callable"),
])
def test_bad_teacher_specs_name_the_problem(name, match):
    with pytest.raises(ConfigError, match=match):
        make_teacher(name, "MountainCarContinuous-v0", None)


def test_no_heuristic_for_an_unknown_env():
    with pytest.raises(ConfigError, match="no built-in heuristic"):
        make_teacher("heuristic", "BipedalWalker-v3", None)
