"""Frozen, typed run configuration. Saved whole into every log and checkpoint.

Every rule the paper leaves open is a field here, with a docstring saying what
it does and a default chosen by measurement (see ``benchmarks/``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import types
import typing
from dataclasses import dataclass, field
from typing import Any

from hacaudit.envs.spec import MOUNTAIN_CAR, EnvSpec
from hacaudit.errors import ConfigError


@dataclass(frozen=True)
class LearnerConfig:
    """An off-policy deterministic actor-critic (TD3 or DDPG) at one level."""

    algo: str = "td3"
    """"td3" (twin critics, delayed actor, target smoothing) or "ddpg"."""
    hidden: tuple[int, ...] = (64, 64)
    """Hidden layer widths of actor and critic."""
    lr_actor: float = 1e-3
    """Adam learning rate of the actor."""
    lr_critic: float = 1e-3
    """Adam learning rate of the critic."""
    gamma: float = 0.98
    """Discount per decision of this level."""
    tau: float = 0.05
    """Polyak step of the target networks (target <- (1 - tau) target + tau online)."""
    batch_size: int = 128
    """Transitions per gradient step."""
    policy_delay: int = 2
    """TD3: critic updates per actor update (1 for DDPG)."""
    target_noise: float = 0.2
    """TD3: std of the target-policy smoothing noise, in normalised action units."""
    target_noise_clip: float = 0.5
    """TD3: clip of the smoothing noise."""
    buffer_size: int = 200_000
    """Replay capacity in transitions."""
    preact_penalty: float = 0.0
    """Weight of the squared pre-tanh actor output in the actor loss. Keeps the actor out
    of tanh saturation, where its gradient vanishes and it stays stuck in a box corner."""

    def __post_init__(self) -> None:
        if self.algo not in ("td3", "ddpg"):
            raise ConfigError(f"learner algo must be 'td3' or 'ddpg', not {self.algo!r}")
        _positive(self, "lr_actor", "lr_critic", "tau", "batch_size", "policy_delay", "buffer_size")
        if not 0.0 <= self.gamma <= 1.0:
            raise ConfigError(f"gamma must be in [0, 1], not {self.gamma}")
        if not self.hidden or any(h <= 0 for h in self.hidden):
            raise ConfigError("hidden must list positive layer widths")


@dataclass(frozen=True)
class HACConfig:
    """HAC-General with Teacher: the two-level agent and its training rules."""

    H: int = 20
    """Most env steps the bottom level gets to reach a goal."""
    teacher_prob: float = 0.4
    """C: probability that the teacher acts at a top-level decision (0 = no teacher)."""
    teacher_min_frac: float = 0.75
    """The teacher acts for randint(teacher_min_frac * H, H) steps."""
    subgoal_test_prob: float = 0.3
    """Probability that a goal is tested: the bottom level acts without noise."""
    subgoal_penalty: float = -100.0
    """Top-level reward (scaled units) stored for a tested goal that was missed."""
    reduce_fraction: float = 0.5
    """reduceReward(r) = r - reduce_fraction * |r|."""
    hindsight_goals: int = 4
    """Hindsight-goal relabellings of each bottom-level window (random step k each)."""
    final_hindsight_goal: bool = True
    """Also relabel each window with its final state (k = last step)."""
    bottom_noise: float = 0.2
    """Std of the Gaussian exploration noise on bottom actions (normalised units)."""
    top_noise: float = 0.1
    """Std of the Gaussian exploration noise on goals (normalised units)."""
    random_action_prob: float = 0.0
    """Probability of a uniform random env action (used only without a teacher)."""
    random_action_prob_no_teacher: float = 0.2
    """random_action_prob used when teacher_prob is 0."""
    bottom_updates_per_step: float = 0.25
    """Bottom-level gradient steps per env step, run at the end of each episode."""
    top_updates_per_goal: float = 4.0
    """Top-level gradient steps per top-level decision, run at the end of each episode."""
    warmup_steps: int = 1000
    """Env steps before the first gradient step."""
    top: LearnerConfig = field(
        default_factory=lambda: LearnerConfig(gamma=0.98, batch_size=256, preact_penalty=1.0)
    )
    """Learner of the goal-picking policy."""
    bottom: LearnerConfig = field(default_factory=lambda: LearnerConfig(gamma=0.95, batch_size=256))
    """Learner of the goal-reaching policy (its Q is bounded to [-H, 0])."""

    def __post_init__(self) -> None:
        _positive(self, "H")
        for name in ("teacher_prob", "subgoal_test_prob", "random_action_prob",
                     "random_action_prob_no_teacher", "teacher_min_frac"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ConfigError(f"{name} must be in [0, 1], not {v}")
        for name in ("bottom_noise", "top_noise", "bottom_updates_per_step",
                     "top_updates_per_goal", "warmup_steps", "hindsight_goals", "reduce_fraction"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{name} must not be negative, not {getattr(self, name)}")


@dataclass(frozen=True)
class EvalConfig:
    """When and how the agent is evaluated during and after training."""

    every_episodes: int = 5
    """Training episodes between quick evaluations."""
    screen_episodes: int = 5
    """Episodes of the quick evaluation. It stops at the first episode below the solved
    return; a full evaluation follows only if all of them pass."""
    episodes: int = 100
    """Episodes of the full (final) evaluation."""
    stop_when_solved: bool = True
    """End training at the first full evaluation that is solved (see ``min_reach_rate``)."""
    min_reach_rate: float = 0.95
    """An evaluation counts as solved only if its mean goal-reach rate is at least this:
    an agent that wins while ignoring its own goals explains nothing."""
    seed_offset: int = 1_000_000
    """Evaluation episodes use env seeds seed_offset + i, never a training seed."""


@dataclass(frozen=True)
class PlanConfig:
    """How plans are made and how often they are recorded."""

    max_goals: int = 10
    """Most goals in a plan."""
    stop_when_stable: bool = True
    """Appendix E: stop when a goal is within the thresholds of the one before."""
    every_train_steps: int = 100
    """Record a plan every this many training env steps (0 = never)."""


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run needs."""

    env: EnvSpec = MOUNTAIN_CAR
    """The env and its goal space."""
    hac: HACConfig = field(default_factory=HACConfig)
    """Algorithm settings."""
    eval: EvalConfig = field(default_factory=EvalConfig)
    """Evaluation schedule."""
    plan: PlanConfig = field(default_factory=PlanConfig)
    """Plan settings."""
    teacher: str = "heuristic"
    """"heuristic" (the env's built-in teacher), "none", or "module:callable"."""
    seed: int = 0
    """Seeds the env, the networks and every random choice."""
    max_env_steps: int = 30_000
    """Training budget in env steps (teacher steps count)."""
    max_wall_s: float = math.inf
    """Training budget in wall-clock seconds."""
    torch_threads: int = 1
    """torch threads of the training process."""

    def __post_init__(self) -> None:
        _positive(self, "max_env_steps", "torch_threads")
        if self.max_wall_s <= 0:
            raise ConfigError("max_wall_s must be positive")

    @property
    def teacher_enabled(self) -> bool:
        return self.teacher != "none" and self.hac.teacher_prob > 0

    def to_json(self) -> str:
        return json.dumps(to_dict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> TrainConfig:
        return from_dict(cls, json.loads(text))


def with_settings(cfg: TrainConfig, settings: list[str]) -> TrainConfig:
    """``cfg`` with ``key.path=value`` settings applied (values parsed as JSON, else strings).

    >>> with_settings(TrainConfig(), ["hac.H=10", "teacher=none"]).hac.H
    10
    """
    data = to_dict(cfg)
    for item in settings:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"setting {item!r} must look like key.path=value")
        try:
            value = json.loads(raw)
        except json.JSONDecodeError:
            value = raw
        node = data
        parts = key.split(".")
        for part in parts[:-1]:
            if not isinstance(node.get(part), dict):
                raise ConfigError(f"unknown config key {key!r}")
            node = node[part]
        if parts[-1] not in node:
            raise ConfigError(f"unknown config key {key!r}")
        node[parts[-1]] = value
    return from_dict(TrainConfig, data)


