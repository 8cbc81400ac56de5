"""What one built-in env module declares: everything hacaudit knows about that env."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hacaudit.envs.scene import Scene
from hacaudit.envs.spec import EnvSpec


@dataclass(frozen=True)
class BuiltinEnv:
    """A built-in env, as its module under ``hacaudit/envs/`` declares it (its ``ENV``)."""

    spec: EnvSpec
    """The goal space, thresholds and scales (``spec.env_id`` is the registered gymnasium id)."""
    aliases: tuple[str, ...] = ()
    """Other ids that name this env (they resolve to ``spec.env_id``)."""
    defaults: dict[str, Any] = field(default_factory=dict)
    """Settings that differ from the TrainConfig defaults for this env, as nested tables of
    config keys (like a config file's). They apply wherever a run of the env starts from
    its built-in config: ``hacaudit train --env ID``, ``hacaudit config show ID`` and a
    config file whose ``[env]`` names the built-in ID; whatever the file or ``--set`` says
    wins."""
    presets: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Named settings on top of ``defaults`` (``hacaudit train --env ID --preset NAME``), as
    nested tables of config keys. ``"paper"``: the paper's own setting of this env, where
    the defaults depart from it in what the agent is (docs/deviations.md)."""
    teacher: Callable[[Any], Callable[[np.ndarray], np.ndarray]] | None = None
    """The heuristic teacher: called with the made env, it returns a callable from an
    observation to an action (``--teacher heuristic``); None: the env has none."""
    scene: Scene | None = None
    """The viewer's 2D pictures of the env (None: its goal dims as time series only)."""
    dim_names: tuple[str, ...] = ()
    """A short name for each dim of the observation, as reports write them (x, vx, ...);
    empty: ``s[i]``."""

    @property
    def env_id(self) -> str:
        return self.spec.env_id
