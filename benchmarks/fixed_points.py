"""Which of a log's fixed-point plan ends can the agent hold: at rest, or in mid-flight?

The planner ends a plan at a fixed point (``PlanEnd.FIXED_POINT``, Appendix E) when its
last goal lies within the thresholds of the state it was asked from and either the env
spec calls that goal at rest (its ``rest_dims``, the velocities, within their thresholds
of 0) or the next query, from the goal, repeats it. The second kind can be a fixed point
of the goal-picker that the world cannot hold: a lander "here, as I am" at a speed. This
script sorts a log's fixed-point plans by those two tests, re-asking the checkpoint's top
level from each plan's last goal.

    python benchmarks/fixed_points.py RUN/checkpoint.pt RUN/held_out.mcap

Exit code 2, with one line on stderr, for a missing or unreadable file or a checkpoint of
another env than the log.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np
import torch

from hacaudit.errors import HacauditError
from hacaudit.events import Plan, PlanEnd
from hacaudit.recording import LogReader
from hacaudit.runs.probe import check_pairing, load_agent


def sort_fixed_points(agent, states: np.ndarray, last_goals: np.ndarray) -> dict[str, int]:
    """Counts of fixed-point ends by (at rest by the spec, the next query repeats the goal)."""
    at_rest = agent.goal.at_rest(last_goals)
    a = np.stack([agent.top.act(row) for row in agent.top_input(_put(states, agent.dims, last_goals))])
    again = agent.goal_centre + a[:, :-1] * agent.goal_half
    repeats = np.all(np.abs(again - last_goals) < agent.goal.thresholds, axis=1)
    out = {}
    for rest in (True, False):
        for rep in (True, False):
            out[f"at rest {'yes' if rest else 'no'}, next query repeats {'yes' if rep else 'no'}"] = int(
                np.sum((at_rest == rest) & (repeats == rep)))
    return out


def _put(states: np.ndarray, dims: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """``states`` with their goal dims replaced by ``goals`` (the state a plan assumes)."""
    s = states.copy()
    s[:, dims] = goals
    return s


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("checkpoint", type=Path)
    ap.add_argument("log", type=Path)
    args = ap.parse_args()
    torch.set_num_threads(1)
    try:
        cfg, agent = load_agent(args.checkpoint)
        reader = LogReader(args.log)
        check_pairing(reader.metadata, cfg, int(agent.obs_low.size), args.log, args.checkpoint)
        states, goals, plans = [], [], 0
        for ev in reader.events(Plan):
            plans += 1
            if ev.end == PlanEnd.FIXED_POINT:
                states.append(np.asarray(ev.state, dtype=np.float64))
                goals.append(np.asarray(ev.goal_states, dtype=np.float64)[-1])
    except (HacauditError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"{args.log}: {plans:,} plans, {len(states):,} ended at a fixed point; load {os.getloadavg()[0]:.2f}")
    if not states:
        return 0
    counts = sort_fixed_points(agent, np.stack(states), np.stack(goals))
    for name, n in counts.items():
        print(f"  {name:<40} {n:8,}  {n / len(states):6.1%}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