def _positive(obj: Any, *names: str) -> None:
    for name in names:
        v = getattr(obj, name)
        if not v > 0:
            raise ConfigError(f"{name} must be positive, not {v}")


def to_dict(obj: Any) -> Any:
    """A config as JSON-ready data (tuples become lists, inf becomes "inf")."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    if isinstance(obj, float) and math.isinf(obj):
        return "inf" if obj > 0 else "-inf"
    return obj


def from_dict(cls: type, data: Any, where: str = "") -> Any:
    """Build config dataclass ``cls`` from ``data``, naming any unknown key or wrong type."""
    if not isinstance(data, dict):
        raise ConfigError(f"{where or cls.__name__}: expected a table, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(f"unknown config key {_join(where, unknown[0])!r}")
    kwargs = {k: _coerce(hints[k], v, _join(where, k)) for k, v in data.items()}
    return cls(**kwargs)


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def _coerce(tp: Any, value: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if dataclasses.is_dataclass(tp):
        return from_dict(tp, value, where)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return _coerce(inner[0], value, where)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"config key {where!r} must be a list")
        item = args[0] if args else Any
        return tuple(_coerce(item, v, where) for v in value)
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"config key {where!r} must be a table")
        return dict(value)
    if tp is float:
        if value in ("inf", "-inf"):
            return float(value)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"config key {where!r} must be a number, not {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"config key {where!r} must be an integer, not {value!r}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"config key {where!r} must be true or false, not {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"config key {where!r} must be a string, not {value!r}")
        return value
    return value
