"""Stable-Baselines3 policies as teachers, loaded without running code from the file.

``SAC.load`` / ``PPO.load`` unpickle several fields of the saved model and so run
whatever code a planted payload carries. This module never does. It opens the
``.zip`` with :mod:`zipfile` and reads two members:

* ``data``, as plain JSON. SB3 writes each field it cannot put in JSON as base64
  cloudpickle (``:serialized:``, left alone here) *beside* plain copies of its
  attributes, and those plain fields say what the policy is:
  ``policy_class.__module__`` and the class name in ``policy_class.__init__``,
  the action and observation spaces (``:type:``, ``_shape``, ``low``, ``high``,
  ``n``), ``use_sde``, and ``policy_kwargs`` (``net_arch``, ``activation_fn``,
  ``squash_output``, ``clip_mean``).
* ``policy.pth``, the policy's state dict, with ``torch.load(weights_only=True)``.

The deterministic actor is then rebuilt in numpy, as ``model.predict(obs,
deterministic=True)`` computes it:

* SAC (``stable_baselines3.sac.policies``): ``actor.latent_pi`` (empty with
  ``net_arch=[]``), then ``actor.mu``; with gSDE and ``clip_mean > 0`` (2.0 by
  default) ``actor.mu.0`` followed by a clip to +-clip_mean. Action = tanh,
  rescaled to the action box.
* TD3 and DDPG (``stable_baselines3.td3.policies``): the ``actor.mu`` chain,
  tanh, rescaled to the action box.
* PPO and A2C (``stable_baselines3.common.policies``, ``ActorCriticPolicy``):
  ``mlp_extractor.policy_net``, then ``action_net``; the Gaussian mean (also
  with gSDE), clipped to the action box, or with ``squash_output`` tanh and
  rescaled.

The activation is ``policy_kwargs.activation_fn`` (a ``torch.nn`` class name),
else SB3's default (ReLU for SAC and TD3, Tanh for PPO and A2C). Only policies
with a Box action space are teachers: a DQN, or a PPO/A2C policy over a
Discrete, MultiDiscrete or MultiBinary space, is refused, whatever its size.
The model's action box must be the env's.

**Observation normalisation.** A model trained under ``VecNormalize`` acts on
normalised observations, and the statistics are not in the ``.zip``: SB3 saves
them apart (``VecNormalize.save``, a pickle of the whole wrapper). Give them as
``sb3:MODEL.zip?vecnormalize=STATS.pkl``. That pickle is read by the restricted
unpickler of :mod:`hacaudit.teachers.vecnormalize`, which calls nothing but
numpy's array and dtype reconstruction: the VecNormalize and RunningMeanStd
objects (and the gymnasium spaces and numpy random generators the wrapper
carries) become inert records of their pickled state, any other global in the
file refuses it, and only ``obs_rms.mean``, ``obs_rms.var``, ``epsilon``,
``clip_obs`` and ``norm_obs`` are used. Observations are then normalised as
VecNormalize does: ``clip((obs - mean) / sqrt(var + epsilon), +-clip_obs)``.
Without the statistics, a model whose ``data`` shows signs of ``VecNormalize``
(a PPO/A2C ``_last_original_obs``, or a last observation, decoded by the same
unpickler with numpy arrays alone allowed, outside the observation box) loads
with one warning line saying so.

Every way the archive can be damaged (a cut file, a broken central directory, a
bad CRC, an undecompressable member, a member that is a directory, missing
members, ``data`` that is not a JSON object, weights of the wrong shape or
type) raises :class:`~hacaudit.errors.ConfigError` with one line.
stable-baselines3 itself is not needed.
"""

from __future__ import annotations

import base64
import binascii
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hacaudit.errors import ConfigError
from hacaudit.numerics import matmul
from hacaudit.teachers.sb3_archive import (
    DEFAULT_ACTIVATION,
    Description,
    describe,
    load_weights,
    read_archive,
    read_data,
)
from hacaudit.teachers.vecnormalize import (
    PICKLE_ERRORS,
    VecNormalizeStats,
    load_vecnormalize,
    restricted_loads,
)


def _erf(x):
    return np.frompyfunc(math.erf, 1, 1)(x).astype(np.float64)


_ACTIVATIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "ReLU": lambda x: np.maximum(x, 0.0),
    "Tanh": np.tanh,
    "ELU": lambda x: np.where(x > 0, x, np.expm1(np.minimum(x, 0.0))),
    "LeakyReLU": lambda x: np.where(x > 0, x, 0.01 * x),
    "SiLU": lambda x: x / (1.0 + np.exp(-x)),
    "GELU": lambda x: 0.5 * x * (1.0 + _erf(x / math.sqrt(2.0))),
    "SELU": lambda x: 1.0507009873554805 * np.where(x > 0, x, 1.6732632423543772 * np.expm1(np.minimum(x, 0.0))),
    "Softplus": lambda x: np.where(x > 20.0, x, np.log1p(np.exp(np.minimum(x, 20.0)))),
    "Sigmoid": lambda x: 1.0 / (1.0 + np.exp(-x)),
    "Identity": lambda x: x,
}

@dataclass
class SB3Actor:
    """The deterministic actor of an SB3 policy, as numpy matmuls (:func:`hacaudit.numerics.matmul`:
    the same bits on any CPU with AVX2)."""

    algo: str  #: "sac", "td3" (also DDPG) or "ppo" (also A2C)
    hidden: list[tuple[np.ndarray, np.ndarray]]  #: (W, b) of each hidden layer
    head: tuple[np.ndarray, np.ndarray]  #: (W, b) of the output layer
    activation: str
    squash: bool  #: tanh, then rescale [-1, 1] to the action box; else clip to it
    clip_mean: float  #: SAC with gSDE: the mean is clipped to +-clip_mean first (0: no clip)
    act_low: np.ndarray
    act_high: np.ndarray
    obs_mean: np.ndarray | None = None  #: VecNormalize statistics, when given
    obs_scale: np.ndarray | None = None  #: sqrt(var + epsilon)
    clip_obs: float = np.inf

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        act = _ACTIVATIONS[self.activation]
        x = np.asarray(obs, dtype=np.float64).reshape(-1)
        if self.obs_mean is not None:
            x = np.clip((x - self.obs_mean) / self.obs_scale, -self.clip_obs, self.clip_obs)
        for w, b in self.hidden:
            x = act(matmul(x, w.T) + b)
        w, b = self.head
        y = matmul(x, w.T) + b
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


def load_sb3_teacher(text: str, observation_space, action_space,
                     warn: Callable[[str], None] | None = None) -> SB3Actor:
    """The teacher ``sb3:TEXT``: ``PATH.zip``, or ``PATH.zip?vecnormalize=STATS.pkl``."""
    name = f"sb3:{text}"
    path, stats = text, None
    if "?" in text and not Path(text).is_file():
        path, _, query = text.rpartition("?")
        key, eq, value = query.partition("=")
        if key != "vecnormalize" or not eq or not value:
            raise ConfigError(f"teacher {name!r}: unknown option {query!r} (the one option is ?vecnormalize=STATS.pkl)")
        stats = value
    return load_sb3_actor(path, observation_space, action_space, spec=name, vecnormalize=stats, warn=warn)


def load_sb3_actor(path: str | Path, observation_space, action_space, spec: str = "",
                   vecnormalize: str | Path | None = None,
                   warn: Callable[[str], None] | None = None) -> SB3Actor:
    """The actor of the SB3 model at ``path``, checked against the env's spaces.

    ``vecnormalize``: the file ``VecNormalize.save`` wrote during its training,
    read with a restricted unpickler. Every problem is a one-line ConfigError.
    """
    name = spec or f"sb3:{path}"
    blobs = read_archive(Path(path), name)
    data = read_data(blobs["data"], name)
    desc = describe(data, name)
    state = load_weights(blobs["policy.pth"], name)
    actor = _build(state, desc, name)
    n_obs = int(np.prod(observation_space.shape))
    if desc.obs_shape is not None and int(np.prod(desc.obs_shape)) != n_obs:
        raise ConfigError(f"teacher {name!r}: the policy was trained on observations of shape "
                          f"{tuple(desc.obs_shape)}, the env's have {n_obs} values")
    if actor.obs_dim != n_obs:
        raise ConfigError(f"teacher {name!r}: the policy takes {actor.obs_dim} observation values, the env has {n_obs}")
    if int(np.prod(desc.act_shape)) != actor.act_dim:
        raise ConfigError(f"teacher {name!r}: policy.pth outputs {actor.act_dim} action values, its data says "
                          f"action shape {tuple(desc.act_shape)}")
    n_act = int(np.prod(action_space.shape))
    if actor.act_dim != n_act:
        raise ConfigError(f"teacher {name!r}: the policy outputs {actor.act_dim} action values, the env takes {n_act}")
    _use_action_box(actor, desc, action_space, name)
    if vecnormalize is not None:
        _apply_statistics(actor, load_vecnormalize(vecnormalize, name), n_obs, name)
    elif warn is not None and (hint := _normalisation_hint(data, desc)):
        warn(f"teacher {name!r}: {hint}, so it was probably trained under VecNormalize, whose statistics are "
             f"not in the .zip: it acts on raw observations here; give them with sb3:PATH.zip?vecnormalize=STATS.pkl")
    return actor


