"""The sensitivity probe (Appendix D.2): perturb logged states, re-query goals and plans.

The one audit that runs the policy. :func:`probe` loads the agent of a checkpoint
(without its env, as ``hacaudit explain`` does), samples states from the
``EnvStep`` events of a log, and for each sampled state and each noise scale:

1. perturbs the state's **goal dims** by Gaussian noise of standard deviation
   ``scale * threshold`` (per dim); the other dims are left as logged, because the
   thresholds give no unit for them. One standard-normal direction ``z`` is drawn
   per sample and shared by its scales (common random numbers), so the scales of a
   sample differ only in size; each scale's noise is still ``N(0, (scale * thr)^2)``
   per dim. A perturbed value is clipped into the observation space where that is
   bounded (a logged value outside it is kept); ``perturbation`` measures the change
   actually applied, after clipping;
2. asks the top policy for its goal from the logged and from the perturbed state,
   and for its plan from both (:meth:`HierarchicalAgent.plan` with the checkpoint's
   ``plan.max_goals`` and ``plan.stop_when_stable``); the two plans are compared goal
   by goal over the shorter one's length;
3. records a :class:`~hacaudit.events.ProbeResult` (distances in threshold units:
   the largest ``|difference| / threshold`` over the goal dims).

The results go into a companion MCAP log (``RUN.probe.mcap`` by default) written by
the project's :class:`~hacaudit.recording.McapRecorder`: a ``RunStarted`` of kind
``"probe"`` holding the checkpoint's config, then the ``ProbeResult`` events (topic
``/probe``), ``step`` = the index of the sample in log order. ``hacaudit report``
reads them, so the report itself stays log-only.

Sampling: ``samples`` states uniformly without replacement among the log's
``EnvStep`` events (every one: agent, teacher and random steps, training or
evaluation), in a single pass with a reservoir (Li's Algorithm L), so memory is
``samples`` states whatever the length of the log. A log with fewer steps is probed
whole. Sampling and noise use two streams spawned from ``numpy.random.SeedSequence(seed)``:
the same checkpoint, log and seed give the same results.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hacaudit.audit.engine.figures.sensitivity import companion_path
from hacaudit.envs.goals import goal_distance
from hacaudit.errors import ConfigError, LogError, OutputExistsError
from hacaudit.events import EnvStep, ProbeResult, RunStarted

#: Default noise scales (perturbation std in threshold units).
DEFAULT_NOISE_SCALES = (0.25, 0.5, 1.0)


@dataclass(frozen=True)
class ProbeOutcome:
    """What :func:`probe` did."""

    path: Path  #: the probe log written
    env_steps: int  #: EnvStep events in the probed log (the population sampled)
    samples: int  #: states probed (``min(samples, env_steps)``)
    noise_scales: tuple[float, ...]
    results: tuple[ProbeResult, ...]  #: ``samples * len(noise_scales)``, in write order
    log_truncated: bool  #: the probed log was cut (only its complete chunks were sampled)


def parse_noise_scales(text: str) -> tuple[float, ...]:
    """``"0.25,0.5,1"`` -> ``(0.25, 0.5, 1.0)``; a ConfigError naming the bad part otherwise."""
    try:
        values = tuple(float(v) for v in text.replace(" ", "").split(",") if v)
    except ValueError:
        raise ConfigError(f"noise scales must be comma-separated numbers, not {text!r}") from None
    return _check_scales(values, "noise scales")


def _check_scales(values: Iterable[float], name: str = "noise_scales") -> tuple[float, ...]:
    out = tuple(float(v) for v in values)
    if not out:
        raise ConfigError(f"{name} needs at least one noise scale")
    if not all(math.isfinite(v) and v >= 0 for v in out):
        raise ConfigError(f"{name} must be finite and >= 0, got {', '.join(f'{v:g}' for v in out)}")
    if len(set(out)) != len(out):
        raise ConfigError(f"{name} has a repeated scale: {', '.join(f'{v:g}' for v in out)}")
    return out


def reservoir(items: Iterator, k: int, rng: np.random.Generator) -> list[tuple[int, object]]:
    """``k`` items drawn uniformly without replacement from ``items``, in one pass.

    Li's Algorithm L: after the first ``k`` items it draws only O(k log(n / k))
    random numbers, skipping ahead between replacements. Returns ``(index, item)``
    pairs in no particular order; all of them when there are at most ``k`` items.
    ``items`` may be an iterator of anything; only the chosen ones are kept.
    """
    if k <= 0:
        return []
    out: list[tuple[int, object]] = []
    it = enumerate(items)
    for i, x in it:
        out.append((i, x))
        if len(out) == k:
            break
    else:
        return out

    def u() -> float:  # uniform in (0, 1)
        v = rng.random()
        return v if v > 0.0 else 5e-324

    def skip(w: float) -> int:
        return math.floor(math.log(u()) / math.log1p(-w)) + 1

    w = min(math.exp(math.log(u()) / k), 1.0 - 2**-53)
    nxt = (k - 1) + skip(w)
    for i, x in it:
        if i == nxt:
            out[int(rng.integers(k))] = (i, x)
            w = min(w * math.exp(math.log(u()) / k), 1.0 - 2**-53)
            nxt += skip(w)
    return out


def load_agent(checkpoint: Path):
    """The checkpoint's config, agent and training progress, rebuilt without the env."""
    from hacaudit.persist.checkpoint import load_checkpoint
    from hacaudit.runs.setup import new_agent

    cfg, ckpt = load_checkpoint(checkpoint)
    shapes = ckpt["shapes"]
    agent = new_agent(cfg, shapes["obs_low"], shapes["obs_high"], shapes["act_low"], shapes["act_high"],
                       np.random.default_rng(0))
    agent.load_state_dict(ckpt["agent"])
    return cfg, agent


