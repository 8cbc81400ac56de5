"""sb3:PATH.zip teachers: SB3 models rebuilt from their weights, never unpickled.

The archives are built here with the layout Stable-Baselines3 writes (a ``data``
JSON file whose non-JSON fields are base64 cloudpickle, ``policy.pth`` holding the
policy's state dict, other ``.pth`` files), without stable-baselines3 itself.
"""

from __future__ import annotations

import base64
import io
import json
import pickle
import zipfile

import gymnasium as gym
import numpy as np
import pytest
import torch
from hacaudit_cli.main import app
from torch import nn
from typer.testing import CliRunner

from hacaudit.errors import ConfigError
from hacaudit.teachers import make_teacher

OBS = gym.spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float32)
ACT = gym.spaces.Box(np.array([-2.0, 0.0], dtype=np.float32), np.array([2.0, 1.0], dtype=np.float32))


class FakeEnv:
    observation_space = OBS
    action_space = ACT


class Payload:
    """Unpickling this creates the marker file."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))


def mlp(sizes, act, out=None, squash=False):
    layers = []
    for a, b in zip(sizes, sizes[1:]):
        layers += [nn.Linear(a, b), act()]
    if out is not None:
        layers.append(nn.Linear(sizes[-1], out))
    if squash:
        layers.append(nn.Tanh())
    return nn.Sequential(*layers)


def sac_policy(act=nn.ReLU):
    torch.manual_seed(0)
    policy = nn.Module()
    policy.actor = nn.Module()
    policy.actor.latent_pi = mlp([3, 16, 16], act)
    policy.actor.mu = nn.Linear(16, 2)
    policy.actor.log_std = nn.Linear(16, 2)
    policy.critic = nn.Module()
    policy.critic.qf0 = mlp([5, 16, 16], nn.ReLU, out=1)
    policy.critic_target = nn.Module()
    policy.critic_target.qf0 = mlp([5, 16, 16], nn.ReLU, out=1)

    def forward(x):
        return torch.tanh(policy.actor.mu(policy.actor.latent_pi(x)))

    return policy, forward


def td3_policy():
    torch.manual_seed(1)
    policy = nn.Module()
    policy.actor = nn.Module()
    policy.actor.mu = mlp([3, 16, 16], nn.ReLU, out=2, squash=True)
    policy.actor_target = nn.Module()
    policy.actor_target.mu = mlp([3, 16, 16], nn.ReLU, out=2, squash=True)
    return policy, policy.actor.mu


def ppo_policy():
    torch.manual_seed(2)
    policy = nn.Module()
    policy.log_std = nn.Parameter(torch.zeros(2))
    policy.mlp_extractor = nn.Module()
    policy.mlp_extractor.policy_net = mlp([3, 16, 16], nn.Tanh)
    policy.mlp_extractor.value_net = mlp([3, 16, 16], nn.Tanh)
    policy.action_net = nn.Linear(16, 2)
    policy.value_net = nn.Linear(16, 1)

    def forward(x):
        return policy.action_net(policy.mlp_extractor.policy_net(x))

    return policy, forward


def data_json(marker, module, activation=None):
    evil = base64.b64encode(pickle.dumps(Payload(str(marker)))).decode()
    kwargs = {":type:": "<class 'dict'>", ":serialized:": evil, "net_arch": [16, 16]}
    if activation:
        kwargs["activation_fn"] = f"<class 'torch.nn.modules.activation.{activation}'>"
    return json.dumps({
        "policy_class": {":type:": "<class 'abc.ABCMeta'>", ":serialized:": evil, "__module__": module},
        "observation_space": {":type:": "<class 'gymnasium.spaces.box.Box'>", ":serialized:": evil, "_shape": [3]},
        "policy_kwargs": kwargs,
        "gamma": 0.99,
    }, indent=4)


def save_zip(path, policy, marker, module, activation=None, policy_blob=None):
    buf = io.BytesIO()
    torch.save(policy.state_dict(), buf)
    evil = io.BytesIO()
    torch.save({"x": Payload(str(marker))}, evil)
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("data", data_json(marker, module, activation))
        zf.writestr("policy.pth", policy_blob if policy_blob is not None else buf.getvalue())
        zf.writestr("pytorch_variables.pth", evil.getvalue())
        zf.writestr("policy.optimizer.pth", evil.getvalue())
        zf.writestr("_stable_baselines3_version", "2.3.0")
    return path


def test_the_planted_payload_is_live(tmp_path):
    """Unpickling the payload the archives carry does create the marker: the tests below mean something."""
    marker = tmp_path / "pwned"
    pickle.loads(pickle.dumps(Payload(str(marker)))).close()
    assert marker.exists()


def unscale(a):
    return ACT.low + 0.5 * (a + 1.0) * (ACT.high - ACT.low)


OBS_SAMPLES = np.random.default_rng(0).normal(size=(5, 3))


@pytest.mark.parametrize("activation", [None, "Tanh"])
def test_sac_actor_matches_torch_and_nothing_is_unpickled(tmp_path, activation):
    marker = tmp_path / "pwned"
    policy, forward = sac_policy(nn.Tanh if activation == "Tanh" else nn.ReLU)
    path = save_zip(tmp_path / "sac.zip", policy, marker, "stable_baselines3.sac.policies", activation)
    teacher = make_teacher(f"sb3:{path}", "X", FakeEnv())
    assert teacher.algo == "sac" and teacher.activation == (activation or "ReLU")
    with torch.no_grad():
        want = unscale(forward(torch.as_tensor(OBS_SAMPLES, dtype=torch.float32)).numpy())
    got = np.array([teacher(o) for o in OBS_SAMPLES])
    np.testing.assert_allclose(got, want, atol=1e-5)
    assert not marker.exists()


def test_td3_actor_matches_torch(tmp_path):
    policy, forward = td3_policy()
    path = save_zip(tmp_path / "td3.zip", policy, tmp_path / "m", "stable_baselines3.td3.policies")
    teacher = make_teacher(f"sb3:{path}", "X", FakeEnv())
    with torch.no_grad():
        want = unscale(forward(torch.as_tensor(OBS_SAMPLES, dtype=torch.float32)).numpy())
    np.testing.assert_allclose([teacher(o) for o in OBS_SAMPLES], want, atol=1e-5)
    assert teacher.algo == "td3" and not (tmp_path / "m").exists()


def test_ppo_actor_is_the_clipped_gaussian_mean(tmp_path):
    policy, forward = ppo_policy()
    path = save_zip(tmp_path / "ppo.zip", policy, tmp_path / "m", "stable_baselines3.common.policies")
    teacher = make_teacher(f"sb3:{path}", "X", FakeEnv())
    with torch.no_grad():
        want = np.clip(forward(torch.as_tensor(OBS_SAMPLES * 3, dtype=torch.float32)).numpy(), ACT.low, ACT.high)
    np.testing.assert_allclose([teacher(o) for o in OBS_SAMPLES * 3], want, atol=1e-5)
    assert teacher.algo == "ppo" and teacher.activation == "Tanh" and not (tmp_path / "m").exists()


def test_a_payload_inside_policy_pth_is_refused_without_running(tmp_path):
    marker = tmp_path / "pwned"
    blob = io.BytesIO()
    torch.save({"actor.mu.weight": Payload(str(marker))}, blob)
    policy, _ = sac_policy()
    path = save_zip(tmp_path / "evil.zip", policy, marker, "x", policy_blob=blob.getvalue())
    with pytest.raises(ConfigError, match="weights only") as e:
        make_teacher(f"sb3:{path}", "X", FakeEnv())
    assert "\n" not in str(e.value)
    assert not marker.exists()


def test_bad_sb3_files_name_the_problem(tmp_path):
    policy, _ = sac_policy()
    not_zip = tmp_path / "model.zip"
    not_zip.write_bytes(b"hello")
    no_policy = tmp_path / "nopolicy.zip"
    with zipfile.ZipFile(no_policy, "w") as zf:
        zf.writestr("data", "{}")
    cnn = nn.Module()
    cnn.actor = nn.Module()
    cnn.actor.features_extractor = nn.Module()
    cnn.actor.features_extractor.cnn = nn.Sequential(nn.Conv2d(1, 2, 3))
    cnn.actor.latent_pi = mlp([3, 4], nn.ReLU)
    cnn.actor.mu = nn.Linear(4, 2)
    odd = nn.Module()
    odd.q_net = nn.Linear(3, 2)
    cases = [
        (tmp_path / "missing.zip", "no such file"),
        (not_zip, "not a zip archive"),
        (no_policy, "no policy.pth"),
        (save_zip(tmp_path / "cnn.zip", cnn, tmp_path / "m", "x"), "only MLP policies"),
        (save_zip(tmp_path / "dqn.zip", odd, tmp_path / "m", "x"), "not a SAC, TD3/DDPG or PPO/A2C"),
    ]
    for path, match in cases:
        with pytest.raises(ConfigError, match=match):
            make_teacher(f"sb3:{path}", "X", FakeEnv())

    class Wider(FakeEnv):
        observation_space = gym.spaces.Box(-1, 1, shape=(4,))

    path = save_zip(tmp_path / "sac.zip", policy, tmp_path / "m", "x")
    with pytest.raises(ConfigError, match="takes 3 observation values, the env has 4"):
        make_teacher(f"sb3:{path}", "X", Wider())
    with pytest.raises(ConfigError, match="names no file"):
        make_teacher("sb3:", "X", FakeEnv())


def test_sb3_teacher_on_the_command_line(tmp_path):
    r = CliRunner().invoke(app, ["train", "--env", "Pendulum-v1", "--teacher", f"sb3:{tmp_path / 'nope.zip'}",
                                 "--out", str(tmp_path / "run"), "-q"])
    assert r.exit_code == 2
    text = r.stderr.strip()
    assert text.startswith("error:") and "\n" not in text and "no such file" in text
    assert not (tmp_path / "run").exists()


def test_sb3_teacher_drives_pendulum(tmp_path):
    """An SB3-layout actor for Pendulum's own spaces loads against the real env and acts in it."""
    torch.manual_seed(3)
    policy = nn.Module()
    policy.actor = nn.Module()
    policy.actor.latent_pi = mlp([3, 8], nn.ReLU)
    policy.actor.mu = nn.Linear(8, 1)
    policy.actor.log_std = nn.Linear(8, 1)
    path = save_zip(tmp_path / "p.zip", policy, tmp_path / "m", "stable_baselines3.sac.policies")
    env = gym.make("Pendulum-v1")
    teacher = make_teacher(f"sb3:{path}", "Pendulum-v1", env)
    obs, _ = env.reset(seed=0)
    a = teacher(obs)
    assert a.shape == (1,) and -2.0 <= a[0] <= 2.0
