"""Train the learned LunarLander teacher: a Stable-Baselines3 SAC with RL Zoo's settings.

The paper's LunarLander teacher was a trained SAC policy; hacaudit's built-in one is a
heuristic. This script trains the learned one with RL Zoo's ``hyperparams/sac.yml`` entry
for continuous LunarLander (``LunarLanderContinuous-v2`` there, ``LunarLander-v3`` with
``continuous=True`` here):

    n_timesteps 5e5, batch_size 256, learning_rate lin_7.3e-4, buffer_size 1e6,
    ent_coef auto, gamma 0.99, tau 0.01, train_freq 1, gradient_steps 1,
    learning_starts 10000, policy_kwargs dict(net_arch=[400, 300])

It trains in pieces: every ``--save-every`` env steps it writes ``OUT/model.zip`` and
``OUT/replay_buffer.pkl`` (the whole state SB3 can save), so that a killed run goes on
with ``--resume``. A resumed run is not bit-identical to an uninterrupted one (SB3 does
not save its random generators' states), which the log of pieces in ``OUT/pieces.jsonl``
records. At the end it evaluates the deterministic policy on ``--eval-episodes``
held-out env seeds (1,000,000 + i, never used in training) and writes the teacher,
``OUT/teacher.zip``: SB3's own format without the replay buffer and the optimisers
(``data`` and ``policy.pth``, what ``--teacher sb3:PATH`` reads, loaded without running
code from the file), with its held-out return in ``OUT/teacher.json``.

    python benchmarks/train_sb3_teacher.py --out runs/sb3_teacher --seed 0
    python benchmarks/train_sb3_teacher.py --out runs/sb3_teacher --resume
    python benchmarks/train_sb3_teacher.py --out runs/sb3_teacher --evaluate-only

Evaluate in the portable numerics (``HACAUDIT_NUMERICS=portable``) for returns that hold
on any CPU with AVX2: tests/test_sb3_teacher.py replays the shipped teacher's first
episodes against them.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
import zipfile
from pathlib import Path

TOTAL_STEPS = 500_000
HELD_OUT_SEED = 1_000_000
#: RL Zoo's settings (hyperparams/sac.yml, LunarLanderContinuous-v2); the learning rate
#: there is ``lin_7.3e-4``: 7.3e-4 falling linearly to 0 over the run.
ZOO = dict(batch_size=256, buffer_size=1_000_000, ent_coef="auto", gamma=0.99, tau=0.01,
           train_freq=1, gradient_steps=1, learning_starts=10_000,
           policy_kwargs=dict(net_arch=[400, 300]))
LEARNING_RATE = 7.3e-4


def linear_rate(progress_remaining: float) -> float:
    """RL Zoo's ``lin_7.3e-4``."""
    return LEARNING_RATE * progress_remaining


def make_pieces_callback():
    from stable_baselines3.common.callbacks import BaseCallback

    class Pieces(BaseCallback):
        """Saves the model and its replay buffer every ``every`` env steps, and logs the piece."""

        def __init__(self, out: Path, every: int, resumed: bool):
            super().__init__()
            self.out, self.every, self.resumed = out, every, resumed
            self.t0 = time.perf_counter()
            self.since = None

        def _on_step(self) -> bool:
            if self.since is None:
                self.since = self.num_timesteps - 1
            if self.num_timesteps % self.every == 0:
                self.save()
            return True

        def _on_training_end(self) -> None:
            if self.num_timesteps % self.every:
                self.save()

        def save(self) -> None:
            # each file whole or not at all, so that a kill while saving leaves the last piece
            self.model.save(self.out / "model.tmp.zip")
            self.model.save_replay_buffer(self.out / "replay_buffer.tmp.pkl")
            os.replace(self.out / "model.tmp.zip", self.out / "model.zip")
            os.replace(self.out / "replay_buffer.tmp.pkl", self.out / "replay_buffer.pkl")
            ep = [e["r"] for e in self.model.ep_info_buffer]
            line = {"steps": self.num_timesteps, "from": self.since,
                    "seconds": round(time.perf_counter() - self.t0, 1),
                    "recent_mean_return": round(statistics.fmean(ep), 1) if ep else None,
                    "resumed": self.resumed, "load": round(os.getloadavg()[0], 2)}
            with open(self.out / "pieces.jsonl", "a") as f:
                f.write(json.dumps(line) + "\n")
            print(json.dumps(line), flush=True)
            self.t0, self.since = time.perf_counter(), self.num_timesteps

    return Pieces


