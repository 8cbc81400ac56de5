"""How often the real future H steps ahead lies within the reach thresholds of the present.

``hacaudit report`` calls a goal trivial when it is within the thresholds of the state it
was proposed from (it asks for no move). A goal that forecasts where the agent will be
when its window ends is trivial whenever that future state is within the thresholds of the
present one. This script measures that share on the agent's own episodes (an evaluation
log) and on episodes of the env's heuristic teacher: for each step t, whether the state at
t + lag (or at the episode's end, if it comes first) lies within the thresholds of the
state at t in every goal dim, for lags of H/2, H and 2H. ``fitting`` counts only the steps
whose window ends inside the episode.

    python benchmarks/trivial_floor.py sample_logs/lunarlander/eval.mcap --teacher-episodes 30

So it bounds the share of goals that can ask for a move and still come true: at most one
minus the share printed for lag H, for an agent that flies as that one does. Exit code 2,
with one line on stderr, for a missing or unreadable log or an env without a teacher.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from hacaudit.config import TrainConfig
from hacaudit.envs.registry import builtin
from hacaudit.errors import HacauditError
from hacaudit.events import EnvStep, RunStarted
from hacaudit.recording import LogReader
from hacaudit.runs.setup import make_env


def still_shares(episodes: list[np.ndarray], dims: np.ndarray, thr: np.ndarray, lag: int) -> tuple[float, float, int]:
    """(capped share, fitting share, fitting windows) of steps whose state ``lag`` steps on
    lies within ``thr`` of it in every goal dim."""
    capped, fitting = [], []
    for states in episodes:
        g = states[:, dims]
        for t in range(len(g)):
            u = min(t + lag, len(g) - 1)
            within = bool(np.max(np.abs(g[u] - g[t]) / thr) < 1)
            capped.append(within)
            if t + lag < len(g):
                fitting.append(within)
    return float(np.mean(capped)), float(np.mean(fitting)) if fitting else float("nan"), len(fitting)


def logged_episodes(log: Path) -> list[np.ndarray]:
    by_episode: dict[int, list[np.ndarray]] = defaultdict(list)
    for _topic, m in LogReader(log).messages(EnvStep):
        by_episode[int(m.episode)].append(np.array(m.state[:], dtype=np.float64))
    return [np.array(v) for _, v in sorted(by_episode.items())]


def teacher_episodes(cfg: TrainConfig, n: int, seed: int) -> list[np.ndarray]:
    env = make_env(cfg)
    teacher = builtin(cfg.env.env_id).teacher(env)
    out = []
    for i in range(n):
        obs, _ = env.reset(seed=seed + i)
        states, done = [np.asarray(obs, dtype=np.float64)], False
        while not done:
            obs, _r, terminated, truncated, _ = env.step(np.asarray(teacher(obs), dtype=np.float64))
            states.append(np.asarray(obs, dtype=np.float64))
            done = terminated or truncated
        out.append(np.array(states))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("log", type=Path, help="an evaluation log (eval.mcap) of a built-in env")
    ap.add_argument("--teacher-episodes", type=int, default=30)
    ap.add_argument("--seed", type=int, default=5_000_000, help="env seed of the teacher's first episode")
    args = ap.parse_args()

    try:
        run = next(iter(LogReader(args.log).events(RunStarted)))
        cfg = TrainConfig.from_json(run.config_json)
        if builtin(cfg.env.env_id) is None or builtin(cfg.env.env_id).teacher is None:
            raise HacauditError(f"{cfg.env.env_id} has no built-in heuristic teacher")
        dims, thr, H = np.array(run.goal_dims), np.asarray(run.thresholds, dtype=np.float64), int(cfg.hac.H)
        sources = {"agent (the log)": logged_episodes(args.log),
                   f"heuristic teacher ({args.teacher_episodes} episodes)": teacher_episodes(
                       cfg, args.teacher_episodes, args.seed)}
    except HacauditError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"{args.log}: {cfg.env.env_id}, H = {H}; load {os.getloadavg()[0]:.2f}")
    print("share of steps whose state `lag` steps on lies within the reach thresholds of it")
    for name, episodes in sources.items():
        lengths = [len(e) for e in episodes]
        print(f"  {name}: {len(episodes)} episodes, median length {int(np.median(lengths))}")
        for lag in (max(1, H // 2), H, 2 * H):
            capped, fitting, n = still_shares(episodes, dims, thr, lag)
            print(f"    lag {lag:3d}: {capped:6.1%} (window cut at the episode's end), "
                  f"{fitting:6.1%} of the {n:,} windows inside the episode")
    return 0


if __name__ == "__main__":
    sys.exit(main())
