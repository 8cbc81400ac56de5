"""VecNormalize statistics, read from the pickle ``VecNormalize.save`` writes without running it.

SB3 saves a ``VecNormalize`` wrapper with ``pickle.dump(wrapper)``: a pickle of
the whole object, so loading it the usual way runs whatever a planted payload
says. :func:`load_vecnormalize` uses a restricted unpickler instead. Its
``find_class`` hands out real objects only for what a numpy array pickles with
(``numpy.dtype``, ``numpy.ndarray``, ``_reconstruct``, ``scalar``,
``_frombuffer``). The classes such a file also names (VecNormalize,
RunningMeanStd, the gymnasium Box spaces, numpy's random generators and seed
sequences) become inert records that keep their pickled arguments and state:
no constructor, ``__setstate__`` or import of them runs. Any other global
refuses the file. Of the result only ``obs_rms.mean``, ``obs_rms.var``,
``epsilon``, ``clip_obs`` and ``norm_obs`` are used, and checked.
"""

from __future__ import annotations

import importlib
import io
import pickle
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hacaudit.errors import ConfigError

# What a hostile or damaged pickle makes the restricted unpickler raise.
PICKLE_ERRORS = (pickle.UnpicklingError, EOFError, ValueError, TypeError, AttributeError, IndexError, KeyError,
                 struct.error, RecursionError, MemoryError, OverflowError)
_MAX_STATS = 16 * 2**20  # bytes; the statistics of an MLP's observations are a few kB


def first_line(e: BaseException) -> str:
    """The first line of an exception's text (its type's name if it has none): messages stay one line."""
    text = str(e).strip()
    return text.splitlines()[0] if text else type(e).__name__


class _Record:
    """A pickled object of an allowed class, as its pickled arguments and state; nothing of it runs."""

    kind = ""

    def __init__(self, *args, **kwargs):
        self.args, self.state = args, None

    def __setstate__(self, state):
        self.state = state


_RECORDS: dict[str, type] = {}


def _record_type(kind: str) -> type:
    if kind not in _RECORDS:
        _RECORDS[kind] = type(f"_Record_{kind}", (_Record,), {"kind": kind})
    return _RECORDS[kind]


def _numpy_function(module: str, attr: str):
    for candidate in (module.replace("numpy.core", "numpy._core"), module.replace("numpy._core", "numpy.core")):
        try:
            return getattr(importlib.import_module(candidate), attr)
        except (ImportError, AttributeError):
            continue
    raise pickle.UnpicklingError(f"numpy has no {module}.{attr}")


# The globals a numpy array pickles with: these alone are real.
_NUMPY_GLOBALS = {("numpy", "dtype"), ("numpy", "ndarray")} | {
    (f"numpy.{core}.{mod}", attr) for core in ("core", "_core")
    for mod, attr in (("multiarray", "_reconstruct"), ("multiarray", "scalar"), ("numeric", "_frombuffer"))}
# The classes a VecNormalize file holds besides arrays: they become inert records.
_RECORD_GLOBALS = {
    ("stable_baselines3.common.vec_env.vec_normalize", "VecNormalize"): "VecNormalize",
    ("stable_baselines3.common.running_mean_std", "RunningMeanStd"): "RunningMeanStd",
    **{(f"{gym}.spaces.box", "Box"): "Box" for gym in ("gymnasium", "gym")},
    **{("numpy.random._pickle", f): "rng" for f in ("__generator_ctor", "__bit_generator_ctor",
                                                     "__randomstate_ctor")},
    **{(f"numpy.random._{m.lower()}", m): "rng" for m in ("PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64")},
    ("numpy.random.bit_generator", "SeedSequence"): "rng",
    ("numpy.random.bit_generator", "__pyx_unpickle_SeedSequence"): "rng",
}


class _Refused(pickle.UnpicklingError):
    pass


class _RestrictedUnpickler(pickle.Unpickler):
    """Only numpy's array reconstruction is real; allowed classes become records; anything else refuses."""

    def __init__(self, file, records: bool):
        super().__init__(file)
        self.records = records

    def find_class(self, module, name):
        if (module, name) in _NUMPY_GLOBALS:
            return _numpy_function(module, name)
        if self.records and (module, name) in _RECORD_GLOBALS:
            return _record_type(_RECORD_GLOBALS[(module, name)])
        raise _Refused(f"it refers to {module}.{name}, which is not allowed here")

    def persistent_load(self, pid):
        raise _Refused("it holds a persistent reference")


def restricted_loads(blob: bytes, records: bool):
    return _RestrictedUnpickler(io.BytesIO(blob), records).load()


@dataclass
class VecNormalizeStats:
    """The observation statistics of a VecNormalize file."""

    mean: np.ndarray
    var: np.ndarray
    epsilon: float
    clip_obs: float
    norm_obs: bool


def load_vecnormalize(path: str | Path, name: str = "") -> VecNormalizeStats:
    """The observation statistics in the file ``VecNormalize.save`` writes, without running its code."""
    where = str(path)
    label = f"teacher {name!r}: vecnormalize file {where!r}" if name else f"vecnormalize file {where!r}"
    try:
        blob = Path(path).read_bytes() if Path(path).stat().st_size <= _MAX_STATS else None
    except OSError as e:
        raise ConfigError(f"{label} cannot be read: {e.strerror or first_line(e)}") from None
    if blob is None:
        raise ConfigError(f"{label} is larger than {_MAX_STATS} bytes")
    try:
        obj = restricted_loads(blob, records=True)
    except _Refused as e:
        raise ConfigError(f"{label} is refused: {e}") from None
    except PICKLE_ERRORS as e:
        raise ConfigError(f"{label} is not a VecNormalize pickle: {first_line(e)}") from None
    if not isinstance(obj, _Record) or obj.kind != "VecNormalize" or not isinstance(obj.state, dict):
        raise ConfigError(f"{label} does not hold a VecNormalize object")
    st = obj.state
    rms = st.get("obs_rms")
    if not (isinstance(rms, _Record) and rms.kind == "RunningMeanStd" and isinstance(rms.state, dict)):
        raise ConfigError(f"{label} has no obs_rms statistics (a Dict observation space is not supported)")
    mean, var = rms.state.get("mean"), rms.state.get("var")
    eps, clip, norm = st.get("epsilon", 1e-8), st.get("clip_obs", 10.0), st.get("norm_obs", True)
    floats = all(isinstance(a, np.ndarray) and a.dtype.kind == "f" for a in (mean, var))
    if not floats or mean.shape != var.shape or not (np.all(np.isfinite(mean)) and np.all(np.isfinite(var))) \
            or np.any(var < 0):
        raise ConfigError(f"{label}: obs_rms.mean and var are not finite float arrays of one shape (var >= 0)")
    if not all(isinstance(v, (int, float, np.floating)) and not isinstance(v, bool) for v in (eps, clip)) \
            or not (eps >= 0 and clip > 0) or not isinstance(norm, (bool, np.bool_)):
        raise ConfigError(f"{label}: epsilon {eps!r}, clip_obs {clip!r} or norm_obs {norm!r} is impossible")
    return VecNormalizeStats(mean.astype(np.float64).reshape(-1), var.astype(np.float64).reshape(-1),
                             float(eps), float(clip), bool(norm))
