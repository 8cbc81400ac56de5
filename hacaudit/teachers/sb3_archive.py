"""What a Stable-Baselines3 ``.zip`` holds, read without running code from it.

:func:`read_archive` takes the ``data`` and ``policy.pth`` members out of the archive
(bounded sizes, every damage reported as a :class:`~hacaudit.errors.ConfigError`),
:func:`read_data` parses ``data`` as plain JSON, :func:`describe` turns its plain fields
into a :class:`Description` of the policy, and :func:`load_weights` reads the state dict
with ``torch.load(weights_only=True)``. :mod:`hacaudit.teachers.sb3` rebuilds the actor
from them.
"""

from __future__ import annotations

import io
import json
import lzma
import re
import stat
import struct
import warnings
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hacaudit.errors import ConfigError
from hacaudit.teachers.vecnormalize import first_line

# What zipfile, zlib, lzma and bz2 raise on a damaged archive: BadZipFile (also for
# a bad CRC, found when a member is read to its end), zlib.error and LZMAError from
# the decompressors, EOFError for a member cut short, OSError from bz2 and seeks,
# ValueError/struct.error/OverflowError from nonsense offsets and sizes,
# NotImplementedError for an unknown compression method, RuntimeError for an
# encrypted member, KeyError for a name in the directory that the archive lacks.
_ARCHIVE_ERRORS = (zipfile.BadZipFile, zipfile.LargeZipFile, zlib.error, lzma.LZMAError, EOFError, OSError,
                   ValueError, struct.error, OverflowError, NotImplementedError, RuntimeError, KeyError,
                   IndexError, MemoryError)
_MAX_MEMBER = 256 * 2**20  # bytes a member may declare; an MLP policy is far smaller


# policy_class.__module__ -> the family of policy, and the MLP classes of that module
_FAMILIES = {
    "stable_baselines3.sac.policies": ("sac", {"SACPolicy", "MlpPolicy"}),
    "stable_baselines3.td3.policies": ("td3", {"TD3Policy", "MlpPolicy"}),
    "stable_baselines3.common.policies": ("ppo", {"ActorCriticPolicy"}),
    "stable_baselines3.dqn.policies": ("dqn", {"DQNPolicy", "MlpPolicy"}),
}
DEFAULT_ACTIVATION = {"sac": "ReLU", "td3": "ReLU", "ppo": "Tanh"}


def read_archive(path: Path, name: str) -> dict[str, bytes]:
    """The ``data`` and ``policy.pth`` members of the zip, every damage a ConfigError."""
    where = str(path)
    try:
        if not path.is_file():
            what = "is not a file" if path.exists() else "does not exist"
            raise ConfigError(f"teacher {name!r}: no such file {where!r} (it {what})")
        try:
            path.open("rb").close()
        except OSError as e:  # is_zipfile would call an unreadable file "not a zip"
            raise ConfigError(f"teacher {name!r}: {where!r} cannot be read: {e.strerror or first_line(e)}") from None
        if not zipfile.is_zipfile(path):
            raise ConfigError(f"teacher {name!r}: {where!r} is not a zip archive (SB3 saves models as .zip)")
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
            if infos and min(i.header_offset for i in infos) != 0:
                # the last directory in a cut file can be that of policy.pth, itself a zip, found inside
                raise ConfigError(f"teacher {name!r}: {where!r} is a damaged zip archive: its directory covers "
                                  f"only a part of the file (cut short, or an archive inside another)")
            out = {}
            for member in ("data", "policy.pth"):
                found = [i for i in infos if i.filename == member]
                if not found:
                    dirs = [i for i in infos if i.filename.rstrip("/") == member]
                    what = "as a directory" if dirs else "at all"
                    raise ConfigError(f"teacher {name!r}: the archive has no {member} file ({what}), "
                                      f"so it is not an SB3 model")
                if len(found) > 1:
                    raise ConfigError(f"teacher {name!r}: the archive holds {member} {len(found)} times")
                out[member] = _read_member(zf, found[0], name)
            return out
    except ConfigError:
        raise
    except _ARCHIVE_ERRORS as e:
        raise ConfigError(f"teacher {name!r}: {where!r} is a damaged zip archive: {first_line(e)}") from None


def _read_member(zf: zipfile.ZipFile, info: zipfile.ZipInfo, name: str) -> bytes:
    kind = stat.S_IFMT(info.external_attr >> 16)
    if info.is_dir() or (kind and kind != stat.S_IFREG):
        raise ConfigError(f"teacher {name!r}: {info.filename} in the archive is not a plain file")
    if info.flag_bits & 0x1:
        raise ConfigError(f"teacher {name!r}: {info.filename} in the archive is encrypted")
    if info.file_size > _MAX_MEMBER:
        raise ConfigError(f"teacher {name!r}: {info.filename} in the archive claims {info.file_size} bytes")
    return zf.read(info)  # checks the CRC: a BadZipFile on a mismatch


