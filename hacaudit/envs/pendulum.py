"""Pendulum-v1: its goal space, training defaults and heuristic teacher (no 2D picture:
the viewer draws its goal dims as time series)."""

from __future__ import annotations

import math

import numpy as np

from hacaudit.envs import ids
from hacaudit.envs.builtin import BuiltinEnv
from hacaudit.envs.spec import EnvSpec

# No end goal and no terminal state; every episode is 200 steps. A goal is a full
# observation (cos, sin, angular velocity): the angle needs both cos and sin, and a
# swing-up is planned through speeds as much as through angles. Per-step rewards are in
# [-16.3, 0], so a 20-step window collects at least -326: reward_low = -400 covers H <= 24.
# The goal box of cos and sin is [-1.5, 1.5], wider than the [-1, 1] they can take: the
# top policy's tanh output would otherwise have to saturate to ask for the upright state
# (cos = 1), and the actor's pre-activation penalty keeps it from doing so. With [-1, 1]
# (seed 0, 60k steps) the cos of only 14.9% of the goals was reached (sin: 96.7%, speed:
# 99.2%), and reach was 12.5%; with [-1.5, 1.5] it was 99.6%
# (both with bc_weight 5 at the top and 1 at the bottom, 30 evaluation episodes).
# Goals beyond +-1.15 could never be reached; the top level clones the teacher's goals
# (DEFAULTS below), which lie inside [-1, 1].
# Solved return -200: gymnasium gives none (its reward_threshold is None). The heuristic
# teacher scores about -160 over evaluation seeds 1,000,000.. and a random policy about
# -1200; -200 takes a swing-up within a few seconds that then balances,
# in the mean over the evaluation episodes.
PENDULUM = EnvSpec(
    env_id=ids.PENDULUM,
    goal_dims=(0, 1, 2),
    goal_low=(-1.5, -1.5, -8.0),
    goal_high=(1.5, 1.5, 8.0),
    thresholds=(0.15, 0.15, 1.0),
    reward_low=-400.0,
    reward_high=0.0,
    reward_scale=0.1,
    solved_return=-200.0,
    end_goal=None,
)

# benchmarks/bench_pendulum.py. No end goal and no terminal state, so
# bottom_terminal_reward does not apply. Measured on seed 0 at 60k env steps, 30
# evaluation episodes (the teacher alone: -139.5 there):
# - MountainCar's settings (H = 20, C = 0.4, no cloning): -535.9, reach 70.5%.
# - bc_weight at the bottom level only: the goals were reached (70.7%) but the top
#   level asked for goals that hang down: -777.4.
# - bc_weight at both levels (5 at the top, 1 at the bottom, as for LunarLander):
#   -149.1, but with the goal box of cos at [-1, 1] only 12.5% of the goals were
#   reached; with the wider box above, -143.7 and reach 99.6%.
# - bottom bc_weight 3, not 1: at 1 (wide box) seed 1 evaluated at -224.7 (100 episodes,
#   reach 99.0%); at 3, -159.2 (30 episodes, reach 99.4%). The bottom level then follows
#   the teacher's swing-up more closely.
# - H = 10 and C = 0.5: goals 10 steps ahead during the swing-up (H = 20 with cloning
#   at both levels: -144.3, reach 8.5%, before the box was widened).
# - max_env_steps 60,000: the budget the benchmark measures.
# - min_reach_rate 0.9: an evaluation counts as solved only if its goals explain it.
# - return_confidence 0.95: a Pendulum episode's return spreads by about 100 (its start
#   angle), so a 100-episode mean is good to about +-17 at one-sided 95%. Stopping on the
#   mean itself, 1 of 5 seeds returned under -200 on 200 held-out episodes (-205.2);
#   on the bound, 5 of 5 (-189.2 to -175.5), solved at 12,400 to 22,400 env steps
#   (docs/ablation.md, section "a bar on the mean").
DEFAULTS = {
    "max_env_steps": 60_000,
    "hac": {
        "H": 10,
        "teacher_prob": 0.5,
        "top": {"bc_weight": 5.0},
        "bottom": {"bc_weight": 3.0},
    },
    "eval": {"min_reach_rate": 0.9, "return_confidence": 0.95},
}


class PendulumSwingUp:
    """Energy-based swing-up, then a PD balance near the top.

    With theta = 0 upright, the pendulum obeys theta'' = w2 sin(theta) + b u, with
    w2 = 3g / 2l and b = 3 / (m l^2). Its energy E = theta_dot^2 / 2 + w2 cos(theta)
    is w2 at rest upright, and dE/dt = b u theta_dot: pushing along theta_dot pumps
    energy in. Far from the top the torque is ``k_energy (w2 - E)`` along theta_dot
    (clipped), which brings E to the upright value without overshooting it; once
    cos(theta) > ``cos_balance`` a PD law ``-(k_p theta + k_d theta_dot)`` holds it.

    Tuned on 20 evaluation seeds (1,000,000 + i): mean return -156 with the defaults
    (a grid over k_energy, k_p, k_d and cos_balance; the top settings are within 1).
    """

    def __init__(self, env=None, k_energy: float = 0.5, k_p: float = 10.0, k_d: float = 2.0,
                 cos_balance: float = 0.9):
        u = getattr(env, "unwrapped", None)
        g = float(getattr(u, "g", 10.0))
        length = float(getattr(u, "l", 1.0))
        self.max_torque = float(getattr(u, "max_torque", 2.0))
        self.w2 = 3.0 * g / (2.0 * length)
        self.k_energy, self.k_p, self.k_d, self.cos_balance = k_energy, k_p, k_d, cos_balance

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        c, s, theta_dot = float(obs[0]), float(obs[1]), float(obs[2])
        if c > self.cos_balance:
            # math, not numpy: numpy's arctan2 takes another implementation on AVX-512 CPUs
            u = -(self.k_p * math.atan2(s, c) + self.k_d * theta_dot)
        else:
            energy = 0.5 * theta_dot * theta_dot + self.w2 * c
            u = self.k_energy * (self.w2 - energy) * (1.0 if theta_dot >= 0 else -1.0)
        return np.array([np.clip(u, -self.max_torque, self.max_torque)])


ENV = BuiltinEnv(spec=PENDULUM, defaults=DEFAULTS, teacher=PendulumSwingUp,
                 dim_names=("cos angle", "sin angle", "angular velocity"))
