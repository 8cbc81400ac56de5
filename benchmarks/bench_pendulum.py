"""Pendulum-v1 with the heuristic swing-up teacher: the agent after a fixed budget vs the teacher.

Pendulum has neither an end goal nor a terminal state: every episode is 200
steps of swinging up and balancing. This trains HAC-General with Pendulum's
built-in config (its spec and defaults, hacaudit/envs/pendulum.py, as ``hacaudit train
--env Pendulum-v1`` does) and the heuristic teacher for a fixed env-step budget
(teacher steps count; never stopped early: stop_when_solved is off, and there is
no wall-clock cap unless --max-wall gives one, so a loaded machine takes longer
but measures the same thing), then evaluates the agent deterministically,
without the teacher, on episodes with env seeds seed_offset + i, and runs the
teacher alone on the very same seeds.

    python benchmarks/bench_pendulum.py                     # 60,000 steps, 100 eval episodes
    python benchmarks/bench_pendulum.py --seed 3 --episodes 30
    python benchmarks/bench_pendulum.py --steps 50000 --record runs/pendulum
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

from hacaudit import runs
from hacaudit.config import TrainConfig, config_for_env, with_settings
from hacaudit.envs.pendulum import PENDULUM
from hacaudit.events import GoalOutcome, GoalProposed, RunStarted
from hacaudit.teachers import make_teacher


class FinalEvalGoals:
    """Collects the goals of the final evaluation (the events after its RunStarted)."""

    def __init__(self) -> None:
        self.on, self.proposed, self.outcomes = False, {}, []

    def emit(self, e) -> None:
        if isinstance(e, RunStarted):
            self.on = e.kind == "eval"
        elif self.on and isinstance(e, GoalProposed):
            self.proposed[(e.episode, e.goal_index)] = e
        elif self.on and isinstance(e, GoalOutcome):
            self.outcomes.append(e)

    def close(self) -> None:
        pass

    def summary(self, thresholds: np.ndarray) -> str:
        """Goals already within the thresholds when proposed (trivial: "stay here"), the reach of
        the others, and the env steps per goal."""
        if not self.outcomes:
            return "no goals"
        pairs = [(self.proposed[(o.episode, o.goal_index)], o) for o in self.outcomes]
        trivial = np.array([bool(np.all(np.abs(p.state - p.goal_state) < thresholds)) for p, _ in pairs])
        reached = np.array([o.reached for _, o in pairs])
        steps = np.array([o.steps_used for _, o in pairs])
        other = f"{reached[~trivial].mean():.1%}" if (~trivial).any() else "-"
        return (f"{len(pairs)} goals, {trivial.mean():.1%} within the thresholds when proposed; "
                f"the other {int((~trivial).sum())} reached {other}; steps per goal: median "
                f"{np.median(steps):.0f}, mean {steps.mean():.2f}")


def teacher_returns(cfg: TrainConfig, episodes: int) -> np.ndarray:
    env = gym.make(cfg.env.env_id, **cfg.env.env_kwargs)
    teacher = make_teacher("heuristic", cfg.env.env_id, env)
    out = []
    for i in range(episodes):
        obs, _ = env.reset(seed=cfg.eval.seed_offset + i)
        total, done = 0.0, False
        while not done:
            obs, r, term, trunc, _ = env.step(np.asarray(teacher(obs), dtype=np.float32))
            total += float(r)
            done = term or trunc
        out.append(total)
    return np.array(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=60_000, help="training budget in env steps")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--episodes", type=int, default=100, help="evaluation episodes (agent and teacher)")
    ap.add_argument("--max-wall", type=float, default=math.inf,
                    help="training wall-time cap in seconds (default: none; a cap makes the result "
                         "depend on the machine's load)")
    ap.add_argument("--record", type=Path, default=None, help="keep train.mcap/eval.mcap in this folder")
    ap.add_argument("--set", action="append", default=[], help="config setting, e.g. hac.H=25")
    args = ap.parse_args()

    cfg = dataclasses.replace(config_for_env(PENDULUM), teacher="heuristic", seed=args.seed,
                              max_env_steps=args.steps, max_wall_s=args.max_wall)
    cfg = dataclasses.replace(cfg, eval=dataclasses.replace(cfg.eval, episodes=args.episodes,
                                                            stop_when_solved=False))
    cfg = with_settings(cfg, args.set)
    print(f"Pendulum-v1, heuristic teacher, seed {args.seed}, {args.steps:,} env steps, "
          f"H={cfg.hac.H}, C={cfg.hac.teacher_prob}; {os.cpu_count()} cores, "
          f"load before {os.getloadavg()[0]:.2f}")
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        out = args.record or Path(tmp)
        goals = FinalEvalGoals()
        outcome = runs.train(cfg, out, record=args.record is not None, overwrite=True, final_eval=True,
                            watchers=(goals,))
    wall = time.perf_counter() - t0
    p, ev = outcome.progress, outcome.final_eval
    teacher = teacher_returns(cfg, args.episodes)
    print(f"trained {p.env_steps:,} env steps, {p.episodes} episodes in {outcome.wall_s:.1f} s "
          f"(stopped: {p.stop_reason}), the final evaluation included; {wall:.1f} s in all")
    print(f"agent   (deterministic, no teacher), {ev.episodes} episodes: mean return "
          f"{ev.mean_return:8.1f} ± {ev.std_return:.1f}, goal reach {ev.mean_reach_rate:.1%}")
    print(f"agent's goals: {goals.summary(np.asarray(outcome.config.env.thresholds))}")
    print(f"solved: {ev.mean_return >= cfg.env.solved_return and ev.mean_reach_rate >= cfg.eval.min_reach_rate} "
          f"(mean return >= {cfg.env.solved_return:g} and goal reach >= {cfg.eval.min_reach_rate:.0%})")
    print(f"teacher (heuristic swing-up),        {len(teacher)} episodes: mean return "
          f"{teacher.mean():8.1f} ± {teacher.std():.1f}")
    print(f"eval seeds {cfg.eval.seed_offset:,} .. {cfg.eval.seed_offset + args.episodes - 1:,}; "
          f"load after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