def read_data(blob: bytes, name: str) -> dict:
    """The ``data`` file as plain JSON; its cloudpickled fields stay base64 text."""
    try:
        data = json.loads(blob.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise ConfigError(f"teacher {name!r}: the archive's data file is not JSON: {first_line(e)}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"teacher {name!r}: the archive's data file is not a JSON object (SB3 writes one)")
    return data


# --- what data says ---------------------------------------------------------------------------


@dataclass
class Description:
    family: str  #: "sac", "td3" or "ppo"
    use_sde: bool
    kwargs: dict
    act_shape: tuple[int, ...]
    act_low: np.ndarray | None
    act_high: np.ndarray | None
    obs_shape: tuple[int, ...] | None
    obs_low: np.ndarray | None
    obs_high: np.ndarray | None


def describe(data: dict, name: str) -> Description:
    pc = data.get("policy_class")
    module = pc.get("__module__") if isinstance(pc, dict) else None
    if not isinstance(module, str):
        raise ConfigError(f"teacher {name!r}: the archive's data names no policy class, so it is not an SB3 model")
    cls = _class_name(pc)
    family, mlp = _FAMILIES.get(module, (None, set()))
    if family is None or (cls is not None and cls not in mlp):
        raise ConfigError(f"teacher {name!r}: the policy is {module}.{cls or '?'}; supported are SB3's MLP "
                          f"policies of SAC, TD3/DDPG and PPO/A2C")
    act = data.get("action_space")
    kind = _space_kind(act)
    if kind != "Box":
        if kind is None:
            raise ConfigError(f"teacher {name!r}: the archive's data has no readable action_space")
        n = act.get("n") if kind == "Discrete" else act.get("nvec", act.get("n"))
        size = f"({n})" if isinstance(n, (int, str, list)) else ""
        raise ConfigError(f"teacher {name!r}: the policy chooses among discrete actions (its data names a "
                          f"{kind}{size} action space); a teacher must give the env's continuous Box actions")
    act_shape = _shape(act.get("_shape"))
    if act_shape is None:
        raise ConfigError(f"teacher {name!r}: the archive's action_space has no readable _shape")
    obs = data.get("observation_space")
    obs_kind = _space_kind(obs)
    if obs_kind not in (None, "Box"):
        raise ConfigError(f"teacher {name!r}: the policy observes a {obs_kind} space; an MLP teacher needs a Box")
    obs_shape = _shape(obs.get("_shape")) if obs_kind else None
    use_sde = data.get("use_sde", False)
    if not isinstance(use_sde, bool):
        raise ConfigError(f"teacher {name!r}: the archive's data has use_sde = {use_sde!r}, not true or false")
    kwargs = data.get("policy_kwargs", {})
    if not isinstance(kwargs, dict):
        raise ConfigError(f"teacher {name!r}: the archive's policy_kwargs is not an object")
    extractor = kwargs.get("features_extractor_class")
    if extractor is not None and "FlattenExtractor" not in str(extractor):
        raise ConfigError(f"teacher {name!r}: only MLP policies are supported (features extractor {extractor})")
    obs_low, obs_high = (_bound(obs, "observation_space", k, obs_shape, name) if obs_kind else None
                         for k in ("low", "high"))
    return Description(family, use_sde, kwargs, act_shape, _bound(act, "action_space", "low", act_shape, name),
                        _bound(act, "action_space", "high", act_shape, name), obs_shape, obs_low, obs_high)


def _class_name(pc: dict) -> str | None:
    """The class name in ``__init__``'s text, ``"<function SACPolicy.__init__ at 0x...>"``."""
    m = re.match(r"<function (\w+)\.__init__ at ", str(pc.get("__init__", "")))
    return m.group(1) if m else None


def _space_kind(space) -> str | None:
    """``"Box"``, ``"Discrete"``, ...: the class in ``:type:``, ``"<class 'gymnasium.spaces.box.Box'>"``."""
    if not isinstance(space, dict):
        return None
    m = re.fullmatch(r"<class '(?:gymnasium|gym)\.spaces\.\w+\.(\w+)'>", str(space.get(":type:", "")))
    return m.group(1) if m else None


def _shape(value) -> tuple[int, ...] | None:
    if isinstance(value, list) and all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in value):
        return tuple(value)
    return None


def _bound(space: dict, what: str, key: str, shape, name: str) -> np.ndarray | None:
    """A space's bound, written by SB3 as numpy's text ("[-1. -1. -8.]") or as a list; None if absent."""
    value = space.get(key)
    if shape is None or value is None:
        return None
    try:
        if isinstance(value, str):
            tokens = value.replace("[", " ").replace("]", " ").split()
            arr = np.array([float(t) for t in tokens], dtype=np.float64)
        else:
            arr = np.asarray(value, dtype=np.float64).reshape(-1)
    except (ValueError, TypeError, OverflowError):
        arr = None
    if arr is None or arr.size != int(np.prod(shape)):
        raise ConfigError(f"teacher {name!r}: the archive's {what}.{key} {str(value)[:60]!r} is not "
                          f"{int(np.prod(shape))} numbers")
    return arr


# --- the weights ------------------------------------------------------------------------------


def load_weights(blob: bytes, name: str) -> dict[str, np.ndarray]:
    import torch

    try:
        with warnings.catch_warnings():  # a deprecation warning would be a second line on stderr
            warnings.simplefilter("ignore")
            state = torch.load(io.BytesIO(blob), map_location="cpu", weights_only=True)
    except Exception as e:  # torch's unpickler and zip reader raise many kinds; all mean "not loadable safely"
        raise ConfigError(f"teacher {name!r}: policy.pth does not load as weights only: {first_line(e)}") from None
    if not isinstance(state, dict):
        raise ConfigError(f"teacher {name!r}: policy.pth is not a state dict of tensors")
    out = {}
    for k, v in state.items():
        if not isinstance(k, str) or not isinstance(v, torch.Tensor):
            raise ConfigError(f"teacher {name!r}: policy.pth is not a state dict of tensors")
        if v.layout != torch.strided or v.is_quantized or not v.dtype.is_floating_point:
            raise ConfigError(f"teacher {name!r}: policy.pth holds {k} as a {v.dtype} {v.layout} tensor, "
                              f"not plain floats")
        out[k] = v.detach().to(torch.float64).numpy()
    return out
