"""Stable-Baselines3 policies as teachers, loaded without unpickling anything.

``SAC.load`` / ``PPO.load`` unpickle several fields of the saved model and so run
whatever code a planted payload carries. This module never does: it opens the
``.zip`` with :mod:`zipfile`, loads ``policy.pth`` (the policy's state dict) with
``torch.load(weights_only=True)``, reads the ``data`` JSON file as plain JSON
(its base64 ``:serialized:`` fields are left alone), and rebuilds the
deterministic actor from the state-dict keys in numpy. No other member of the
archive is read, and stable-baselines3 itself is not needed.

Supported: MLP policies (``MlpPolicy``, the flatten features extractor) of

* SAC: ``actor.latent_pi.{i}``, ``actor.mu`` (or ``actor.mu.0`` with gSDE);
  action = tanh(mu), rescaled to the action box;
* TD3 and DDPG: ``actor.mu.{i}``, tanh output, rescaled to the action box;
* PPO and A2C: ``mlp_extractor.shared_net.{i}`` (old versions),
  ``mlp_extractor.policy_net.{i}``, ``action_net``; action = the Gaussian mean,
  clipped to the action box (tanh and rescaled with ``squash_output``).

The activation comes from ``policy_kwargs.activation_fn`` in ``data`` (SB3 writes
its class name there in clear), else the algorithm's default (ReLU for SAC and
TD3, Tanh for PPO and A2C). Observation normalisation by a ``VecNormalize``
wrapper is not part of the model file and is not applied.
"""

from __future__ import annotations

import io
import json
import re
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hacaudit.errors import ConfigError

_ACTIVATIONS = {
    "ReLU": lambda x: np.maximum(x, 0.0),
    "Tanh": np.tanh,
    "ELU": lambda x: np.where(x > 0, x, np.expm1(np.minimum(x, 0.0))),
    "LeakyReLU": lambda x: np.where(x > 0, x, 0.01 * x),
    "SiLU": lambda x: x / (1.0 + np.exp(-x)),
    "Sigmoid": lambda x: 1.0 / (1.0 + np.exp(-x)),
    "Identity": lambda x: x,
}


@dataclass
class SB3Actor:
    """The deterministic actor of an SB3 policy, as numpy matmuls."""

    algo: str  #: "sac", "td3" (also DDPG) or "ppo" (also A2C)
    hidden: list[tuple[np.ndarray, np.ndarray]]  #: (W, b) of each hidden layer
    head: tuple[np.ndarray, np.ndarray]  #: (W, b) of the output layer
    activation: str
    squash: bool  #: tanh, then rescale [-1, 1] to the action box; else clip to it
    clip_mean: float  #: SAC with gSDE: the mean is clipped to +-clip_mean first (0: no clip)
    act_low: np.ndarray
    act_high: np.ndarray

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        act = _ACTIVATIONS[self.activation]
        x = np.asarray(obs, dtype=np.float64).reshape(-1)
        for w, b in self.hidden:
            x = act(w @ x + b)
        w, b = self.head
        y = w @ x + b
        if self.clip_mean > 0:
            y = np.clip(y, -self.clip_mean, self.clip_mean)
        if self.squash:
            return self.act_low + 0.5 * (np.tanh(y) + 1.0) * (self.act_high - self.act_low)
        return np.clip(y, self.act_low, self.act_high)

    @property
    def obs_dim(self) -> int:
        w = self.hidden[0][0] if self.hidden else self.head[0]
        return int(w.shape[1])

    @property
    def act_dim(self) -> int:
        return int(self.head[0].shape[0])


def load_sb3_actor(path: str | Path, observation_space, action_space, spec: str = "") -> SB3Actor:
    """The actor of the SB3 model at ``path``, checked against the env's spaces."""
    name = spec or f"sb3:{path}"
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"teacher {name!r}: no such file {str(path)!r}")
    if not zipfile.is_zipfile(path):
        raise ConfigError(f"teacher {name!r}: {str(path)!r} is not a zip archive (SB3 saves models as .zip)")
    with zipfile.ZipFile(path) as zf:
        members = set(zf.namelist())
        if "policy.pth" not in members:
            raise ConfigError(f"teacher {name!r}: the archive has no policy.pth, so it is not an SB3 model")
        state = _load_weights(zf.read("policy.pth"), name)
        data = _read_data(zf.read("data")) if "data" in members else {}
    actor = _build(state, data, name, action_space)
    n_obs = int(np.prod(observation_space.shape))
    if actor.obs_dim != n_obs:
        raise ConfigError(f"teacher {name!r}: the policy takes {actor.obs_dim} observation values, the env has {n_obs}")
    n_act = int(np.prod(action_space.shape))
    if actor.act_dim != n_act:
        raise ConfigError(f"teacher {name!r}: the policy outputs {actor.act_dim} action values, the env takes {n_act}")
    return actor


