"""Write the real Stable-Baselines3 files that tests/test_sb3_teacher.py loads.

Needs ``pip install -c constraints.txt stable-baselines3==2.9.2`` (the tests do
not). Each model is either untrained (seeded initial weights) or trained for a
few hundred steps, so that the weights are not only the initialisation. Beside
each ``NAME.zip`` goes ``NAME.npz``: a fixed set of observations (``obs``) and
the actions SB3 itself gives for them with ``model.predict(obs,
deterministic=True)`` (``actions``). Models trained under ``VecNormalize`` also
get ``NAME.vecnormalize.pkl``, and their actions are those of the model on the
observations normalised with those statistics. ``manifest.json`` lists every
file with its env and what hacaudit must do with it ("load", or a part of the
one-line refusal).

    python scripts/make_sb3_fixtures.py [--out tests/data/sb3]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from torch import nn

torch.set_num_threads(1)

MC, PEND, LL = "MountainCarContinuous-v0", "Pendulum-v1", "LunarLander-v3"
CARTPOLE = "CartPole-v1"
N_OBS = 24  # observations per file


def make_env(env_id: str, discrete: bool = False):
    if env_id == LL:
        return gym.make(LL, continuous=not discrete)
    return gym.make(env_id)


# name, algo, env id, kwargs of the algorithm, policy_kwargs, train steps. PPO and A2C start with
# orthogonal weights whose action layer has gain 0.01, so that their actions are nearly 0 and
# would hardly depend on the activation or squashing; ortho_init=False gives most of them the
# plain PyTorch initialisation instead.
MODELS = [
    ("sac_pendulum_64-64", "SAC", PEND, {}, {"net_arch": [64, 64]}, 300),
    ("sac_pendulum_empty", "SAC", PEND, {}, {"net_arch": []}, 0),
    ("sac_pendulum_sde_empty", "SAC", PEND, {"use_sde": True}, {"net_arch": []}, 0),
    ("sac_mountaincar_sde_32", "SAC", MC, {"use_sde": True}, {"net_arch": [32]}, 300),
    ("sac_lunarlander_sde_clip0", "SAC", LL, {"use_sde": True}, {"net_arch": [32, 32], "clip_mean": 0.0}, 0),
    ("sac_lunarlander_tanh_32-32", "SAC", LL, {}, {"net_arch": [32, 32], "activation_fn": nn.Tanh}, 300),
    ("sac_mountaincar_elu_16", "SAC", MC, {}, {"net_arch": [16], "activation_fn": nn.ELU}, 0),
    ("sac_lunarlander_dict", "SAC", LL, {}, {"net_arch": {"pi": [24, 16], "qf": [16]}}, 0),
    ("td3_pendulum_32-32", "TD3", PEND, {}, {"net_arch": [32, 32]}, 300),
    ("td3_mountaincar_empty", "TD3", MC, {}, {"net_arch": []}, 0),
    ("td3_lunarlander_tanh_16-16", "TD3", LL, {}, {"net_arch": [16, 16], "activation_fn": nn.Tanh}, 0),
    ("ddpg_pendulum_elu_32", "DDPG", PEND, {}, {"net_arch": [32], "activation_fn": nn.ELU}, 300),
    ("ddpg_lunarlander_leakyrelu_24", "DDPG", LL, {}, {"net_arch": [24], "activation_fn": nn.LeakyReLU}, 0),
    ("ppo_pendulum_default", "PPO", PEND, {}, {}, 256),
    ("ppo_mountaincar_relu_32-32", "PPO", MC, {}, {"ortho_init": False, "net_arch": [32, 32], "activation_fn": nn.ReLU}, 0),
    ("ppo_lunarlander_empty", "PPO", LL, {}, {"ortho_init": False, "net_arch": []}, 0),
    ("ppo_pendulum_sde", "PPO", PEND, {"use_sde": True}, {"ortho_init": False, "net_arch": [32]}, 256),
    ("ppo_lunarlander_sde_squash", "PPO", LL, {"use_sde": True}, {"net_arch": [32], "squash_output": True, "ortho_init": False}, 0),
    ("ppo_mountaincar_dict_silu", "PPO", MC, {}, {"ortho_init": False, "net_arch": {"pi": [32], "vf": [16]},
                                                   "activation_fn": nn.SiLU}, 0),
    ("a2c_pendulum_default", "A2C", PEND, {}, {}, 200),
    ("a2c_mountaincar_elu_16", "A2C", MC, {}, {"ortho_init": False, "net_arch": [16], "activation_fn": nn.ELU}, 0),
    ("a2c_lunarlander_sde_gelu", "A2C", LL, {"use_sde": True}, {"ortho_init": False, "net_arch": [32], "activation_fn": nn.GELU}, 0),
    ("sac_pendulum_sde_clip005_32", "SAC", PEND, {"use_sde": True}, {"net_arch": [32], "clip_mean": 0.05}, 300),
    ("sac_lunarlander_sde_64-64", "SAC", LL, {"use_sde": True}, {"net_arch": [64, 64]}, 300),
    ("sac_mountaincar_sigmoid_8", "SAC", MC, {}, {"net_arch": [8], "activation_fn": nn.Sigmoid}, 0),
    ("td3_lunarlander_8-8-8", "TD3", LL, {}, {"net_arch": [8, 8, 8]}, 0),
    ("ddpg_mountaincar_empty", "DDPG", MC, {}, {"net_arch": []}, 0),
    ("ppo_lunarlander_64-64", "PPO", LL, {}, {"net_arch": [64, 64]}, 256),
    ("ppo_mountaincar_selu_8", "PPO", MC, {}, {"ortho_init": False, "net_arch": [8], "activation_fn": nn.SELU}, 0),
    ("a2c_pendulum_sde_softplus", "A2C", PEND, {"use_sde": True}, {"ortho_init": False, "net_arch": [16], "activation_fn": nn.Softplus}, 0),
]
VECNORMALIZE = [
    ("ppo_pendulum_vecnormalize", "PPO", PEND, {}, {"net_arch": [32]}, 512),
    ("sac_mountaincar_vecnormalize", "SAC", MC, {}, {"net_arch": [32]}, 300),
]
DISCRETE = [
    ("ppo_cartpole_discrete", "PPO", CARTPOLE, {"net_arch": [16]}),
    ("a2c_cartpole_discrete", "A2C", CARTPOLE, {"net_arch": [16]}),
    ("dqn_cartpole_discrete", "DQN", CARTPOLE, {"net_arch": [16]}),
    ("ppo_lunarlander_discrete", "PPO", LL, {"net_arch": [16]}),
]
SMALL = {  # keep rollouts and replay buffers tiny: the files stay small and fast to write
    "SAC": {"learning_starts": 100, "buffer_size": 1000, "batch_size": 32},
    "TD3": {"learning_starts": 100, "buffer_size": 1000, "batch_size": 32},
    "DDPG": {"learning_starts": 100, "buffer_size": 1000, "batch_size": 32},
    "PPO": {"n_steps": 64, "batch_size": 32, "n_epochs": 2},
    "A2C": {"n_steps": 8},
    "DQN": {"learning_starts": 100, "buffer_size": 1000, "batch_size": 32},
}


def observations(env, seed: int) -> np.ndarray:
    """Half from a seeded random rollout, half drawn around it, at least +-2 on every value (SB3 does
    not clip observations, and inputs that small, such as MountainCar's, would hardly test the layers)."""
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    seen = [obs]
    env.action_space.seed(seed)
    while len(seen) < N_OBS // 2:
        obs, _, term, trunc, _ = env.step(env.action_space.sample())
        seen.append(obs)
        if term or trunc:
            obs, _ = env.reset(seed=seed + len(seen))
    seen = np.asarray(seen, dtype=np.float32)
    centre, spread = seen.mean(axis=0), np.maximum(seen.std(axis=0) * 3, 2.0)
    wide = centre + spread * rng.uniform(-1, 1, size=(N_OBS - len(seen), seen.shape[1]))
    return np.concatenate([seen, wide.astype(np.float32)])


def build(algo: str, env, algo_kwargs: dict, policy_kwargs: dict, seed: int):
    import stable_baselines3 as sb3

    cls = getattr(sb3, algo)
    return cls("MlpPolicy", env, policy_kwargs=policy_kwargs, seed=seed, device="cpu",
               **SMALL[algo], **algo_kwargs)


def save(out: Path, name: str, model, obs: np.ndarray, actions: np.ndarray, manifest: list, **entry) -> None:
    model.save(out / f"{name}.zip")
    np.savez(out / f"{name}.npz", obs=obs, actions=np.asarray(actions, dtype=np.float64))
    manifest.append({"name": name, **entry})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("tests/data/sb3"))
    args = parser.parse_args()
    import stable_baselines3 as sb3
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    manifest: list[dict] = []
    for seed, (name, algo, env_id, algo_kwargs, policy_kwargs, steps) in enumerate(MODELS):
        env = make_env(env_id)
        model = build(algo, env, algo_kwargs, policy_kwargs, seed)
        if steps:
            model.learn(steps)
        obs = observations(make_env(env_id), seed)
        actions, _ = model.predict(obs, deterministic=True)
        save(out, name, model, obs, actions, manifest, env_id=env_id, algo=algo, expect="load")
    for k, (name, algo, env_id, algo_kwargs, policy_kwargs, steps) in enumerate(VECNORMALIZE):
        seed = 100 + k
        venv = VecNormalize(make_vec_env(lambda e=env_id: make_env(e), n_envs=1, seed=seed))
        model = build(algo, venv, algo_kwargs, policy_kwargs, seed)
        model.learn(steps)
        stats = out / f"{name}.vecnormalize.pkl"
        venv.save(str(stats))
        obs = observations(make_env(env_id), seed)
        actions, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
        save(out, name, model, obs, actions, manifest, env_id=env_id, algo=algo, expect="load",
             vecnormalize=stats.name)
    for k, (name, algo, env_id, policy_kwargs) in enumerate(DISCRETE):
        seed = 200 + k
        env = make_env(env_id, discrete=True)
        model = build(algo, env, {}, policy_kwargs, seed)
        obs = observations(make_env(env_id, discrete=True), seed)
        actions, _ = model.predict(obs, deterministic=True)
        save(out, name, model, obs, actions, manifest, env_id=env_id, algo=algo, expect="Discrete",
             discrete=True)
    info = {"stable_baselines3": sb3.__version__, "torch": torch.__version__, "files": manifest}
    (out / "manifest.json").write_text(json.dumps(info, indent=1) + "\n")
    total = sum(p.stat().st_size for p in out.iterdir())
    print(f"{len(manifest)} models in {out}, {total / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
