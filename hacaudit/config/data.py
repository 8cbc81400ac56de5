"""Config dataclasses as plain data and back: JSON-ready dicts, checked key by key.

The walkers know nothing of hacaudit's configs: any frozen dataclass of numbers,
strings, tuples, free dicts and nested dataclasses goes through them.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any

from hacaudit.errors import ConfigError


def to_dict(obj: Any) -> Any:
    """A config as JSON-ready data (tuples become lists, inf becomes "inf")."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    if isinstance(obj, float) and math.isinf(obj):
        return "inf" if obj > 0 else "-inf"
    return obj


def from_dict(cls: type, data: Any, where: str = "") -> Any:
    """Build config dataclass ``cls`` from ``data``, naming any unknown key or wrong type."""
    if not isinstance(data, dict):
        raise ConfigError(f"{where or cls.__name__}: expected a table, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(f"unknown config key {_join(where, unknown[0])!r}")
    required = [f.name for f in dataclasses.fields(cls)
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    missing = [k for k in required if k not in data]
    if missing:
        raise ConfigError(f"config key {_join(where, missing[0])!r} is missing")
    kwargs = {k: _coerce(hints[k], v, _join(where, k)) for k, v in data.items()}
    return cls(**kwargs)


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def _coerce(tp: Any, value: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if dataclasses.is_dataclass(tp):
        return from_dict(tp, value, where)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return _coerce(inner[0], value, where)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"config key {where!r} must be a list")
        item = args[0] if args else Any
        return tuple(_coerce(item, v, where) for v in value)
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"config key {where!r} must be a table")
        return dict(value)
    if tp is float:
        if value in ("inf", "-inf"):
            return float(value)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"config key {where!r} must be a number, not {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"config key {where!r} must be an integer, not {value!r}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"config key {where!r} must be true or false, not {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"config key {where!r} must be a string, not {value!r}")
        return value
    return value


def merge_tables(base: dict, over: dict) -> dict:
    """``base`` with ``over`` merged in, key by key (tables merge, anything else is replaced).

    >>> merge_tables({"hac": {"H": 20, "top_noise": 0.1}}, {"hac": {"H": 10}})
    {'hac': {'H': 10, 'top_noise': 0.1}}
    """
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = merge_tables(out[k], v)
        else:
            out[k] = v
    return out


def positive(obj: Any, *names: str) -> None:
    """A ConfigError unless each field ``names`` of ``obj`` is above 0."""
    for name in names:
        if not getattr(obj, name) > 0:
            raise ConfigError(f"{name} must be positive, not {getattr(obj, name)}")
