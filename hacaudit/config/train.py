"""Frozen, typed run configuration. Saved whole into every log and checkpoint.

Every rule the paper leaves open is a field here (the evaluation's in
:mod:`hacaudit.config.eval`), with a docstring saying what it does and a default
chosen by measurement (see ``benchmarks/``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

from hacaudit.algo.registry import trainers
from hacaudit.config.data import from_dict, merge_tables, positive, to_dict
from hacaudit.config.eval import EvalConfig
from hacaudit.config.saved import as_saved
from hacaudit.envs import ids
from hacaudit.envs.registry import builtin, builtin_spec
from hacaudit.envs.spec import EnvSpec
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
    smooth_weight: float = 0.0
    """Top level only: weight of a smoothness term in the actor loss, the mean squared change
    of the goal it picks when its input state moves by Gaussian noise of ``smooth_noise``
    reach thresholds in each goal dim (a spatial smoothness term, as in CAPS). It asks the
    goal-picker not to move its goal for a change of state the goals cannot resolve
    (Appendix D.2 sensitivity). 0: off."""
    smooth_noise: float = 0.25
    """Std of that input noise, in reach thresholds per goal dim."""
    consistency_weight: float = 0.0
    """Top level only: weight of a plan-consistency term in the actor loss. Where a window
    reached its goal, the goal picked from the state reached is pulled towards the goal
    picked from the goal state itself (what a plan assumes), the gap measured in reach
    thresholds (hacaudit/agent/plan_terms.py). Both plan terms are weighed against the
    mean size of the Q term: a weight of 1 puts one squared threshold of gap on a par with
    it. 0: off."""
    lead_weight: float = 0.0
    """Top level only: weight of a term that asks for goals which lie ahead. Where the
    world moved at least ``min_lead`` thresholds during a window, it is the squared
    shortfall (in thresholds) of the picked goal's distance from its state below
    ``min_lead``; where it stood still, "stay here" goals cost nothing. 0: off."""
    min_lead: float = 1.5
    """The lead, in reach thresholds (largest over the goal dims), that lead_weight asks of a goal."""
    lead_free: str = "still"
    """Where lead_weight leaves "stay here" goals free: ``"still"``, where the world moved
    less than ``min_lead`` thresholds during the window; ``"at_rest"``, where the state is
    at rest by the env spec (``env.rest_dims``, the velocities, within their thresholds of
    0), however short the window was; ``"none"``, nowhere: every goal must lead."""

    def __post_init__(self) -> None:
        if self.algo not in ("td3", "ddpg", "sac"):
            raise ConfigError(f"learner algo must be 'td3', 'ddpg' or 'sac', not {self.algo!r}")
        if not (self.sac_alpha >= 0 and math.isfinite(self.sac_alpha)):
            raise ConfigError(f"sac_alpha must be finite and not negative, not {self.sac_alpha}")
        positive(self, "lr_actor", "lr_critic", "tau", "batch_size", "policy_delay", "buffer_size")
        if not (self.bc_weight >= 0 and math.isfinite(self.bc_weight)):
            raise ConfigError(f"bc_weight must be finite and not negative, not {self.bc_weight}")
        for name in ("smooth_weight", "smooth_noise", "consistency_weight", "lead_weight", "min_lead"):
            v = getattr(self, name)
            if not (v >= 0 and math.isfinite(v)):
                raise ConfigError(f"{name} must be finite and not negative, not {v}")
        if self.lead_free not in LEAD_FREE:
            raise ConfigError(f"lead_free must be 'still', 'at_rest' or 'none', not {self.lead_free!r}")
        if not 0.0 <= self.gamma <= 1.0:
            raise ConfigError(f"gamma must be in [0, 1], not {self.gamma}")
        if not self.hidden or any(h <= 0 for h in self.hidden):
            raise ConfigError("hidden must list positive layer widths")


#: Where LearnerConfig.lead_free may leave "stay here" goals free.
LEAD_FREE = ("still", "at_rest", "none")

#: LearnerConfig weights of terms only the two-level agent's goal-picker has.
TOP_LEVEL_TERMS = ("smooth_weight", "consistency_weight", "lead_weight")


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
    updates_per_episode: int = 0
    """Gradient steps per level after each episode, added to the rates above (paper's code: 40)."""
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
        positive(self, "H")
        for name in ("teacher_prob", "subgoal_test_prob", "random_action_prob",
                     "random_action_prob_no_teacher", "teacher_min_frac"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ConfigError(f"{name} must be in [0, 1], not {v}")
        for name in ("bottom_noise", "top_noise", "bottom_updates_per_step", "goal_offset_thresholds", "top_updates_per_goal",
                     "updates_per_episode", "warmup_steps", "hindsight_goals", "reduce_fraction"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{name} must not be negative, not {getattr(self, name)}")
        if any(not (w > 0 and math.isfinite(w)) for w in self.state_half_width):
            raise ConfigError("state_half_width must list positive, finite widths")
        for name in TOP_LEVEL_TERMS:
            if getattr(self.bottom, name) > 0:
                raise ConfigError(f"bottom.{name}: the term is the goal-picker's (top level) only")


@dataclass(frozen=True)
class PlanConfig:
    """How plans are made and how often they are recorded."""

    max_goals: int = 10
    """Most goals in a plan."""
    stop_when_stable: bool = True
    """Appendix E: stop when a goal is within the thresholds of the one before."""
    every_train_steps: int = 100
    """Record a plan every this many training env steps (0 = never)."""


#: The budget field of TrainConfig that each budget stop spent (``RunEnded.reason`` -> field):
#: what raising a finished run's budget must raise (``hacaudit train --resume RUN --steps N``).
BUDGET_FIELDS = {"env steps": "max_env_steps", "wall time": "max_wall_s"}


#: The largest ``seed``: the env's, numpy's and torch's seeds all take it.
MAX_SEED = 2**32 - 1


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run needs."""

    env: EnvSpec = builtin_spec(ids.DEFAULT)
    """The env and its goal space (by default, the built-in env that ``envs.ids.DEFAULT`` names)."""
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
        positive(self, "max_env_steps", "torch_threads")
        if not 0 <= self.seed <= MAX_SEED:
            raise ConfigError(f"seed must be a whole number from 0 to {MAX_SEED:,}, not {self.seed}")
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
                                  "set env.end_goal (goal dims only), e.g. env.end_goal = [0.48, 0.04]")
            if self.env.goal_dims and len(self.env.end_goal) != len(self.env.goal_dims):
                raise ConfigError(f"env.end_goal has {len(self.env.end_goal)} values; "
                                  f"goal_dims has {len(self.env.goal_dims)}")
            for name in TOP_LEVEL_TERMS:
                if getattr(self.hac.top, name) > 0:
                    raise ConfigError(f"algo 'hac' has no plan terms: hac.top.{name} must be 0")

    @property
    def teacher_enabled(self) -> bool:
        return self.teacher != "none" and self.hac.teacher_prob > 0

    def to_json(self) -> str:
        return json.dumps(to_dict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> TrainConfig:
        """A config saved in a log or checkpoint, read as the run that saved it ran (keys that
        older versions did not write: :func:`hacaudit.config.saved.as_saved`)."""
        return from_dict(cls, as_saved(json.loads(text)))


# ---- per-env defaults -------------------------------------------------------------


def config_for_env(spec: EnvSpec) -> TrainConfig:
    """The starting config of a run of ``spec``: TrainConfig's defaults with ``env=spec``, then,
    for a built-in env (a registered id, no entry point), its defaults
    (:attr:`hacaudit.envs.builtin.BuiltinEnv.defaults`).

    >>> from hacaudit.envs.lunar_lander import LUNAR_LANDER
    >>> from hacaudit.envs.mountain_car import MOUNTAIN_CAR
    >>> config_for_env(LUNAR_LANDER).hac.H, config_for_env(MOUNTAIN_CAR).hac.top.smooth_weight
    (40, 100.0)
    >>> config_for_env(MOUNTAIN_CAR).hac.H == TrainConfig().hac.H
    True
    """
    base = to_dict(TrainConfig())
    base["env"] = to_dict(spec)
    return from_dict(TrainConfig, with_env_defaults(base))


def with_preset(cfg: TrainConfig, name: str) -> TrainConfig:
    """``cfg`` with the preset ``name`` of its built-in env merged in
    (:attr:`hacaudit.envs.builtin.BuiltinEnv.presets`); a ConfigError names the known ones.

    >>> from hacaudit.envs.lunar_lander import LUNAR_LANDER
    >>> paper = with_preset(config_for_env(LUNAR_LANDER), "paper")
    >>> paper.hac.H, paper.hac.top.bc_weight, paper.hac.bottom.bc_weight
    (40, 0.0, 0.0)
    """
    known = builtin(cfg.env.env_id) if not cfg.env.entry_point else None
    presets = known.presets if known is not None else {}
    if name not in presets:
        names = ", ".join(sorted(presets)) or "none"
        raise ConfigError(f"{cfg.env.env_id or cfg.env.entry_point} has no preset {name!r} (its presets: {names})")
    return from_dict(TrainConfig, merge_tables(to_dict(cfg), presets[name]))


def with_env_defaults(base: dict) -> dict:
    """``base`` (a config as data) with the defaults of its built-in env merged in, if it has any."""
    env = base.get("env") or {}
    if env.get("entry_point"):
        return base
    known = builtin(env.get("env_id", ""))
    return merge_tables(base, known.defaults) if known is not None and known.defaults else base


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
