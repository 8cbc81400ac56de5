"""What a run is made of: its env, its agent (from the algorithm registry), its teacher
checked on a first observation, the starting config of an env, and its RunStarted event."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from importlib import metadata

import numpy as np
import torch

from hacaudit import episode_record, numerics
from hacaudit.agent.hierarchy import HierarchicalAgent
from hacaudit.algo.registry import trainer_class
from hacaudit.config import TrainConfig, config_for_env
from hacaudit.errors import ConfigError
from hacaudit.events import GoalSpace, RunStarted
from hacaudit.teachers import make_teacher


def make_env(cfg: TrainConfig):
    """The gymnasium env of ``cfg``, or a ConfigError that says why not.

    ``cfg.env.entry_point`` ("module:factory"), when set, is called with
    ``env_kwargs`` instead of ``gymnasium.make(env_id, **env_kwargs)``.
    """
    import gymnasium as gym

    spec = cfg.env
    if spec.entry_point:
        from hacaudit.envs.entry_points import load_object

        factory = load_object(spec.entry_point, "env entry point")
        if not callable(factory):
            raise ConfigError(f"env entry point {spec.entry_point!r} is not callable")
        try:
            env = factory(**spec.env_kwargs)
        except Exception as e:  # a user's factory: any failure is a configuration problem
            first = str(e).strip().splitlines()[0] if str(e).strip() else ""
            raise ConfigError(
                f"env entry point {spec.entry_point!r} failed: {type(e).__name__}: {first}"
            ) from None
        name = spec.entry_point
        if not (hasattr(env, "reset") and hasattr(env, "step")):
            raise ConfigError(f"env entry point {name!r} returned {type(env).__name__}, not an env")
    else:
        name = spec.env_id
        try:
            env = gym.make(spec.env_id, **spec.env_kwargs)
        except gym.error.Error as e:
            first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise ConfigError(f"cannot make env {spec.env_id!r}: {first}") from None
        except TypeError as e:  # an unknown keyword in env_kwargs
            raise ConfigError(f"cannot make env {spec.env_id!r} with env_kwargs {spec.env_kwargs}: {e}") from None
    obs_space = getattr(env, "observation_space", None)
    act_space = getattr(env, "action_space", None)
    if not isinstance(obs_space, gym.spaces.Box) or not isinstance(act_space, gym.spaces.Box):
        raise ConfigError(
            f"env {name!r} must have Box observation and action spaces, not "
            f"{type(obs_space).__name__} and {type(act_space).__name__}"
        )
    if len(obs_space.shape) != 1 or len(act_space.shape) != 1:
        raise ConfigError(
            f"env {name!r} must have 1-D observations and actions, not shapes "
            f"{obs_space.shape} and {act_space.shape}"
        )
    n_obs = obs_space.shape[0]
    if spec.goal_dims and (max(spec.goal_dims) >= n_obs or min(spec.goal_dims) < 0):
        raise ConfigError(f"goal_dims {spec.goal_dims} do not fit the {n_obs}-dim observation")
    return env


def prepare(cfg: TrainConfig, warn: Callable[[str], None] | None = None):
    """Env, evaluation env, teacher and the completed config of a training run.

    The teacher is tried once on a first observation, so that a bad one fails
    here, in one line, rather than in the middle of training. Where the env has
    no full goal space in ``cfg``, it is derived (:mod:`hacaudit.envs.derive`),
    ``warn`` is told so in one line, and the returned config holds the result.
    """
    from hacaudit.envs.derive import complete_spec

    env = make_env(cfg)
    teacher = make_teacher(cfg.teacher, cfg.env.env_id, env, warn) if cfg.teacher_enabled else None
    if teacher is not None:
        check_teacher(teacher, cfg.teacher, make_env(cfg), cfg.seed)
    if not cfg.env.complete:
        d = complete_spec(cfg.env, lambda: make_env(cfg), H=cfg.hac.H, seed=cfg.seed,
                          teacher=teacher, reduce_fraction=cfg.hac.reduce_fraction)
        cfg = replace(cfg, env=d.spec)
        message = d.warning()
        if message and warn is not None:
            warn(message)
    eval_env = make_env(cfg)
    return cfg, env, eval_env, teacher


def check_teacher(teacher, name: str, env, seed: int = 0) -> None:
    """Call ``teacher`` on one observation of ``env``; a ConfigError if its action does not fit."""
    obs, _ = env.reset(seed=seed)
    try:
        action = np.asarray(teacher(np.asarray(obs, dtype=np.float64)), dtype=np.float64)
    except Exception as e:  # a user's teacher: any failure is a configuration problem
        first = str(e).strip().splitlines()[0] if str(e).strip() else ""
        raise ConfigError(f"teacher {name!r} failed on a first observation: {type(e).__name__}: {first}") from None
    shape = env.action_space.shape
    if action.size != int(np.prod(shape)):
        raise ConfigError(
            f"teacher {name!r} returned an action of shape {action.shape}; the env's actions have shape {shape}"
        )
    if not np.all(np.isfinite(action)):
        raise ConfigError(f"teacher {name!r} returned a non-finite action {action.tolist()}")
    close = getattr(env, "close", None)
    if close is not None:
        close()


def starting_config(env_id: str, entry_point: str = "", teacher: str | None = None,
                    warn: Callable[[str], None] | None = None) -> TrainConfig:
    """The configuration a run of this env starts from: the built-in one, else a derived one.

    For an env without a built-in spec the goal space is derived as training
    would derive it (from the observation space and a seeded rollout), so the
    result is a complete starting file; its teacher is "none" unless given.
    """
    from hacaudit.envs.registry import spec_for
    from hacaudit.envs.spec import EnvSpec

    spec = EnvSpec(env_id=env_id or entry_point, entry_point=entry_point) if entry_point else spec_for(env_id)
    builtin = spec.complete
    cfg = replace(config_for_env(spec), teacher=teacher or ("heuristic" if builtin else "none"))
    if not builtin:
        cfg = prepare(cfg, warn)[0]
    return cfg


def new_agent(cfg: TrainConfig, obs_low, obs_high, act_low, act_high, rng: np.random.Generator) -> HierarchicalAgent:
    """A fresh agent of the kind ``cfg``'s trainer trains (its ``agent_class``), for these space bounds."""
    cls = trainer_class(cfg).agent_class
    return cls(cfg.env, cfg.hac, np.asarray(obs_low), np.asarray(obs_high), np.asarray(act_low),
               np.asarray(act_high), rng)


