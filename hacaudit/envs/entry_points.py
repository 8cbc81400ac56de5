"""``module:attribute`` strings, as used for env factories and teachers."""

from __future__ import annotations

import importlib
import os
import sys
from typing import Any

from hacaudit.errors import ConfigError


def load_object(spec: str, what: str) -> Any:
    """The object that ``spec`` ("module:attribute", attribute may be dotted) names.

    The current directory is importable, as with ``python -m``: a user's
    ``my_envs.py`` beside the config file is found when hacaudit runs from there.
    Errors are one-line :class:`ConfigError` naming ``what`` and the spec.
    """
    module_name, sep, attr = spec.partition(":")
    if not sep or not module_name or not attr:
        raise ConfigError(f"{what} {spec!r} must look like module:attribute")
    cwd = os.getcwd()
    if cwd not in sys.path and "" not in sys.path:
        sys.path.append(cwd)
    try:
        module = importlib.import_module(module_name)
    except ImportError as e:
        raise ConfigError(f"{what} {spec!r}: cannot import module {module_name!r} ({e})") from None
    except Exception as e:  # the module itself raised while importing
        raise ConfigError(
            f"{what} {spec!r}: importing {module_name!r} failed: {type(e).__name__}: {_first_line(e)}"
        ) from None
    obj: Any = module
    for part in attr.split("."):
        obj = getattr(obj, part, None)
        if obj is None:
            raise ConfigError(f"{what} {spec!r}: module {module_name!r} has no {attr!r}")
    return obj


def _first_line(e: BaseException) -> str:
    text = str(e).strip()
    return text.splitlines()[0] if text else ""