# --- the archive ------------------------------------------------------------------------------


def _chain(state: dict[str, np.ndarray], prefix: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """The Linear layers ``prefix.{i}.weight`` / ``.bias`` of an nn.Sequential, in order."""
    pat = re.compile(re.escape(prefix) + r"\.(\d+)\.weight$")
    idx = sorted(int(m.group(1)) for k in state if (m := pat.match(k)))
    return [_linear(state, f"{prefix}.{i}") for i in idx]


def _linear(state, prefix):
    w = state[f"{prefix}.weight"]
    return w, state.get(f"{prefix}.bias", np.zeros(w.shape[:1]))


def _build(state: dict[str, np.ndarray], desc: Description, name: str) -> SB3Actor:
    extractor = [k for k in state if "features_extractor" in k]
    if extractor:
        raise ConfigError(f"teacher {name!r}: only MLP policies are supported (the policy has a trained features "
                          f"extractor: {extractor[0]})")
    kwargs, family = desc.kwargs, desc.family
    clip_mean, squash = 0.0, True
    if family == "sac":
        hidden = _chain(state, "actor.latent_pi")
        if desc.use_sde:
            clip_mean = kwargs.get("clip_mean", 2.0)
            if isinstance(clip_mean, bool) or not isinstance(clip_mean, (int, float)) or not clip_mean >= 0:
                raise ConfigError(f"teacher {name!r}: policy_kwargs.clip_mean = {clip_mean!r} is not a number >= 0")
        mu = "actor.mu.0" if clip_mean > 0 else "actor.mu"  # gSDE: the mean layer, then a Hardtanh
        _expect(state, f"{mu}.weight", "SAC", name)
        head = _linear(state, mu)
    elif family == "td3":
        _expect(state, "actor.mu.0.weight", "TD3/DDPG", name)
        layers = _chain(state, "actor.mu")
        hidden, head = layers[:-1], layers[-1]
    else:
        _expect(state, "action_net.weight", "PPO/A2C", name)
        squash = kwargs.get("squash_output", False)
        if not isinstance(squash, bool):
            raise ConfigError(f"teacher {name!r}: policy_kwargs.squash_output = {squash!r} is not true or false")
        hidden = _chain(state, "mlp_extractor.shared_net") + _chain(state, "mlp_extractor.policy_net")
        head = _linear(state, "action_net")
    activation = _activation(kwargs.get("activation_fn"), DEFAULT_ACTIVATION[family], name)
    _check_shapes(hidden, head, name)
    _check_net_arch(kwargs.get("net_arch"), hidden, name)
    if squash and (desc.act_low is None or desc.act_high is None or
                   not (np.all(np.isfinite(desc.act_low)) and np.all(np.isfinite(desc.act_high)))):
        raise ConfigError(f"teacher {name!r}: a squashed ({family}) policy needs a bounded action box in its data")
    return SB3Actor(family, hidden, head, activation, squash, float(clip_mean),
                    np.full(head[0].shape[:1], -np.inf), np.full(head[0].shape[:1], np.inf))


def _expect(state, key: str, what: str, name: str) -> None:
    if key not in state:
        raise ConfigError(f"teacher {name!r}: policy.pth lacks {key}, which the {what} policy its data names has")


def _check_shapes(hidden, head, name: str) -> None:
    layers = hidden + [head]
    for w, b in layers:
        if w.ndim != 2 or b.shape != w.shape[:1]:
            raise ConfigError(f"teacher {name!r}: a layer has weight {w.shape} and bias {b.shape}")
        if not (np.all(np.isfinite(w)) and np.all(np.isfinite(b))):
            raise ConfigError(f"teacher {name!r}: policy.pth holds non-finite weights")
    for (w0, _), (w1, _) in zip(layers, layers[1:]):
        if w1.shape[1] != w0.shape[0]:
            raise ConfigError(f"teacher {name!r}: layer shapes do not chain ({w0.shape} then {w1.shape})")


def _check_net_arch(net_arch, hidden, name: str) -> None:
    """The hidden sizes against ``net_arch`` (a list, or a dict with ``pi``), where data gives it."""
    pi = net_arch.get("pi") if isinstance(net_arch, dict) else net_arch
    if not (isinstance(pi, list) and all(isinstance(n, int) for n in pi)):
        return  # absent (SB3's default) or an old layout: the shapes were checked above
    sizes = [int(w.shape[0]) for w, _ in hidden]
    if sizes != pi:
        raise ConfigError(f"teacher {name!r}: policy.pth has hidden layers {sizes}, its data says net_arch {pi}")


def _activation(value, default: str, name: str) -> str:
    """The activation's class name from ``policy_kwargs.activation_fn`` ("<class 'torch.nn....ReLU'>")."""
    if value is None:
        return default
    m = re.fullmatch(r"<class 'torch\.nn\.(?:modules\.\w+\.)?(\w+)'>", str(value).strip())
    if not m or m.group(1) not in _ACTIVATIONS:
        known = ", ".join(sorted(_ACTIVATIONS))
        raise ConfigError(f"teacher {name!r}: activation {str(value)[:80]!r} is not supported (known: {known})")
    return m.group(1)


def _use_action_box(actor: SB3Actor, desc: Description, action_space, name: str) -> None:
    """The model's action box (it rescales or clips to it), which must be the env's."""
    low = np.asarray(action_space.low, dtype=np.float64).reshape(-1)
    high = np.asarray(action_space.high, dtype=np.float64).reshape(-1)
    if desc.act_low is not None and desc.act_high is not None:
        if not (np.allclose(desc.act_low, low, rtol=1e-6, atol=1e-6, equal_nan=True)
                and np.allclose(desc.act_high, high, rtol=1e-6, atol=1e-6, equal_nan=True)):
            raise ConfigError(f"teacher {name!r}: the policy acts in the box {desc.act_low.tolist()} .. "
                              f"{desc.act_high.tolist()}, the env's is {low.tolist()} .. {high.tolist()}")
        low, high = desc.act_low, desc.act_high
    actor.act_low, actor.act_high = low, high


# --- VecNormalize statistics ------------------------------------------------------------------


def _apply_statistics(actor: SB3Actor, stats: VecNormalizeStats, n_obs: int, name: str) -> None:
    if stats.mean.size != n_obs:
        raise ConfigError(f"teacher {name!r}: the VecNormalize statistics are for {stats.mean.size} observation "
                          f"values, the env has {n_obs}")
    if stats.norm_obs:
        actor.obs_mean, actor.obs_scale = stats.mean, np.sqrt(stats.var + stats.epsilon)
        actor.clip_obs = stats.clip_obs


def _normalisation_hint(data: dict, desc: Description) -> str | None:
    """What in ``data`` suggests the model was trained on normalised observations, if anything.

    PPO and A2C set ``_last_original_obs`` only under VecNormalize. SAC and TD3
    always set it, so for them the last observation is decoded (numpy arrays
    only) and compared with the observation box: normalised values fall outside.
    """
    original = data.get("_last_original_obs")
    if desc.family == "ppo" and isinstance(original, dict) and original.get(":serialized:"):
        return "its data keeps the last original (unnormalised) observation"
    last = data.get("_last_obs")
    if desc.obs_low is None or desc.obs_high is None or not isinstance(last, dict):
        return None
    try:
        obs = restricted_loads(base64.b64decode(str(last.get(":serialized:", "")), validate=True), records=False)
    except (binascii.Error, *PICKLE_ERRORS):
        return None
    if not (isinstance(obs, np.ndarray) and obs.dtype.kind == "f" and obs.size
            and obs.size % desc.obs_low.size == 0):
        return None
    obs = obs.astype(np.float64).reshape(-1, desc.obs_low.size)
    span = np.where(np.isfinite(desc.obs_high - desc.obs_low), desc.obs_high - desc.obs_low, np.inf)
    outside = (obs < desc.obs_low - 1e-3 * span) | (obs > desc.obs_high + 1e-3 * span)
    return "its last observation lies outside the observation box" if outside.any() else None