def build_agent(cfg: TrainConfig, env) -> HierarchicalAgent:
    """The agent of a run of ``cfg`` on ``env``, its weights seeded by ``cfg.seed``."""
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(np.random.SeedSequence(cfg.seed).spawn(3)[2])
    return new_agent(cfg, env.observation_space.low, env.observation_space.high,
                     env.action_space.low, env.action_space.high, rng)


def package_versions() -> dict[str, str]:
    """The versions a log records: packages, the numerics settings and the CPU."""
    out = {}
    for name in ("hacaudit", "torch", "gymnasium", "numpy", "mcap", "protobuf"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "unknown"
    out["numerics"] = numerics.describe()
    out["cpu"] = numerics.cpu_model()
    return out


def goal_space(cfg: TrainConfig, env=None) -> GoalSpace:
    """The typed goal space a log of ``cfg`` records (``RunStarted.goal_space``); the
    observation box from ``env`` (unbounded where no env is given)."""
    from hacaudit.envs.registry import builtin

    spec = cfg.env
    n_obs = max(spec.goal_dims, default=-1) + 1
    if env is not None:
        low = np.asarray(env.observation_space.low, dtype=np.float64).ravel()
        high = np.asarray(env.observation_space.high, dtype=np.float64).ravel()
    else:
        low, high = np.full(n_obs, -np.inf), np.full(n_obs, np.inf)
    known = builtin(spec.env_id)
    names = known.scene.dim_names if known is not None and known.scene is not None else ()
    if len(names) != len(spec.goal_dims):
        names = tuple(f"obs{d}" for d in spec.goal_dims)
    return GoalSpace(
        env_id=spec.env_id, observation_low=low, observation_high=high,
        goal_dims=tuple(int(d) for d in spec.goal_dims), goal_dim_names=tuple(names),
        thresholds=np.asarray(spec.thresholds, dtype=np.float64), horizons=(int(cfg.hac.H),),
        reward_goals=bool(trainer_class(cfg).agent_class.reward_goals),
        rest_dims=tuple(int(i) for i in spec.rest_dims),
        terminal_low=np.asarray(spec.terminal_low, dtype=np.float64),
        terminal_high=np.asarray(spec.terminal_high, dtype=np.float64),
    )


def run_started(cfg: TrainConfig, kind: str, env=None) -> RunStarted:
    """The first event of a training (``kind`` "train") or evaluation ("eval") log, with its
    goal space (the observation box from ``env``), built by the format's one writer."""
    return episode_record.run_started(goal_space(cfg, env), kind, cfg.seed, None, config_json=cfg.to_json(),
                                      versions=package_versions())
