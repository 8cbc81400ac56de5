"""How far the real future moves when a MountainCar state moves by a quarter threshold.

``hacaudit probe`` asks whether the goal-picker's first goal moves by at least one reach
threshold when the state is perturbed by Gaussian noise of 0.25 thresholds per goal dim.
A goal that forecasts the state H steps ahead must move as much as that future does. This
script measures the future itself: from each sampled state and from its perturbation
(the probe's scheme), it runs the same deterministic behaviour for H env steps in the real
env, and counts how often the two end states lie at least one threshold apart.

    python benchmarks/sensitivity_floor.py sample_logs/mountaincar/checkpoint.pt \\
        sample_logs/mountaincar/eval.mcap --samples 200

Behaviours: the agent itself (top and bottom level, as in an evaluation) and the env's
heuristic teacher. Only MountainCarContinuous-v0, whose state can be set exactly.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np

from hacaudit.envs.goals import goal_reached
from hacaudit.envs.registry import builtin
from hacaudit.recording import LogReader
from hacaudit.runs.probe import load_agent, perturb, sample_states


def future(env, state: np.ndarray, steps: int, act) -> np.ndarray:
    """The state after ``steps`` env steps of ``act`` from ``state`` (or where the episode ended)."""
    env.reset(seed=0)
    env.unwrapped.state = np.array(state, dtype=np.float64)
    s, r = np.array(state, dtype=np.float64), 0.0
    step = act(None)
    for _ in range(steps):
        s, r, terminated, _t, _ = env.step(step(s, r))
        s = np.asarray(s, dtype=np.float64)
        if terminated:
            break
    return s


def agent_behaviour(agent, H: int):
    """A fresh evaluation-time behaviour of the two-level agent: goal, then H steps to reach it."""
    def start(_):
        st = {"goal": None, "t": 0, "got": 0.0}

        def step(s, r):
            st["got"] += r
            if st["goal"] is None or st["t"] >= H or goal_reached(
                    s[agent.dims], st["goal"].state, agent.goal.thresholds, st["got"], st["goal"].reward):
                st.update(goal=agent.propose(s), t=0, got=0.0)
            st["t"] += 1
            return agent.env_action(agent.act(s, st["goal"], st["goal"].reward - st["got"]))
        return step
    return start


def teacher_behaviour(teacher):
    return lambda _: (lambda s, r: np.asarray(teacher(s), dtype=np.float64))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint", type=Path)
    ap.add_argument("log", type=Path)
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--noise", type=float, default=0.25)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    cfg, agent = load_agent(args.checkpoint)
    if cfg.env.env_id != "MountainCarContinuous-v0":
        raise SystemExit("error: this benchmark sets MountainCar's state; give a MountainCar checkpoint")
    H = int(cfg.hac.H)
    sample_rng, noise_rng = (np.random.default_rng(s) for s in np.random.SeedSequence(args.seed).spawn(2))
    chosen, _ = sample_states(LogReader(args.log), args.samples, sample_rng)
    thr, dims = agent.goal.thresholds, agent.dims
    env = gym.make(cfg.env.env_id)
    behaviours = {"agent": agent_behaviour(agent, H), "teacher": teacher_behaviour(builtin(cfg.env.env_id).teacher(env))}
    moved = {name: [] for name in behaviours}
    goal_moved = []
    for _i, _step, _ep, state in chosen:
        perturbed = perturb(agent, state, args.noise * thr * noise_rng.standard_normal(dims.size))
        for name, make in behaviours.items():
            a, b = future(env, state, H, make), future(env, perturbed, H, make)
            moved[name].append(np.max(np.abs(a[dims] - b[dims]) / thr))
        goal_moved.append(np.max(np.abs(agent.propose(perturbed).state - agent.propose(state).state) / thr))
    n = len(chosen)
    print(f"{args.log}: {n} states, noise {args.noise} thresholds, H = {H}")
    g = np.array(goal_moved)
    print(f"  the first goal moved >= 1 threshold: {np.mean(g >= 1) * 100:.1f}% (median {np.median(g):.2f} thresholds)")
    for name, vals in moved.items():
        v = np.array(vals)
        print(f"  {name}'s state {H} steps later moved >= 1 threshold: {np.mean(v >= 1) * 100:.1f}% "
              f"(median {np.median(v):.2f} thresholds)")


if __name__ == "__main__":
    main()
