"""LunarLander-v3 (continuous): its goal space, training defaults, teacher and picture."""

from __future__ import annotations

import numpy as np

from hacaudit.envs import ids
from hacaudit.envs.builtin import BuiltinEnv
from hacaudit.envs.scene import Body, Lines, Plane, Scene
from hacaudit.envs.spec import EnvSpec

# The paper's thresholds, but a goal box around the states a flight visits (x beyond +-1
# ends the episode; the heuristic teacher's states lie well inside, and 99% of a learning
# agent's). The paper's box, [-2,-5,-3,-3,-5,-5,0,0]..[2,5,3,3,5,5,1,1], is 3-6x wider in y
# and the velocities: a goal's y then has to be given to 1/50 of its range, which the top
# level does not learn (measured: y and vy were the dims its goals missed most).
LUNAR_LANDER = EnvSpec(
    env_id=ids.LUNAR_LANDER,
    env_kwargs={"continuous": True},
    goal_dims=(0, 1, 2, 3, 4, 5, 6, 7),
    goal_low=(-1.0, -0.2, -2.0, -2.0, -1.5, -2.0, 0.0, 0.0),
    goal_high=(1.0, 1.6, 2.0, 1.0, 1.5, 2.0, 1.0, 1.0),
    thresholds=(0.2, 0.1, 0.2, 0.1, 0.3, 0.5, 1.0, 1.0),
    # Desired rewards, measured for goals of H = 10 steps: the teacher's windows collect
    # -19..+36 (5-95%: -14..+36), a crash about -100 and a landing +100, so goals ask for
    # -200..+100. The paper's [-1000, 200] (for H = 40) left the top level asking for up to
    # +200 in 10 steps, and 27% of its goals missed on the reward alone. Kept for the
    # defaults' H = 40, with which all 5 seeds solved (docs/ablation.md).
    reward_low=-200.0,
    reward_high=100.0,
    reward_scale=0.01,
    solved_return=200.0,
    end_goal=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0),
    # landed: both legs down, low, slow and level (the env ends an episode once the lander
    # comes to rest)
    terminal_low=(-1.0, -0.2, -0.1, -0.1, -0.2, -0.5, 0.5, 0.5),
    terminal_high=(1.0, 0.2, 0.1, 0.1, 0.2, 0.5, 1.0, 1.0),
    rest_dims=(2, 3, 5),  # the velocities and the angular velocity
)

