"""Turning a teacher name from the command line or a config into a callable."""

from __future__ import annotations

import importlib
from collections.abc import Callable

import numpy as np

from hacaudit.errors import ConfigError
from hacaudit.teachers.heuristics import LunarLanderHeuristic, MountainCarPump

Teacher = Callable[[np.ndarray], np.ndarray]

_HEURISTICS: dict[str, Callable[[object], Teacher]] = {
    "MountainCarContinuous-v0": lambda env: MountainCarPump(),
    "LunarLander-v3": lambda env: LunarLanderHeuristic(env),
}


def make_teacher(name: str, env_id: str, env) -> Teacher | None:
    """The teacher called ``name`` for ``env``: "none", "heuristic" or "module:callable".

    ``module:callable`` names a function taking an observation, or a class or
    factory that takes no argument and returns such a callable.
    """
    if name == "none":
        return None
    if name == "heuristic":
        try:
            return _HEURISTICS[env_id](env)
        except KeyError:
            raise ConfigError(
                f"no built-in heuristic teacher for {env_id!r}; use --teacher none or module:callable"
            ) from None
    if ":" not in name:
        raise ConfigError(f"unknown teacher {name!r}: use heuristic, none or module:callable")
    module_name, _, attr = name.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as e:
        raise ConfigError(f"teacher {name!r}: cannot import module {module_name!r} ({e})") from None
    obj = getattr(module, attr, None)
    if obj is None:
        raise ConfigError(f"teacher {name!r}: module {module_name!r} has no {attr!r}")
    if isinstance(obj, type):
        obj = obj()
    if not callable(obj):
        raise ConfigError(f"teacher {name!r} is not callable")
    return obj