def make_env(seed: int | None = None):
    import gymnasium as gym

    env = gym.make("LunarLander-v3", continuous=True)
    if seed is not None:
        env.reset(seed=seed)
        env.action_space.seed(seed)
    return env


def evaluate(model_path: Path, episodes: int) -> dict:
    """The deterministic policy's return on held-out env seeds, as hacaudit's teacher loader acts."""
    from hacaudit import numerics
    from hacaudit.teachers.registry import make_teacher

    env = make_env()
    act = make_teacher(f"sb3:{model_path}", "LunarLander-v3", env)  # as --teacher sb3:PATH loads it
    returns = []
    for i in range(episodes):
        obs, _ = env.reset(seed=HELD_OUT_SEED + i)
        total, done = 0.0, False
        while not done:
            obs, r, term, trunc, _ = env.step(act(obs))
            total += float(r)
            done = term or trunc
        returns.append(total)
    return {"episodes": episodes, "held_out_seeds": f"{HELD_OUT_SEED}..{HELD_OUT_SEED + episodes - 1}",
            "mean_return": statistics.fmean(returns), "std_return": statistics.pstdev(returns),
            "share_at_least_200": sum(r >= 200 for r in returns) / episodes,
            "min_return": min(returns), "median_return": statistics.median(returns),
            "numerics": numerics.describe(), "returns": returns}


def export_teacher(model_zip: Path, out: Path) -> None:
    """SB3's zip with ``data`` and the policy's weights only (no optimisers, no buffer)."""
    with zipfile.ZipFile(model_zip) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for name in ("data", "policy.pth", "pytorch_variables.pth", "_stable_baselines3_version",
                     "system_info.txt"):
            if name in src.namelist():
                dst.writestr(name, src.read(name))


def trained_steps(model_zip: Path) -> int:
    """The env steps a saved SB3 model was trained for (its ``data``'s ``num_timesteps``)."""
    with zipfile.ZipFile(model_zip) as z:
        return int(json.loads(z.read("data"))["num_timesteps"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("runs/sb3_teacher"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=TOTAL_STEPS, help="total env steps (RL Zoo: 500,000)")
    ap.add_argument("--save-every", type=int, default=20_000)
    ap.add_argument("--resume", action="store_true", help="go on from OUT/model.zip and OUT/replay_buffer.pkl")
    ap.add_argument("--evaluate-only", action="store_true")
    ap.add_argument("--eval-episodes", type=int, default=100)
    args = ap.parse_args()

    import torch

    torch.set_num_threads(1)
    from stable_baselines3 import SAC

    Pieces = make_pieces_callback()

    args.out.mkdir(parents=True, exist_ok=True)
    model_zip, buffer = args.out / "model.zip", args.out / "replay_buffer.pkl"
    if not args.evaluate_only:
        if args.resume:
            model = SAC.load(model_zip, env=make_env(args.seed + 1))  # this script's own file
            model.load_replay_buffer(buffer)
        else:
            model = SAC("MlpPolicy", make_env(args.seed), seed=args.seed, verbose=0,
                        learning_rate=linear_rate, **ZOO)
        if model.num_timesteps < args.steps:
            # reset_num_timesteps=False: SB3 then counts progress (and so the learning rate)
            # over num_timesteps + the rest = the whole budget, in every piece
            model.learn(total_timesteps=args.steps - model.num_timesteps, reset_num_timesteps=False,
                        callback=Pieces(args.out, args.save_every, args.resume), progress_bar=False)
    export_teacher(model_zip, args.out / "teacher.zip")
    result = evaluate(args.out / "teacher.zip", args.eval_episodes)
    result.update(seed=args.seed, settings="RL Zoo sac.yml LunarLanderContinuous", steps=trained_steps(model_zip),
                  size_bytes=(args.out / "teacher.zip").stat().st_size)
    (args.out / "teacher.json").write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
