"""Turning a teacher name from the command line or a config into a callable."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from hacaudit.envs.entry_points import load_object
from hacaudit.envs.registry import builtin
from hacaudit.errors import ConfigError

Teacher = Callable[[np.ndarray], np.ndarray]

SPECS = "heuristic, none or module:callable (or sb3:PATH.zip)"


def make_teacher(name: str, env_id: str, env, warn: Callable[[str], None] | None = None) -> Teacher | None:
    """The teacher called ``name`` for ``env``.

    * ``"none"``: no teacher;
    * ``"heuristic"``: the built-in env's own teacher (its module under ``hacaudit/envs/``);
    * ``"module:callable"``: a function taking an observation, an object with
      ``__call__(obs)``, or a class (instantiated with no argument) whose
      instances are such callables;
    * ``"sb3:PATH.zip"`` (or ``"sb3:PATH.zip?vecnormalize=STATS.pkl"``): a
      Stable-Baselines3 SAC, TD3/DDPG or PPO/A2C MLP policy, loaded without
      running code from the files (:mod:`hacaudit.teachers.sb3`); ``warn`` hears
      its one-line warnings.
    """
    if name == "none":
        return None
    if name == "heuristic":
        known = builtin(env_id)
        if known is None or known.teacher is None:
            raise ConfigError(
                f"no built-in heuristic teacher for {env_id!r}; use --teacher none, module:callable "
                "or sb3:PATH.zip"
            )
        return known.teacher(env)
    if name.startswith("sb3:"):
        from hacaudit.teachers.sb3 import load_sb3_teacher

        path = name[len("sb3:"):]
        if not path:
            raise ConfigError("teacher 'sb3:' names no file: use sb3:PATH.zip")
        if env is None:
            raise ConfigError(f"teacher {name!r} needs the env's spaces")
        return load_sb3_teacher(path, env.observation_space, env.action_space, warn=warn)
    if ":" not in name:
        raise ConfigError(f"unknown teacher {name!r}: use {SPECS}")
    obj = load_object(name, "teacher")
    if isinstance(obj, type):
        try:
            obj = obj()
        except Exception as e:  # a user's class
            raise ConfigError(f"teacher {name!r}: {obj.__name__}() failed: {type(e).__name__}: {e}") from None
    if not callable(obj):
        raise ConfigError(f"teacher {name!r} is not callable")
    return obj
