"""The algorithms hacaudit trains, one line each: name, trainer, teacher rule.

Two words, two meanings:

* an **algorithm name** (``hac-general-teacher``, ``hac-general``, ``hac``) is what a
  user picks for a run or a sweep and what learning curves are labelled with: a
  trainer plus a teacher rule;
* ``TrainConfig.algo`` names the **trainer** a config trains with (``hac-general``
  or ``hac``); config files and logs hold it. Whether a teacher helps is the
  config's own ``teacher`` field, which the teacher rule sets.

The algorithms of the paper's Figure 5, and one variant:

* ``hac-general-teacher``: HAC-General with Teacher (the teacher of the config, or
  the env's heuristic when the config has none), the paper's: the agent does not
  clone the teacher (``bc_weight`` 0 at both levels);
* ``hac-general-teacher+bc``: the same, and each level also clones the teacher
  (``hac.top.bc_weight``, ``hac.bottom.bc_weight``: at least one above 0). The
  LunarLander and Pendulum defaults are this variant;
* ``hac-general``: HAC-General without a teacher;
* ``hac``: the original HAC baseline (never a teacher).

A config's algorithm is read from it (:func:`algorithm_name`), so a run that clones
the teacher is never labelled as the paper's algorithm.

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
CLONE = "clone"  #: cloning the teacher at some level (a bc_weight above 0)
NO_CLONE = "no clone"  #: no cloning: both bc_weights 0
ANY = "any"  #: cloning does not apply (no teacher to clone)


@dataclass(frozen=True)
class Algorithm:
    """One algorithm a run can train with."""

    name: str  #: the user-facing name
    trainer: str  #: its value of ``TrainConfig.algo``
    trainer_class: str  #: "module:Class" of the trainer (a HACGeneral or a subclass)
    teacher: str  #: the teacher rule: TEACHER or NO_TEACHER
    folder_tag: str  #: the middle of a default run folder's name: runs/<env>-<tag>-s<seed>-<time>
    cloning: str = ANY  #: CLONE, NO_CLONE or ANY


REGISTRY: tuple[Algorithm, ...] = (
    Algorithm("hac-general-teacher", "hac-general", "hacaudit.algo.hac_general:HACGeneral", TEACHER, "teacher",
              NO_CLONE),
    Algorithm("hac-general-teacher+bc", "hac-general", "hacaudit.algo.hac_general:HACGeneral", TEACHER,
              "teacher-bc", CLONE),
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


def clones(cfg: TrainConfig) -> bool:
    """Whether ``cfg`` clones the teacher at some level."""
    return cfg.hac.top.bc_weight > 0 or cfg.hac.bottom.bc_weight > 0


def with_algorithm(cfg: TrainConfig, name: str) -> TrainConfig:
    """``cfg`` set up for the algorithm ``name``: its trainer, a teacher by its rule, no
    cloning where the algorithm does not clone (the bc weights of a cloning algorithm are
    the config's own: :func:`check_algorithm` says when it has none), and none of the
    goal-picker's plan terms for the HAC baseline, which has none (an env's defaults may
    turn one on)."""
    from hacaudit.config import TOP_LEVEL_TERMS

    a = by_name(name)
    teacher = "none"
    if a.teacher == TEACHER:
        teacher = cfg.teacher if cfg.teacher != "none" else "heuristic"
    top, bottom = cfg.hac.top, cfg.hac.bottom
    if a.cloning == NO_CLONE:
        top, bottom = replace(top, bc_weight=0.0), replace(bottom, bc_weight=0.0)
    if a.trainer == "hac":
        top = replace(top, **{term: 0.0 for term in TOP_LEVEL_TERMS})
    return replace(cfg, algo=a.trainer, teacher=teacher, hac=replace(cfg.hac, top=top, bottom=bottom))


def check_algorithm(cfg: TrainConfig, name: str) -> None:
    """A ConfigError when ``cfg`` (its settings applied) does not train the algorithm ``name``."""
    got = algorithm_name(cfg)
    if got != name:
        why = " (it sets no bc_weight above 0)" if by_name(name).cloning == CLONE else ""
        raise ConfigError(f"algorithm {name}: the config trains {got}{why}")


def algorithm_of(cfg: TrainConfig) -> Algorithm:
    """The algorithm ``cfg`` trains with: its trainer, with a teacher or without."""
    candidates = [a for a in REGISTRY if a.trainer == cfg.algo]
    if not candidates:
        raise ConfigError(f"no algorithm trains with algo {cfg.algo!r}: use one of {', '.join(trainers())}")
    rule = TEACHER if cfg.teacher_enabled else NO_TEACHER
    cloning = CLONE if clones(cfg) else NO_CLONE
    matching = [a for a in candidates if a.teacher == rule] or candidates
    return next((a for a in matching if a.cloning in (cloning, ANY)), matching[0])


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