# benchmarks/bench_train.py --env LunarLander-v3: the paper's teacher probability and
# subgoal penalty (FACTS.md), and what learning needed on top of them:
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
# - H = 40, the paper's: with the settings here every seed solved within 90,696 env steps
#   (40,545-90,696, 3 to 7.5 minutes), and on held-out episodes 71-75% of its goals asked
#   for a move (IQM 72.7%), goal 2 of a plan came true 86-95% of the time, goal 3 80-91%,
#   and plans held for 48 steps (median). At H = 20 (the defaults before) about half of the
#   goals asked for a move (IQM 49.3% held out), near the most that goals forecasting the
#   state 20 steps on can (the lander was within the thresholds of where it had been 20
#   steps earlier 37-46% of the time), goal 2 came true 79-91% of the time and plans held
#   for 16-22 steps; at H = 10 most goals held when proposed.
#   That at 40 the cloned agent reached no goal was measured with earlier defaults
#   (docs/ablation.md, section *The paper's H on these defaults*).
# - min_reach_rate 0.85: above the paper's agent, which reached 74% of its goals (mean; its
#   shipped checkpoint on LunarLander-v3: 61%).
# - min_nontrivial_reach_rate 0.85: at H = 10 and 20 many goals held when proposed, so a reach rate of
#   85% was met by agents that missed up to 2 in 5 of the goals that ask for a move, and
#   training stopped there. With the bar such seeds train on: at H = 20, 4 of 5 seeds
#   without it stopped near 10,000 env steps with goal 2 of a plan coming true 28-37% of
#   the time; with it, they trained on to 11,062-115,376 steps and 59-95%.
# - min_reliability_k2 0.7, min_reliability_k3 0.5: solved also needs goal 2 of the plans
#   to come true 70% of the time and goal 3 50%. With the two bars above alone, seed 1
#   stopped at 11,062 env steps with plans whose goal 2 came true 59% of the time (goal 3
#   35%); with these it trained on to 18,005 steps, and on held-out episodes its goal 2
#   came true 81% of the time, goal 3 74%. The other four seeds cleared them when they
#   first solved and are the same runs (docs/ablation.md).
# - top smooth_weight 100: the goal-picker's loss gains the change of its goal when its
#   input moves by 0.25 thresholds. With it no probe at that noise moved a first goal by
#   a threshold (0.0% on each of 5 seeds, held-out plans: goal 2 79.5-91.1%, goal 3
#   72.4-87.3%, 49% of goals asking for a move); without it 21-46% of probes did. It
#   costs training time (30,335-102,932 env steps to solve instead of 12,935-115,376,
#   median 91,706 instead of 25,112) and about 6 points of return (IQM 272.7 against
#   279.1). MountainCar's defaults set it too; Pendulum's do not (docs/custom_env.md).
# - min_nontrivial_share 0.7: solved also needs 70% of the goals not satisfied at proposal.
#   At H = 20 a bar of 0.4 kept a seed from stopping with 31% of them. At H = 40 with
#   the bar at 0.4, two of five seeds stopped on evaluations where 69.4% and 69.9% did
#   (held out 70.6-77.1%); at 0.7 every stopping evaluation clears 70% (held out
#   71.3-74.7%), for 2,839-27,904 more env steps on four seeds (docs/ablation.md).
DEFAULTS = {
    "max_env_steps": 1_000_000,
    "hac": {
        "H": 40,
        "teacher_prob": 0.5,
        "subgoal_penalty": -10.0,
        "top_updates_per_goal": 2.0,
        "bottom_terminal_reward": -10.0,
        "state_half_width": [1.0, 1.0, 2.0, 2.0, 1.0, 2.0, 0.5, 0.5],
        "goal_offset_thresholds": 10.0,
        "top": {"bc_weight": 5.0, "hidden": [256, 256], "smooth_weight": 100.0},
        "bottom": {"bc_weight": 1.0, "hidden": [256, 256]},
    },
    "eval": {"min_reach_rate": 0.85, "min_nontrivial_reach_rate": 0.85, "min_nontrivial_share": 0.7,
             "min_reliability_k2": 0.7, "min_reliability_k3": 0.5},
}

# The paper's setting (Appendix B and its code): H = 40, no cloning of the teacher at
# either level (which makes the run the algorithm hac-general-teacher) and no smoothness
# term. H, the teacher probability (0.5) and the thresholds are the defaults' already. Measured (docs/ablation.md):
# seed 0 had not learnt at 1,000,000 env steps (-395.4, 3.8% of its goals reached), of
# which its agent took 505,452; the paper's code needed 844,000 agent steps.
# reliable-plans is the defaults' own here (the plan bars above), so that --preset
# reliable-plans names the same thing on MountainCar, where it is not the default.
_PAPER = {"hac": {"H": 40, "top": {"bc_weight": 0.0, "smooth_weight": 0.0}, "bottom": {"bc_weight": 0.0}}}
# paper-code: the paper's setting with its code's learner and boxes too (FACTS.md): SAC at
# both levels (entropy 0.01, Adam 3e-4, polyak 0.995, batch 128, 40 gradient steps per level
# after each episode), its goal and desired-reward boxes, one hindsight goal per window, a
# crash costing the bottom level one missed step, no pre-activation penalty, and the state
# as the networks' input (less the observation box's centre). Measured (docs/ablation.md):
# seeds 0 to 4 had not learnt to land at 1,000,000 env steps either (held out -562.3 to
# -25.9), but reached 41% to 99% of their goals, against 3.8% with TD3 and these rates;
# with TD3 in this preset, almost none in 150,000 steps. The teacher took 58-65% of those steps,
# and the paper's code counts only the agent's.
_PAPER_LEARNER = {"algo": "sac", "sac_alpha": 0.01, "lr_actor": 3e-4, "lr_critic": 3e-4, "tau": 0.005,
                  "batch_size": 128, "preact_penalty": 0.0}