def _load_weights(blob: bytes, name: str) -> dict[str, np.ndarray]:
    import torch

    try:
        state = torch.load(io.BytesIO(blob), map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises many kinds; all mean "not loadable safely"
        text = str(e).strip()
        first = text.splitlines()[0] if text else type(e).__name__
        raise ConfigError(f"teacher {name!r}: policy.pth does not load as weights only: {first}") from None
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise ConfigError(f"teacher {name!r}: policy.pth is not a state dict of tensors")
    return {str(k): v.detach().to(torch.float64).numpy() for k, v in state.items()}


def _read_data(blob: bytes) -> dict:
    """The ``data`` file as plain JSON; its cloudpickled fields stay base64 text."""
    try:
        data = json.loads(blob.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        return {}
    return data if isinstance(data, dict) else {}


def _chain(state: dict[str, np.ndarray], prefix: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """The Linear layers ``prefix.{i}.weight`` / ``.bias`` of an nn.Sequential, in order."""
    pat = re.compile(re.escape(prefix) + r"\.(\d+)\.weight$")
    idx = sorted(int(m.group(1)) for k in state if (m := pat.match(k)))
    return [_linear(state, f"{prefix}.{i}") for i in idx]


def _linear(state, prefix):
    w = state[f"{prefix}.weight"]
    return w, state.get(f"{prefix}.bias", np.zeros(w.shape[0]))


def _build(state: dict[str, np.ndarray], data: dict, name: str, action_space) -> SB3Actor:
    extractor = [k for k in state if "features_extractor" in k]
    if extractor:
        raise ConfigError(
            f"teacher {name!r}: only MLP policies are supported (the policy has a trained features "
            f"extractor: {extractor[0]})"
        )
    kwargs = data.get("policy_kwargs") if isinstance(data.get("policy_kwargs"), dict) else {}
    if any(k.startswith("actor.latent_pi.") for k in state):
        algo, default_act, squash = "sac", "ReLU", True
        hidden = _chain(state, "actor.latent_pi")
        if "actor.mu.weight" in state:
            head, clip_mean = _linear(state, "actor.mu"), 0.0
        elif "actor.mu.0.weight" in state:  # gSDE: mu followed by a Hardtanh
            head = _linear(state, "actor.mu.0")
            value = kwargs.get("clip_mean", 2.0)
            clip_mean = float(value) if isinstance(value, (int, float)) else 2.0
        else:
            raise ConfigError(f"teacher {name!r}: SAC policy without actor.mu weights")
    elif "actor.mu.0.weight" in state:
        algo, default_act, squash, clip_mean = "td3", "ReLU", True, 0.0
        layers = _chain(state, "actor.mu")
        hidden, head = layers[:-1], layers[-1]
    elif "action_net.weight" in state:
        algo, default_act, clip_mean = "ppo", "Tanh", 0.0
        squash = bool(kwargs.get("squash_output", False) is True)
        hidden = _chain(state, "mlp_extractor.shared_net") + _chain(state, "mlp_extractor.policy_net")
        head = _linear(state, "action_net")
    else:
        some = ", ".join(sorted(state)[:4])
        raise ConfigError(
            f"teacher {name!r}: not a SAC, TD3/DDPG or PPO/A2C MLP policy (state-dict keys: {some}...)"
        )
    activation = _activation(kwargs.get("activation_fn"), default_act, name)
    _check_shapes(hidden, head, name)
    low = np.asarray(action_space.low, dtype=np.float64).reshape(-1)
    high = np.asarray(action_space.high, dtype=np.float64).reshape(-1)
    if squash and not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
        raise ConfigError(f"teacher {name!r}: a squashed ({algo}) policy needs a bounded action space")
    return SB3Actor(algo, hidden, head, activation, squash, clip_mean, low, high)


def _check_shapes(hidden, head, name: str) -> None:
    layers = hidden + [head]
    for (w0, _), (w1, _) in zip(layers, layers[1:]):
        if w1.shape[1] != w0.shape[0]:
            raise ConfigError(f"teacher {name!r}: layer shapes do not chain ({w0.shape} then {w1.shape})")
    for w, b in layers:
        if w.ndim != 2 or b.shape != (w.shape[0],):
            raise ConfigError(f"teacher {name!r}: a layer has weight {w.shape} and bias {b.shape}")


def _activation(value, default: str, name: str) -> str:
    """The activation's class name from ``policy_kwargs.activation_fn`` ("<class 'torch.nn....ReLU'>")."""
    if value is None:
        return default
    text = value if isinstance(value, str) else str(value)
    m = re.search(r"([A-Za-z0-9_]+)'?>?\s*$", text.strip())
    found = m.group(1) if m else text
    if found not in _ACTIVATIONS:
        known = ", ".join(sorted(_ACTIVATIONS))
        raise ConfigError(f"teacher {name!r}: activation {text!r} is not supported (known: {known})")
    return found
