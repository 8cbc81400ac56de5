"""Which 2D picture a log's env gets: the scene its built-in env declares
(:attr:`hacaudit.envs.builtin.BuiltinEnv.scene`, plain data), when the log's goal dims
are the ones that scene draws. Any other env gets none; its goal dims are drawn as
time series only (they are for every env).
"""

from __future__ import annotations

from hacaudit.envs.registry import builtin
from hacaudit.envs.scene import Scene


def scene_for(env_id: str, goal_dims: tuple[int, ...]) -> tuple[Scene, str | None]:
    """The scene of an env and, when it gets no 2D picture, a one-line reason why."""
    names = tuple(f"s{d}" for d in goal_dims)
    known = builtin(env_id)
    if known is None or known.scene is None:
        return (Scene("none", (), names),
                f"no 2D picture for env {env_id!r}: its goal dims are shown as time series")
    dims = known.spec.goal_dims
    if tuple(goal_dims) != dims:
        return (Scene("none", (), names),
                f"the log's goal dims {list(goal_dims)} are not the {env_id} picture's "
                f"{list(dims)}: goal dims are shown as time series only")
    return known.scene, None
