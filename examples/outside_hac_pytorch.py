"""Record a public HAC implementation that hacaudit did not write, and audit it like any log.

The agent is nikhilbarhate99/Hierarchical-Actor-Critic-HAC-PyTorch (MIT licence): a two-level
HAC with an end goal, whose repository ships MountainCar weights. Its code stays in its own
clone; this script imports its ``DDPG.Actor`` from there, loads the shipped weights (as a
state dict: ``torch.load(weights_only=True)``) and records 2 callables with
:func:`hacaudit.recording.api.record_evaluation`:

* ``propose(state)``: the top level's goal, its actor asked with the repository's end goal
  (position 0.48, velocity 0.04), as its ``test.py`` does;
* ``act(state, goal)``: the bottom level's action towards the goal's state.

Its goal space is its own: goal dims position and velocity, thresholds 0.01 and 0.02, H = 20,
state-only goals. (Its reach test is ``|s - g| <= threshold``; hacaudit's is ``<``, so a goal
met exactly at a threshold counts as missed here.)

    git clone https://github.com/nikhilbarhate99/Hierarchical-Actor-Critic-HAC-PyTorch ../HAC-PyTorch
    python examples/outside_hac_pytorch.py ../HAC-PyTorch --episodes 100 --out hac_pytorch.mcap
    hacaudit report hac_pytorch.mcap
    HAC_PYTORCH_DIR=../HAC-PyTorch hacaudit probe hac_pytorch.mcap --picker outside_hac_pytorch:make_picker
    python examples/outside_hac_pytorch.py ../HAC-PyTorch --thresholds 0.05,0.05 --out hac_pytorch_05.mcap
    hacaudit compare sample_logs/mountaincar/eval.mcap hac_pytorch_05.mcap

(run the last line from examples/, or with examples/ on PYTHONPATH). Needs torch and gymnasium.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

END_GOAL = np.array([0.48, 0.04])  # the repository's test.py: the flag, moving right
WEIGHTS = "preTrained/MountainCarContinuous-h-v1/2level/HAC_MountainCarContinuous-h-v1_level_{}_actor.pth"


def load_levels(repo: str | os.PathLike[str]):
    """The two actors of the repository's pre-trained 2-level MountainCar agent, built with the
    bounds and offsets of its test.py."""
    import torch

    repo = Path(repo).resolve()
    if not (repo / "DDPG.py").exists():
        raise SystemExit(f"error: {repo} is not a clone of Hierarchical-Actor-Critic-HAC-PyTorch (no DDPG.py)")
    sys.path.insert(0, str(repo))
    from DDPG import Actor  # the repository's own network class

    bottom = Actor(2, 1, 1.0, torch.zeros(1, 1))
    top = Actor(2, 2, torch.tensor([[0.9, 0.07]]), torch.tensor([[-0.3, 0.0]]))
    for level, actor in enumerate((bottom, top)):
        actor.load_state_dict(torch.load(repo / WEIGHTS.format(level), map_location="cpu", weights_only=True))
        actor.eval()

    def ask(actor, state, goal) -> np.ndarray:
        with torch.no_grad():
            s = torch.as_tensor(np.asarray(state, dtype=np.float32).reshape(1, -1))
            g = torch.as_tensor(np.asarray(goal, dtype=np.float32).reshape(1, -1))
            return actor(s, g).numpy().ravel().astype(np.float64)

    def propose(state):
        return ask(top, state, END_GOAL)

    def act(state, goal):
        return ask(bottom, state, goal.state)

    return propose, act


def make_picker():
    """``hacaudit probe LOG --picker outside_hac_pytorch:make_picker``: the top level's goal
    picker, from the clone named by ``HAC_PYTORCH_DIR``."""
    repo = os.environ.get("HAC_PYTORCH_DIR")
    if not repo:
        raise RuntimeError("set HAC_PYTORCH_DIR to the clone of Hierarchical-Actor-Critic-HAC-PyTorch")
    return load_levels(repo)[0]


def main() -> None:
    import gymnasium as gym

    from hacaudit.recording.api import goal_space, record_evaluation

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("repo", help="the clone of Hierarchical-Actor-Critic-HAC-PyTorch")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1_000_000, help="episode i uses env seed SEED + i")
    ap.add_argument("--out", default="hac_pytorch.mcap")
    ap.add_argument("--overwrite", action="store_true")
    ap.add_argument("--thresholds", default="0.01,0.02",
                    help="the reach thresholds of position and velocity: the agent's own (default), or "
                         "hacaudit's MountainCar ones (0.05,0.05) to compare with its agent in one goal space")
    args = ap.parse_args()
    thresholds = tuple(float(t) for t in args.thresholds.split(","))
    propose, act = load_levels(args.repo)
    env = gym.make("MountainCarContinuous-v0")
    space = goal_space(env, goal_dims=(0, 1), thresholds=thresholds, H=20, names=("position", "velocity"),
                       terminal_low=(0.45, -0.07), terminal_high=(0.6, 0.07))
    result = record_evaluation(env, propose, act, args.episodes, space, args.out, seed=args.seed,
                               overwrite=args.overwrite,
                               config={"agent": "nikhilbarhate99/Hierarchical-Actor-Critic-HAC-PyTorch",
                                       "weights": WEIGHTS.format("{0,1}"), "end_goal": END_GOAL.tolist()})
    print(f"{result.episodes} episodes: mean return {result.mean_return:.1f}, goals reached "
          f"{result.mean_reach_rate:.1%} (mean per episode); log: {args.out}")


if __name__ == "__main__":
    main()
