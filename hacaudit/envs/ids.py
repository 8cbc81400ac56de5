"""The built-in envs' gymnasium ids, as plain strings; this module imports nothing.

The env modules declare their specs with these ids, the config's default env is
:data:`DEFAULT`, and the command layer writes them into its help texts and examples
without loading the library (``hacaudit --help`` starts before numpy, gymnasium and the
numerics mode: see ``hacaudit_cli.flags.ENV_IDS``). The registry
(:mod:`hacaudit.envs.registry`) stays the one place that says what each id names.
"""

MOUNTAIN_CAR = "MountainCarContinuous-v0"
LUNAR_LANDER = "LunarLander-v3"
LUNAR_LANDER_ALIASES = ("LunarLanderContinuous-v3",)
"""gymnasium's older name of the continuous LunarLander (``continuous=True``)."""
PENDULUM = "Pendulum-v1"

BUILTIN = (MOUNTAIN_CAR, LUNAR_LANDER, PENDULUM)
"""Every built-in env's id, in the registry's order."""
DEFAULT = MOUNTAIN_CAR
"""The env of a run whose config or flags name none."""
