"""Frozen, typed run configuration. Saved whole into every log and checkpoint.

Every rule the paper leaves open is a field here, with a docstring saying what
it does and a default chosen by measurement (see ``benchmarks/``).
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import inspect
import json
import math
import re
import textwrap
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hacaudit.algo.registry import trainers
from hacaudit.envs.spec import BUILTIN, MOUNTAIN_CAR, EnvSpec
from hacaudit.errors import ConfigError


@dataclass(frozen=True)
class LearnerConfig:
    """An off-policy actor-critic (TD3, DDPG or SAC) at one level."""

    algo: str = "td3"
    """"td3" (twin critics, delayed actor, target smoothing), "ddpg", or "sac" (a squashed
    Gaussian policy with twin critics and a fixed entropy temperature, as the paper's own
    code used; it explores by sampling its policy, so the hac.*_noise settings do not apply)."""
    sac_alpha: float = 0.01
    """SAC: the entropy temperature, fixed (the paper's code: 0.01)."""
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
    bc_weight: float = 0.0
    """Behaviour cloning of the teacher: with a weight > 0 the level also keeps the
    transitions of the teacher's windows in a second buffer, and its actor loss becomes
    -Q / mean|Q| + bc_weight * (mean squared distance to the teacher's action there), as
    in TD3+BC. At the bottom level the teacher's actions are cloned (under the goals its
    windows reached), at the top level the goals it reached. 0 (the default, and the
    paper): the teacher's steps are ordinary transitions."""

    def __post_init__(self) -> None:
        if self.algo not in ("td3", "ddpg", "sac"):
            raise ConfigError(f"learner algo must be 'td3', 'ddpg' or 'sac', not {self.algo!r}")
        if not (self.sac_alpha >= 0 and math.isfinite(self.sac_alpha)):
            raise ConfigError(f"sac_alpha must be finite and not negative, not {self.sac_alpha}")
        _positive(self, "lr_actor", "lr_critic", "tau", "batch_size", "policy_delay", "buffer_size")
        if not (self.bc_weight >= 0 and math.isfinite(self.bc_weight)):
            raise ConfigError(f"bc_weight must be finite and not negative, not {self.bc_weight}")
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
    bottom_terminal_reward: float = -1.0
    """Bottom-level reward of a step that ends the episode without reaching the goal (its
    discount is 0). -1 counts it as one missed step, which is right where the episode ends
    at the target (MountainCar's flag); where it ends in a crash (LunarLander), -H makes a
    crash the worst outcome instead of a way out of the -1 per step."""
    state_half_width: tuple[float, ...] = ()
    """Networks see each observation dim as (s - centre) / half_width. Empty: half the
    observation space's range (where bounded). Give one value per observation dim where
    that range is much wider than the states met (LunarLander's velocities: +-10)."""
    goal_offset_thresholds: float = 0.0
    """The bottom level sees goal - state in units of this many reach thresholds per goal
    dim (10: a goal is reached below 0.1 in every dim). 0: in half-widths of the goal box."""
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
        for name in ("bottom_noise", "top_noise", "bottom_updates_per_step", "goal_offset_thresholds",
                     "top_updates_per_goal", "warmup_steps", "hindsight_goals", "reduce_fraction"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{name} must not be negative, not {getattr(self, name)}")
        if any(not (w > 0 and math.isfinite(w)) for w in self.state_half_width):
            raise ConfigError("state_half_width must list positive, finite widths")


@dataclass(frozen=True)
class EvalConfig:
    """When and how the agent is evaluated during and after training."""

    every_episodes: int = 2
    """Training episodes between quick evaluations (cheap: a screen stops at its first
    unsolved episode)."""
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

    def __post_init__(self) -> None:
        _positive(self, "every_episodes", "screen_episodes", "episodes")
        if not 0.0 <= self.min_reach_rate <= 1.0:
            raise ConfigError(f"eval.min_reach_rate must be in [0, 1], not {self.min_reach_rate}")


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
    """"heuristic" (the env's built-in teacher), "none", "module:callable" or "sb3:PATH.zip"."""
    seed: int = 0
    """Seeds the env, the networks and every random choice."""
    max_env_steps: int = 30_000
    """Training budget in env steps (teacher steps count)."""
    max_wall_s: float = math.inf
    """Training budget in wall-clock seconds."""
    torch_threads: int = 1
    """torch threads of the training process."""
    resume_every_episodes: int = 10
    """Training episodes between the resume states written to resume.pt, from which
    ``hacaudit train --resume`` continues a killed run exactly (0 = never)."""
    algo: str = "hac-general"
    """The trainer (:mod:`hacaudit.algo.registry`), not an algorithm name: "hac-general" (goals
    are a state and a minimum reward; the teacher is its own switch) or "hac" (the original HAC
    baseline: state-only goals, the top level given env.end_goal, reward -1 per step, env reward
    ignored; no teacher). The algorithm names (hac-general-teacher, hac-general, hac) combine it
    with the teacher."""

    def __post_init__(self) -> None:
        _positive(self, "max_env_steps", "torch_threads")
        if self.max_wall_s <= 0:
            raise ConfigError("max_wall_s must be positive")
        if self.resume_every_episodes < 0:
            raise ConfigError("resume_every_episodes must be 0 (never) or positive")
        if self.algo not in trainers():
            raise ConfigError(f"algo must be one of {', '.join(trainers())}, not {self.algo!r}")
        if self.algo == "hac":
            if self.teacher_enabled:
                raise ConfigError(f"algo 'hac' trains without a teacher; set teacher = \"none\" (not {self.teacher!r})")
            if self.env.end_goal is None:
                raise ConfigError(f"algo 'hac' needs an end goal, and env {self.env.env_id!r} has none: "
                                  "set env.end_goal (goal dims only), e.g. --set env.end_goal=[0.48,0.04]")
            if self.env.goal_dims and len(self.env.end_goal) != len(self.env.goal_dims):
                raise ConfigError(f"env.end_goal has {len(self.env.end_goal)} values; "
                                  f"goal_dims has {len(self.env.goal_dims)}")

    @property
    def teacher_enabled(self) -> bool:
        return self.teacher != "none" and self.hac.teacher_prob > 0

    def to_json(self) -> str:
        return json.dumps(to_dict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> TrainConfig:
        return from_dict(cls, _with_terminal_box(json.loads(text)))


def _with_terminal_box(data: Any) -> Any:
    """A config saved before ``env.terminal_low/high`` and ``env.rest_dims`` existed
    (checkpoints, logs): a built-in env with the built-in goal dims takes the built-in
    terminal box and rest dims, as a new run would."""
    env = data.get("env") if isinstance(data, dict) else None
    if not isinstance(env, dict) or {"terminal_low", "terminal_high", "rest_dims"} & set(env):
        return data
    base = BUILTIN.get(env.get("env_id", ""))
    if base is not None and tuple(env.get("goal_dims", ())) == base.goal_dims:
        env = {**env, "terminal_low": list(base.terminal_low), "terminal_high": list(base.terminal_high),
               "rest_dims": list(base.rest_dims)}
        return {**data, "env": env}
    return data


# ---- per-env defaults -------------------------------------------------------------

ENV_DEFAULTS: dict[str, dict[str, Any]] = {
    # LunarLander (benchmarks/bench_train.py --env LunarLander-v3): the paper's teacher
    # probability and subgoal penalty (FACTS.md), and what learning needed on top of them:
    # - bottom_terminal_reward: a crash ends the episode; at -1 it was the bottom level's
    #   cheapest way out of -1 per step, and it learnt to crash within ~100 steps.
    # - state_half_width / goal_offset_thresholds: the observation box is +-10 for the
    #   velocities (seen: +-1), and goal offsets in goal-box units put a y threshold at 0.02.
    # - bc_weight at both levels: cloning the teacher's actions and the goals it reached.
    #   Without it (H = 40), no agent goal was reached in 40k steps; with cloning at the
    #   bottom level only, none in 87k. At the top level 5: at 1 the
    #   Q term pulled the goals' desired reward well above what 10 steps collect.
    # - 2x256 networks (the paper's size): with 2x64 the goals' y and vy were too coarse
    #   for 85% reach on some seeds.
    # - H = 10, not the paper's 40: goals 10 steps ahead are predicted within the thresholds
    #   (40 steps ahead: reach 0% in training); the teacher then acts for 8-10 steps.
    # - min_reach_rate 0.85: the bar (the paper's agent: 74% mean; its shipped
    #   checkpoint on LunarLander-v3: 61%).
    "LunarLander-v3": {
        "max_env_steps": 1_000_000,
        "hac": {
            "H": 10,
            "teacher_prob": 0.5,
            "subgoal_penalty": -10.0,
            "top_updates_per_goal": 2.0,
            "bottom_terminal_reward": -10.0,
            "state_half_width": [1.0, 1.0, 2.0, 2.0, 1.0, 2.0, 0.5, 0.5],
            "goal_offset_thresholds": 10.0,
            "top": {"bc_weight": 5.0, "hidden": [256, 256]},
            "bottom": {"bc_weight": 1.0, "hidden": [256, 256]},
        },
        "eval": {"min_reach_rate": 0.85},
    },
    # Pendulum (benchmarks/bench_pendulum.py; its goal box and solved return: envs/spec.py).
    # No end goal and no terminal state, so bottom_terminal_reward does not apply. Measured
    # on seed 0 at 60k env steps, 30 evaluation episodes (the teacher alone: -139.5 there):
    # - MountainCar's settings (H = 20, C = 0.4, no cloning): -535.9, reach 70.5%.
    # - bc_weight at the bottom level only: the goals were reached (70.7%) but the top
    #   level asked for goals that hang down: -777.4.
    # - bc_weight at both levels (5 at the top, 1 at the bottom, as for LunarLander):
    #   -149.1, but with the goal box of cos at [-1, 1] only 12.5% of the goals were
    #   reached; with the wider box of envs/spec.py, -143.7 and reach 99.6%.
    # - bottom bc_weight 3, not 1: at 1 (wide box) seed 1 evaluated at -224.7 (100 episodes,
    #   reach 99.0%); at 3, -159.2 (30 episodes, reach 99.4%). The bottom level then follows
    #   the teacher's swing-up more closely.
    # - H = 10 and C = 0.5: goals 10 steps ahead during the swing-up (H = 20 with cloning
    #   at both levels: -144.3, reach 8.5%, before the box was widened).
    # - max_env_steps 60,000: the budget the benchmark measures.
    # - min_reach_rate 0.9: an evaluation counts as solved only if its goals explain it.
    "Pendulum-v1": {
        "max_env_steps": 60_000,
        "hac": {
            "H": 10,
            "teacher_prob": 0.5,
            "top": {"bc_weight": 5.0},
            "bottom": {"bc_weight": 3.0},
        },
        "eval": {"min_reach_rate": 0.9},
    },
}
"""Settings that differ from the TrainConfig defaults for a built-in env, as nested tables
of config keys (like a config file's). They apply wherever a run of that env starts from
its built-in config: ``hacaudit train --env ID``, ``hacaudit config show ID`` and a config
file whose ``[env]`` names the built-in ID; whatever the file or ``--set`` says wins."""


def config_for_env(spec: EnvSpec) -> TrainConfig:
    """The starting config of a run of ``spec``: TrainConfig's defaults with ``env=spec``, then,
    for a built-in env (a registered id, no entry point), its :data:`ENV_DEFAULTS`.

    >>> from hacaudit.envs.spec import LUNAR_LANDER
    >>> config_for_env(LUNAR_LANDER).hac.H, config_for_env(MOUNTAIN_CAR) == TrainConfig()
    (10, True)
    """
    base = to_dict(TrainConfig())
    base["env"] = to_dict(spec)
    return from_dict(TrainConfig, _with_env_defaults(base))


def _with_env_defaults(base: dict) -> dict:
    """``base`` (a config as data) with the ENV_DEFAULTS of its env merged in, if it has any."""
    env = base.get("env") or {}
    if env.get("entry_point"):
        return base
    over = ENV_DEFAULTS.get(env.get("env_id", ""))
    return _merge(base, over) if over else base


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
    required = [f.name for f in dataclasses.fields(cls)
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    missing = [k for k in required if k not in data]
    if missing:
        raise ConfigError(f"config key {_join(where, missing[0])!r} is missing")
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


# ---- config files ------------------------------------------------------------------


def config_from_data(data: Any) -> TrainConfig:
    """A TrainConfig from nested tables (a parsed TOML or JSON config file).

    Every key is optional: what the data leaves out keeps its default. The env
    table starts from the built-in spec of its ``env_id`` when there is one (so
    ``[env] env_id = "LunarLander-v3"`` alone is the built-in LunarLander), else
    from an empty goal space that is derived when the env is made. When
    ``goal_dims`` picks some of a built-in spec's dims, that spec's bounds and
    thresholds of those dims are kept. A built-in env's :data:`ENV_DEFAULTS` apply
    under the data (the file's own keys win). Tables merge key by key, ``env_kwargs``
    included. Unknown keys and wrong types raise a ConfigError naming the key.
    """
    if not isinstance(data, dict):
        raise ConfigError(f"a config must be a table of keys, not {type(data).__name__}")
    base = to_dict(TrainConfig())
    env = data.get("env")
    if isinstance(env, dict):
        base["env"] = _env_base(env)
        base = _with_env_defaults(base)
    return from_dict(TrainConfig, _merge(base, data))


def _env_base(table: dict) -> dict:
    from hacaudit.envs.spec import ALIASES, BUILTIN

    env_id = table.get("env_id")
    entry = table.get("entry_point") or ""
    if env_id is None and not entry:
        return to_dict(TrainConfig().env)
    if not isinstance(env_id, (str, type(None))) or not isinstance(entry, str):
        return to_dict(TrainConfig().env)  # from_dict names the wrong type
    env_id = ALIASES.get(env_id, env_id) if env_id else entry
    if entry or env_id not in BUILTIN:
        return to_dict(EnvSpec(env_id=env_id, entry_point=entry))
    base = to_dict(BUILTIN[env_id])
    base["env_id"] = env_id
    dims = table.get("goal_dims")
    if isinstance(dims, list) and dims != base["goal_dims"]:
        index = {d: i for i, d in enumerate(base["goal_dims"])}
        keep = all(isinstance(d, int) and d in index for d in dims)
        for key in ("goal_low", "goal_high", "thresholds", "end_goal", "terminal_low", "terminal_high"):
            if key in table or not base.get(key):
                continue
            base[key] = [base[key][index[d]] for d in dims] if keep else ([] if key != "end_goal" else None)
        if "rest_dims" not in table and base.get("rest_dims"):  # positions in the goal: remap
            at_rest = [base["goal_dims"][i] for i in base["rest_dims"]]
            base["rest_dims"] = sorted(dims.index(g) for g in at_rest if keep and g in dims)
    return base


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = v
    return out


def load_config_file(path: str | Path) -> TrainConfig:
    """The TrainConfig of a TOML (or ``.json``) config file; errors name the file and the key."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file {path} does not exist")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"config file {path} cannot be read: {e}") from None
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise ConfigError(f"{path}: not valid JSON: {e}") from None
    else:
        tomllib = _tomllib()
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise ConfigError(f"{path}: not valid TOML: {str(e).splitlines()[0]}") from None
    try:
        return config_from_data(data)
    except ConfigError as e:
        raise ConfigError(f"{path}: {e}") from None


def _tomllib():
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    return tomllib


# ---- writing TOML ----------------------------------------------------------------------


def to_toml(cfg: Any, header: str = "", comments: bool = True) -> str:
    """``cfg`` as a TOML config file that :func:`config_from_data` reads back to an equal config.

    Tables become ``[a.b]`` sections, free dicts (``env_kwargs``) inline tables,
    infinities the strings "inf" / "-inf" (as in the JSON form); None values are
    left out. With ``comments``, each key gets the first line of its field's doc.
    """
    lines = [f"# {line}".rstrip() for line in header.splitlines()] if header else []
    _emit(lines, to_dict(cfg), type(cfg), [], comments)
    return "\n".join(lines).strip("\n") + "\n"


def _emit(lines: list[str], data: dict, cls: type, path: list[str], comments: bool) -> None:
    hints = typing.get_type_hints(cls)
    docs = _field_docs(cls) if comments else {}
    tables = [k for k in data if dataclasses.is_dataclass(hints.get(k))]
    if path:
        if lines:
            lines.append("")
        lines.append(f"[{'.'.join(_toml_key(p) for p in path)}]")
    for k, v in data.items():
        if k in tables:
            continue
        if comments and docs.get(k):
            lines.append(f"# {docs[k]}")
        if v is None:
            lines.append(f"# {_toml_key(k)} is not set")
            continue
        lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
    for k in tables:
        _emit(lines, data[k], hints[k], path + [k], comments)


def _toml_key(key: str) -> str:
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else _toml_string(key)


def _toml_string(s: str) -> str:
    out = []
    for ch in s:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ch == "\n":
            out.append("\\n")
        elif ch == "\t":
            out.append("\\t")
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return _toml_string("inf" if v > 0 else "-inf")
        return repr(v)
    if isinstance(v, str):
        return _toml_string(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        items = [f"{_toml_key(str(k))} = {_toml_value(x)}" for k, x in v.items() if x is not None]
        return "{ " + ", ".join(items) + " }" if items else "{}"
    if v is None:
        raise ConfigError("TOML has no null value")
    raise ConfigError(f"cannot write {type(v).__name__} as TOML")


@functools.cache
def _field_docs(cls: type) -> dict[str, str]:
    """First line of each field's attribute docstring (the string after its annotation)."""
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    except (OSError, TypeError, SyntaxError):
        return {}
    body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
    docs = {}
    for node, nxt in zip(body, body[1:]):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                and isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant)
                and isinstance(nxt.value.value, str)):
            docs[node.target.id] = " ".join(nxt.value.value.split("\n\n")[0].split())
    return docs
