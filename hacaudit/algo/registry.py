"""The algorithms hacaudit trains, one line each: name, trainer, teacher rule.

Two words, two meanings:

* an **algorithm name** (``hac-general-teacher``, ``hac-general``, ``hac``) is what a
  user picks for a run or a sweep and what learning curves are labelled with: a
  trainer plus a teacher rule;
* ``TrainConfig.algo`` names the **trainer** a config trains with (``hac-general``
  or ``hac``); config files and logs hold it. Whether a teacher helps is the
  config's own ``teacher`` field, which the teacher rule sets.

The algorithms of the paper's Figure 5:

* ``hac-general-teacher``: HAC-General with Teacher (the teacher of the config, or
  the env's heuristic when the config has none);
* ``hac-general``: HAC-General without a teacher;
* ``hac``: the original HAC baseline (never a teacher).

A trainer is named as ``"module:Class"`` and loaded only when a run is built, so
that reading this table (the config does, to check ``TrainConfig.algo``) loads no
torch. The trainer class names the agent it trains in its ``agent_class``.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

from hacaudit.errors import ConfigError

if TYPE_CHECKING:
    from hacaudit.config import TrainConfig

TEACHER = "teacher"  #: the config's teacher, or the env's heuristic when the config has none
NO_TEACHER = "none"  #: never a teacher


@dataclass(frozen=True)
class Algorithm:
    """One algorithm a run can train with."""

    name: str  #: the user-facing name
    trainer: str  #: its value of ``TrainConfig.algo``
    trainer_class: str  #: "module:Class" of the trainer (a HACGeneral or a subclass)
    teacher: str  #: the teacher rule: TEACHER or NO_TEACHER
    folder_tag: str  #: the middle of a default run folder's name: runs/<env>-<tag>-s<seed>-<time>


REGISTRY: tuple[Algorithm, ...] = (
    Algorithm("hac-general-teacher", "hac-general", "hacaudit.algo.hac_general:HACGeneral", TEACHER, "teacher"),
    Algorithm("hac-general", "hac-general", "hacaudit.algo.hac_general:HACGeneral", NO_TEACHER, "noteacher"),
    Algorithm("hac", "hac", "hacaudit.algo.hac:HAC", NO_TEACHER, "hac"),
)


def names() -> tuple[str, ...]:
    """Every algorithm name, in the paper's order (the order of :data:`REGISTRY`)."""
    return tuple(a.name for a in REGISTRY)


def trainers() -> tuple[str, ...]:
    """Every value ``TrainConfig.algo`` may take."""
    return tuple(dict.fromkeys(a.trainer for a in REGISTRY))


def by_name(name: str) -> Algorithm:
    """The algorithm called ``name``; a ConfigError listing the names otherwise."""
    for a in REGISTRY:
        if a.name == name:
            return a
    raise ConfigError(f"unknown algorithm {name!r}: use one of {', '.join(names())}")


def with_algorithm(cfg: TrainConfig, name: str) -> TrainConfig:
    """``cfg`` set up for the algorithm ``name``: its trainer, and a teacher by its rule."""
    a = by_name(name)
    teacher = "none"
    if a.teacher == TEACHER:
        teacher = cfg.teacher if cfg.teacher != "none" else "heuristic"
    return replace(cfg, algo=a.trainer, teacher=teacher)


def algorithm_of(cfg: TrainConfig) -> Algorithm:
    """The algorithm ``cfg`` trains with: its trainer, with a teacher or without."""
    candidates = [a for a in REGISTRY if a.trainer == cfg.algo]
    if not candidates:
        raise ConfigError(f"no algorithm trains with algo {cfg.algo!r}: use one of {', '.join(trainers())}")
    rule = TEACHER if cfg.teacher_enabled else NO_TEACHER
    return next((a for a in candidates if a.teacher == rule), candidates[0])


def algorithm_name(cfg: TrainConfig) -> str:
    """The name of the algorithm ``cfg`` trains with."""
    return algorithm_of(cfg).name


def parse_algorithms(text: str) -> tuple[str, ...]:
    """A comma-separated list of algorithm names, checked, in the order given, without repeats."""
    chosen = tuple(dict.fromkeys(n.strip() for n in text.split(",") if n.strip()))
    if not chosen:
        raise ConfigError(f"name at least one algorithm: {', '.join(names())}")
    for n in chosen:
        by_name(n)
    return chosen


def trainer_class(cfg: TrainConfig) -> type:
    """The trainer class of ``cfg.algo`` (imported now)."""
    module, _, attr = algorithm_of(cfg).trainer_class.partition(":")
    return getattr(importlib.import_module(module), attr)