def check_pairing(run: RunStarted, cfg, n_obs: int, log_path: Path, checkpoint: Path) -> None:
    """A ``ConfigError`` unless the log and the checkpoint are of the same env and goal space."""
    if run.env_id != cfg.env.env_id:
        raise ConfigError(f"{log_path} is a log of {run.env_id}; checkpoint {checkpoint} is of "
                          f"{cfg.env.env_id}")
    if tuple(run.goal_dims) != tuple(cfg.env.goal_dims) or not np.allclose(
            run.thresholds, cfg.env.thresholds):
        raise ConfigError(f"{log_path} has goal dims {tuple(run.goal_dims)} / thresholds "
                          f"{tuple(float(t) for t in run.thresholds)}; checkpoint {checkpoint} has "
                          f"{tuple(cfg.env.goal_dims)} / {tuple(cfg.env.thresholds)}")
    if max(cfg.env.goal_dims) >= n_obs:
        raise ConfigError(f"checkpoint {checkpoint}: goal dims {cfg.env.goal_dims} do not fit its "
                          f"{n_obs}-dim observation")


def _distance(a: np.ndarray, b: np.ndarray, thr: np.ndarray) -> float:
    """Largest ``|a - b| / thr`` over every element (``a``, ``b``: (..., goal dims)); 0 if empty."""
    if a.size == 0:
        return 0.0
    return goal_distance(a, b, thr)


def sample_states(reader, samples: int, rng: np.random.Generator) -> tuple[list[tuple], int]:
    """``samples`` logged states drawn uniformly (reservoir), in log order, and the steps read.

    Each is ``(index in the log, step, episode, state)``; only what is needed of a chosen
    message is kept (the message itself may pin its chunk)."""
    counter = [0]

    def steps() -> Iterator:
        for _topic, m in reader.messages(EnvStep):
            counter[0] += 1
            yield m

    chosen = [(i, int(m.step), int(m.episode), np.array(m.state[:], dtype=np.float64))
              for i, m in reservoir(steps(), samples, rng)]
    chosen.sort(key=lambda c: c[0])
    return chosen, counter[0]