_PAPER_CODE = {
    "env": {"goal_low": [-2.0, -5.0, -3.0, -3.0, -5.0, -5.0, 0.0, 0.0],
            "goal_high": [2.0, 5.0, 3.0, 3.0, 5.0, 5.0, 1.0, 1.0], "reward_low": -1000.0, "reward_high": 200.0},
    "hac": {"H": 40, "updates_per_episode": 40, "bottom_updates_per_step": 0.0, "top_updates_per_goal": 0.0,
            "hindsight_goals": 1, "final_hindsight_goal": False, "bottom_terminal_reward": -1.0,
            "state_half_width": [1.0] * 8,
            "top": {**_PAPER_LEARNER, "bc_weight": 0.0, "smooth_weight": 0.0},
            "bottom": {**_PAPER_LEARNER, "bc_weight": 0.0}},
}
PRESETS = {"paper": _PAPER, "paper-code": _PAPER_CODE, "reliable-plans": {}}


class LunarLanderHeuristic:
    """gymnasium's own LunarLander heuristic, in its continuous-action form."""

    def __init__(self, env):
        from gymnasium.envs.box2d.lunar_lander import heuristic

        self._heuristic = heuristic
        self._env = env.unwrapped

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.asarray(self._heuristic(self._env, obs), dtype=np.float64)


# --------------------------------------------------------------------------- picture
# gymnasium's LunarLander, in its pixel units: SCALE px per world unit, a viewport of
# 600 x 400 px. Observation x = (pos.x - W/2) / (W/2); y = (pos.y - pad_y - 18/SCALE) / (H/2).
_SCALE = 30.0
HALF_W = 600.0 / _SCALE / 2  # world units per observation unit along x (10)
HALF_H = 400.0 / _SCALE / 2  # ... along y (6.667)
#: Observation y of the pad surface (and of the flat ground drawn: the log holds no terrain).
GROUND_Y = -(18.0 / _SCALE) / HALF_H
#: Observation x of the pad's ends.
PAD_X = (-0.2, 0.2)
# The lander's hull (px, body frame, y up), then its two legs as segments.
_HULL = np.array([(-14, 17), (-17, 0), (-17, -10), (17, -10), (17, 0), (14, 17), (-14, 17)],
                 dtype=np.float64)
_LEGS = np.array([[(-12, -8), (-20, -18)], [(12, -8), (20, -18)]], dtype=np.float64)

LANDER = Body(
    path="/scene/world/lander",
    state_cols=(0, 1, 4),  # x, y, angle
    parts=(("hull", _HULL[None] / _SCALE), ("legs", _LEGS / _SCALE)),
    half=(HALF_W, HALF_H),
    radius=1.5,
    draw_order=35.0,
)


def _decorations() -> tuple[Lines, ...]:
    y = GROUND_Y
    a, b = PAD_X
    return (
        Lines("/scene/world/ground", (np.array([[-1.0, y], [1.0, y]]),), ("ground",), 2.0,
              draw_order=5.0, label="ground (drawn flat: the log holds no terrain)"),
        Lines("/scene/world/pad", (np.array([[a, y], [b, y]]), np.array([[a, y], [a, y + 0.25]]),
                                   np.array([[b, y], [b, y + 0.25]])), ("pad",), 2.5),
    )


SCENE = Scene(
    "lunar_lander",
    (Plane(path="/scene", title="lander (x, y)", x_col=0, y_col=1, half_cols=(0, 1),
           scale=(HALF_W, -HALF_H), x_range=(-11.0, 11.0), y_range=(-10.5, 1.5),
           agent="lander"),),
    ("x", "y", "vx", "vy", "angle", "angular_velocity", "left_leg", "right_leg"),
    decorations=_decorations(),
    bodies=(LANDER,),
)

ENV = BuiltinEnv(spec=LUNAR_LANDER, aliases=ids.LUNAR_LANDER_ALIASES, defaults=DEFAULTS, presets=PRESETS,
                 teacher=LunarLanderHeuristic, scene=SCENE,
                 dim_names=("x", "y", "vx", "vy", "angle", "angular velocity", "left leg down", "right leg down"))
