"""Configs saved by older versions of hacaudit (in logs and checkpoints), read as the runs
that saved them ran.

A key added to a config later is missing from what older runs saved. Where the new key's
default would describe those runs wrongly, a step here fills in what they did; the
default of a new run stays the config's own.
"""

from __future__ import annotations

from typing import Any

from hacaudit.envs.registry import builtin


def as_saved(data: Any) -> Any:
    """Saved config data (as loaded from JSON) with each missing key a run of its time had."""
    return _without_confirmations(_with_terminal_box(data))


def _with_terminal_box(data: Any) -> Any:
    """A config saved before ``env.terminal_low/high`` and ``env.rest_dims`` existed
    (checkpoints, logs): a built-in env with the built-in goal dims takes the built-in
    terminal box and rest dims, as a new run would."""
    env = data.get("env") if isinstance(data, dict) else None
    if not isinstance(env, dict) or {"terminal_low", "terminal_high", "rest_dims"} & set(env):
        return data
    known = builtin(env.get("env_id", ""))
    base = known.spec if known is not None else None
    if base is not None and tuple(env.get("goal_dims", ())) == base.goal_dims:
        env = {**env, "terminal_low": list(base.terminal_low), "terminal_high": list(base.terminal_high),
               "rest_dims": list(base.rest_dims)}
        return {**data, "env": env}
    return data


def _without_confirmations(data: Any) -> Any:
    """A config saved before ``eval.confirm_episodes`` existed (checkpoints, logs) is of a run
    that stopped without confirming: it reads as 0, so the config says what the run did and a
    resumed run goes on as it began (a new run's default is 100)."""
    ev = data.get("eval") if isinstance(data, dict) else None
    if not isinstance(ev, dict) or "confirm_episodes" in ev:
        return data
    return {**data, "eval": {**ev, "confirm_episodes": 0}}
