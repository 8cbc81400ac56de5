"""The built-in envs, one line each, and the spec an env id or ``--env`` argument names.

Each module of :data:`BUILTIN_MODULES` declares ``ENV``, a
:class:`~hacaudit.envs.builtin.BuiltinEnv` with everything hacaudit knows about that
env: its spec, aliases, training defaults, heuristic teacher and pictures. Config,
teachers and viewer look an env up here (:func:`builtin`) and nowhere else.
"""

from __future__ import annotations

import importlib

from hacaudit.envs.builtin import BuiltinEnv
from hacaudit.envs.spec import EnvSpec
from hacaudit.errors import ConfigError

BUILTIN_MODULES: tuple[str, ...] = (
    "hacaudit.envs.mountain_car",
    "hacaudit.envs.lunar_lander",
    "hacaudit.envs.pendulum",
)


def _load() -> tuple[dict[str, BuiltinEnv], dict[str, str]]:
    envs: dict[str, BuiltinEnv] = {}
    aliases: dict[str, str] = {}
    for name in BUILTIN_MODULES:
        env = importlib.import_module(name).ENV
        if env.env_id in envs or env.env_id in aliases:
            raise ConfigError(f"built-in env {env.env_id!r} ({name}) is declared twice")
        envs[env.env_id] = env
        aliases.update((a, env.env_id) for a in env.aliases)
    return envs, aliases


BUILTIN, ALIASES = _load()
"""Built-in envs by their gymnasium id; other ids that name one, to that id."""


def canonical_id(env_id: str) -> str:
    """The id of the built-in env that ``env_id`` is an alias of, else ``env_id`` itself.

    >>> canonical_id("LunarLanderContinuous-v3"), canonical_id("CartPole-v1")
    ('LunarLander-v3', 'CartPole-v1')
    """
    return ALIASES.get(env_id, env_id)


def builtin(env_id: str) -> BuiltinEnv | None:
    """The built-in env that ``env_id`` (or an alias of it) names, else None."""
    return BUILTIN.get(canonical_id(env_id))


def builtin_spec(env_id: str) -> EnvSpec:
    """The built-in spec of ``env_id``, or a ConfigError that lists the known ones."""
    env = builtin(env_id)
    if env is None:
        known = ", ".join(sorted(BUILTIN))
        raise ConfigError(f"unknown env {env_id!r}: built-in envs are {known}")
    return env.spec


def spec_for(env_id: str) -> EnvSpec:
    """The built-in spec of ``env_id``, else a spec whose goal space is derived when the env is made."""
    env = builtin(env_id)
    return env.spec if env is not None else EnvSpec(env_id=env_id)


def spec_from_arg(arg: str) -> EnvSpec:
    """The spec an ``--env`` argument names: an env id, or a ``module:factory`` of your own.

    ``module:Name-v0`` is also how gymnasium names an env that ``module`` registers on
    import, so a string with a colon is read two ways, in this order: gymnasium's
    registry (import ``module``, then look ``Name-v0`` up), then a factory (the
    attribute ``factory`` of ``module``, called as an env's ``entry_point``). When
    neither reading works, the :class:`ConfigError` says why for both.
    """
    arg = arg.strip()
    module_name, sep, rest = arg.partition(":")
    if not sep:
        return spec_for(arg)
    registry_why = _registered(module_name, rest)
    if registry_why is None:
        return EnvSpec(env_id=arg)
    from hacaudit.envs.entry_points import load_object

    try:
        factory = load_object(arg, "env factory")
    except ConfigError as e:
        factory_why = str(e)
    else:
        if callable(factory):
            return EnvSpec(env_id=arg, entry_point=arg)
        factory_why = f"env factory {arg!r} is not callable"
    raise ConfigError(f"env {arg!r} is neither a gymnasium env ({registry_why}) "
                      f"nor a module:factory ({factory_why})")


def _registered(module_name: str, env_id: str) -> str | None:
    """``None`` when importing ``module_name`` registers ``env_id`` with gymnasium, else why not."""
    import gymnasium

    if not module_name or not env_id:
        return "an id looks like module:Name-v0"
    try:
        importlib.import_module(module_name)
    except Exception as e:  # ImportError, or the module raised while importing
        return f"cannot import module {module_name!r}: {type(e).__name__}"
    try:
        gymnasium.spec(env_id)
    except gymnasium.error.Error:
        return f"module {module_name!r} registers no env {env_id!r}"
    return None
