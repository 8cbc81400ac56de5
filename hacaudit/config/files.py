"""Config files: TOML (or JSON) in, TOML out, both as ``hacaudit config show`` writes them."""

from __future__ import annotations

import ast
import dataclasses
import functools
import inspect
import json
import math
import re
import textwrap
import typing
from pathlib import Path
from typing import Any

from hacaudit.config.data import from_dict, merge_tables, to_dict
from hacaudit.config.train import TrainConfig, with_env_defaults
from hacaudit.envs.registry import builtin, canonical_id
from hacaudit.envs.spec import EnvSpec
from hacaudit.errors import ConfigError


def config_from_data(data: Any) -> TrainConfig:
    """A TrainConfig from nested tables (a parsed TOML or JSON config file).

    Every key is optional: what the data leaves out keeps its default. The env
    table starts from the built-in spec of its ``env_id`` when there is one (so
    ``[env] env_id = "LunarLander-v3"`` alone is the built-in LunarLander), else
    from an empty goal space that is derived when the env is made. When
    ``goal_dims`` picks some of a built-in spec's dims, that spec's bounds and
    thresholds of those dims are kept. A built-in env's defaults apply
    under the data (the file's own keys win); a file without ``[env]`` is a run of
    MountainCarContinuous-v0 and takes its defaults. Tables merge key by key, ``env_kwargs``
    included. Unknown keys and wrong types raise a ConfigError naming the key.
    """
    if not isinstance(data, dict):
        raise ConfigError(f"a config must be a table of keys, not {type(data).__name__}")
    base = to_dict(TrainConfig())
    env = data.get("env")
    if isinstance(env, dict):
        base["env"] = _env_base(env)
    base = with_env_defaults(base)
    return from_dict(TrainConfig, merge_tables(base, data))


def _env_base(table: dict) -> dict:
    """The env table a config file's ``[env]`` starts from (see :func:`config_from_data`)."""
    env_id = table.get("env_id")
    entry = table.get("entry_point") or ""
    if env_id is None and not entry:
        return to_dict(TrainConfig().env)
    if not isinstance(env_id, (str, type(None))) or not isinstance(entry, str):
        return to_dict(TrainConfig().env)  # from_dict names the wrong type
    env_id = canonical_id(env_id) if env_id else entry
    known = None if entry else builtin(env_id)
    if known is None:
        return to_dict(EnvSpec(env_id=env_id, entry_point=entry))
    base = to_dict(known.spec)
    dims = table.get("goal_dims")
    if isinstance(dims, list) and dims != base["goal_dims"]:
        index = {d: i for i, d in enumerate(base["goal_dims"])}
        keep = all(isinstance(d, int) and d in index for d in dims)
        for key in ("goal_low", "goal_high", "thresholds", "end_goal", "terminal_low", "terminal_high"):
            if key in table or not base.get(key):
                continue
            base[key] = [base[key][index[d]] for d in dims] if keep else ([] if key != "end_goal" else None)
        if "rest_dims" not in table and base.get("rest_dims"):  # positions in the goal: remap
            at_rest = [base["goal_dims"][i] for i in base["rest_dims"]]
            base["rest_dims"] = sorted(dims.index(g) for g in at_rest if keep and g in dims)
    return base


def load_config_file(path: str | Path) -> TrainConfig:
    """The TrainConfig of a TOML (or ``.json``) config file; errors name the file and the key."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file {path} does not exist")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"config file {path} cannot be read: {e}") from None
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise ConfigError(f"{path}: not valid JSON: {e}") from None
    else:
        tomllib = _tomllib()
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise ConfigError(f"{path}: not valid TOML: {str(e).splitlines()[0]}") from None
    try:
        return config_from_data(data)
    except ConfigError as e:
        raise ConfigError(f"{path}: {e}") from None


def _tomllib():
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    return tomllib


# ---- writing TOML ----------------------------------------------------------------------


def to_toml(cfg: Any, header: str = "", comments: bool = True) -> str:
    """``cfg`` as a TOML config file that :func:`config_from_data` reads back to an equal config.

    Tables become ``[a.b]`` sections, free dicts (``env_kwargs``) inline tables,
    infinities the strings "inf" / "-inf" (as in the JSON form); None values are
    left out. With ``comments``, each key gets the first line of its field's doc.
    """
    lines = [f"# {line}".rstrip() for line in header.splitlines()] if header else []
    _emit(lines, to_dict(cfg), type(cfg), [], comments)
    return "\n".join(lines).strip("\n") + "\n"


def _emit(lines: list[str], data: dict, cls: type, path: list[str], comments: bool) -> None:
    hints = typing.get_type_hints(cls)
    docs = _field_docs(cls) if comments else {}
    tables = [k for k in data if dataclasses.is_dataclass(hints.get(k))]
    if path:
        if lines:
            lines.append("")
        lines.append(f"[{'.'.join(_toml_key(p) for p in path)}]")
    for k, v in data.items():
        if k in tables:
            continue
        if comments and docs.get(k):
            lines.append(f"# {docs[k]}")
        if v is None:
            lines.append(f"# {_toml_key(k)} is not set")
            continue
        lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
    for k in tables:
        _emit(lines, data[k], hints[k], path + [k], comments)


def _toml_key(key: str) -> str:
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else _toml_string(key)


def _toml_string(s: str) -> str:
    out = []
    for ch in s:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ch == "\n":
            out.append("\\n")
        elif ch == "\t":
            out.append("\\t")
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return _toml_string("inf" if v > 0 else "-inf")
        return repr(v)
    if isinstance(v, str):
        return _toml_string(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        items = [f"{_toml_key(str(k))} = {_toml_value(x)}" for k, x in v.items() if x is not None]
        return "{ " + ", ".join(items) + " }" if items else "{}"
    if v is None:
        raise ConfigError("TOML has no null value")
    raise ConfigError(f"cannot write {type(v).__name__} as TOML")


@functools.cache
def _field_docs(cls: type) -> dict[str, str]:
    """First line of each field's attribute docstring (the string after its annotation)."""
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    except (OSError, TypeError, SyntaxError):
        return {}
    body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
    docs = {}
    for node, nxt in zip(body, body[1:]):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                and isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant)
                and isinstance(nxt.value.value, str)):
            docs[node.target.id] = " ".join(nxt.value.value.split("\n\n")[0].split())
    return docs