def perturb(agent, state: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """``state`` with ``delta`` added to its goal dims, kept inside the observation box
    (or as far out as the state itself already lies)."""
    dims, base = agent.dims, state[agent.dims]
    lo, hi = np.minimum(agent.obs_low[dims], base), np.maximum(agent.obs_high[dims], base)
    perturbed = state.copy()
    perturbed[dims] = np.clip(base + delta, lo, hi)
    return perturbed


def _probe_state(agent, cfg, state: np.ndarray, scales: tuple[float, ...], noise_rng: np.random.Generator,
                 index: int, source_step: int, episode: int) -> list[ProbeResult]:
    """The probes of one logged state: one noise direction, every noise scale along it."""
    dims = agent.dims
    thr = np.asarray(agent.goal.thresholds, dtype=np.float64)
    max_goals, stop = int(cfg.plan.max_goals), bool(cfg.plan.stop_when_stable)
    goal = agent.propose(state)
    plan = agent.plan(state, max_goals, stop)
    z = noise_rng.standard_normal(dims.size)
    base = state[dims]
    out = []
    for scale in scales:
        perturbed = perturb(agent, state, scale * thr * z)
        p_goal = agent.propose(perturbed)
        p_plan = agent.plan(perturbed, max_goals, stop)
        k = min(len(plan.goal_states), len(p_plan.goal_states))
        goal_change = _distance(p_goal.state, goal.state, thr)
        out.append(ProbeResult(
            step=index, source_step=source_step, episode=episode, noise_scale=float(scale),
            state=state, perturbed_state=perturbed,
            goal_state=np.asarray(goal.state, dtype=np.float64), goal_reward=float(goal.reward),
            perturbed_goal_state=np.asarray(p_goal.state, dtype=np.float64),
            perturbed_goal_reward=float(p_goal.reward),
            goal_change=goal_change, plan_goals=int(k),
            plan_change=_distance(p_plan.goal_states[:k], plan.goal_states[:k], thr),
            beyond_threshold=bool(goal_change >= 1.0),
            perturbation=_distance(perturbed[dims], base, thr),
            plan_goals_original=len(plan.goal_states), plan_goals_perturbed=len(p_plan.goal_states),
            plan_reward_change=float(np.max(np.abs(p_plan.goal_rewards[:k] - plan.goal_rewards[:k])))
            if k else 0.0,
        ))
    return out


def probe(
    checkpoint: str | os.PathLike[str] | None,
    log_path: str | os.PathLike[str],
    out_path: str | os.PathLike[str] | None = None,
    *,
    samples: int = 200,
    noise_scales: Sequence[float] = DEFAULT_NOISE_SCALES,
    seed: int = 0,
    overwrite: bool = False,
    picker: str | None = None,
) -> ProbeOutcome:
    """Probe the goal picker of ``checkpoint`` at states of ``log_path``; write ``out_path``.

    With ``picker`` (``module:factory``, :mod:`hacaudit.runs.picker`), the goal picker of any
    agent is probed instead, in the goal space of the log (``checkpoint`` is not read).

    ``out_path`` defaults to :func:`companion_path` of ``log_path``. See the module
    docstring for the method. No env is made and no env step is taken.

    Raises :class:`~hacaudit.errors.CheckpointError` (unreadable checkpoint),
    :class:`~hacaudit.errors.LogError` (unreadable log, or one without env steps),
    :class:`~hacaudit.errors.ConfigError` (bad arguments, or a log and a checkpoint of
    different envs or goal spaces) and :class:`~hacaudit.errors.OutputExistsError`
    (``out_path`` exists and ``overwrite`` is false). Nothing is written before every
    state has been probed, so a failure leaves no partial probe log.
    """
    from hacaudit.episode_record import run_started
    from hacaudit.recording import LogReader, McapRecorder
    from hacaudit.runs.setup import goal_space, package_versions

    checkpoint, log_path = (Path(checkpoint) if checkpoint is not None else None), Path(log_path)
    out = Path(out_path) if out_path is not None else companion_path(log_path)
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples <= 0:
        raise ConfigError(f"samples must be a positive integer, got {samples!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"seed must be an integer >= 0, got {seed!r}")
    scales = _check_scales(noise_scales)
    if out.resolve() == log_path.resolve():
        raise ConfigError(f"the probe log must not be the probed log itself ({out})")

    reader = LogReader(log_path)
    if picker is not None:
        from hacaudit.runs.picker import picker_for_log

        agent, cfg = picker_for_log(picker, log_path)
        n_obs = int(agent.obs_low.size)
    else:
        cfg, agent = load_agent(checkpoint)
        n_obs = int(agent.obs_low.size)
        check_pairing(reader.metadata, cfg, n_obs, log_path, checkpoint)
    if out.exists() and not overwrite:  # checked again, atomically, by the recorder
        raise OutputExistsError(f"{out} exists")

    sample_rng, noise_rng = (np.random.default_rng(s) for s in np.random.SeedSequence(int(seed)).spawn(2))
    chosen, n_steps = sample_states(reader, int(samples), sample_rng)
    if not chosen:
        raise LogError(f"{log_path} has no env steps to probe")
    for _, step, _, state in chosen:
        if state.size != n_obs:
            raise ConfigError(f"{log_path}: the state at step {step} has {state.size} values; "
                              f"{f'picker {picker}' if picker else f'checkpoint {checkpoint}'} expects {n_obs}")
    results: list[ProbeResult] = []
    for index, (_, source_step, episode, state) in enumerate(chosen):
        results += _probe_state(agent, cfg, state, scales, noise_rng, index, source_step, episode)

    # the probed log's goal space (its states were checked against it), else the config's
    space = getattr(reader.metadata, "goal_space", None) or goal_space(cfg)
    run = run_started(space, "probe", int(seed), None, config_json=cfg.to_json(), versions=package_versions())
    with McapRecorder(out, overwrite=overwrite) as rec:
        rec.emit(run)
        for r in results:
            rec.emit(r)
    return ProbeOutcome(out, n_steps, len(chosen), scales, tuple(results), bool(reader.truncated))


__all__ = [
    "DEFAULT_NOISE_SCALES",
    "check_pairing",
    "ProbeOutcome",
    "companion_path",
    "load_agent",
    "parse_noise_scales",
    "perturb",
    "probe",
    "reservoir",
    "sample_states",
]
