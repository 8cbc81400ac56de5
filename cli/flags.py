"""The flags of ``train`` and ``sweep`` mapped onto a run's config, in one place.

The library is imported when a config is built, not when this module is imported; the
built-in envs' ids that help texts name are read from ``hacaudit/envs/ids.py`` alone.
"""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path
from types import ModuleType


def _read_env_ids() -> ModuleType:
    """:mod:`hacaudit.envs.ids` (it imports nothing), run from its file without importing
    ``hacaudit``: the library reads the numerics mode when it is first imported (so
    ``--numerics`` must be parsed before) and loads numpy, which ``--help`` must not wait for."""
    library = importlib.util.find_spec("hacaudit")
    folder = Path(next(iter(library.submodule_search_locations)))
    spec = importlib.util.spec_from_file_location("hacaudit_cli._env_ids", folder / "envs" / "ids.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


ENV_IDS = _read_env_ids()
"""The built-in envs' ids, as :mod:`hacaudit.envs.ids` declares them."""
#: What a command's docstring (its help and examples) writes as ``{name}``.
HELP_IDS = {"mountain_car": ENV_IDS.MOUNTAIN_CAR, "lunar_lander": ENV_IDS.LUNAR_LANDER,
            "pendulum": ENV_IDS.PENDULUM, "default_env": ENV_IDS.DEFAULT,
            "builtin_envs": ", ".join(ENV_IDS.BUILTIN)}


def with_env_ids(command):
    """``command`` with the ``{mountain_car}``, ``{default_env}``, ... of its docstring filled
    in from :data:`HELP_IDS`. Put it above ``@exit_codes``: typer reads the outer docstring."""
    command.__doc__ = command.__doc__.format(**HELP_IDS)
    return command


PRESET_HELP = ("Named settings of the env on top of its defaults: paper (MountainCar, LunarLander) is the "
               "paper's own setting, e.g. LunarLander at H = 40 without cloning the teacher, and no "
               "smoothness term on either; paper-code (LunarLander) is that setting with the paper "
               "code's learner and boxes too (SAC, its optimiser, 40 updates per episode); reliable-plans (MountainCar, LunarLander) names what their "
               "defaults already ask: solved only when goals 2 and 3 of the plans come true 70% and 50% "
               "of the time. Applied before --algo.")

#: Each config flag's keyword (typer's parameter name) and the TrainConfig field it sets.
FIELDS = {
    "teacher": "teacher",
    "seed": "seed",
    "steps": "max_env_steps",
    "max_wall": "max_wall_s",
    "threads": "torch_threads",
    "eval_episodes": "eval.episodes",
}


def config_from_flags(config: Path | None, env: str | None, algo: str | None = None,
                      preset: str | None = None, **flags):
    """The TrainConfig that ``--config``, ``--env``, ``--preset``, ``--algo`` and the
    ``FIELDS`` flags give.

    Without ``--config``, ``--env`` picks the built-in config of the env (its per-env
    defaults included); with it, ``--env`` replaces the file's env. The env's ``--preset``
    comes next, then ``--algo``, then every flag that was given (``None``: left as it is).
    ``--set`` is applied by the caller, last.
    """
    from hacaudit.config import TrainConfig, config_for_env, with_preset
    from hacaudit.config.files import load_config_file
    from hacaudit.envs.registry import spec_from_arg

    changes: dict = {}
    if config is not None:
        cfg = load_config_file(config)
        if env is not None:
            changes["env"] = spec_from_arg(env)
    else:
        cfg = config_for_env(spec_from_arg(env) if env is not None else TrainConfig().env)
    if preset is not None:
        cfg, changes = with_preset(dataclasses.replace(cfg, **changes), preset), {}
    if algo is not None:
        from hacaudit.algo.registry import with_algorithm

        cfg, changes = with_algorithm(dataclasses.replace(cfg, **changes), algo), {}
    for flag, value in flags.items():
        if value is None:
            continue
        field = FIELDS[flag]
        if "." in field:
            group, name = field.split(".")
            changes[group] = dataclasses.replace(getattr(cfg, group), **{name: value})
        else:
            changes[field] = value
    return dataclasses.replace(cfg, **changes) if changes else cfg
