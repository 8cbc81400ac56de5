"""The three algorithms of the paper's Figure 5, by name, as (algo, teacher) settings.

``TrainConfig.algo`` picks the trainer ("hac-general" or "hac") and the teacher is
its own switch; these names combine the two, for ``hacaudit train --algo`` and
``hacaudit sweep --algo``:

* ``hac-general-teacher``: HAC-General with Teacher (the teacher of the config, or
  the env's heuristic when the config has none);
* ``hac-general``: HAC-General without a teacher;
* ``hac``: the original HAC baseline (never a teacher).
"""

from __future__ import annotations

import dataclasses

from hacaudit.config import TrainConfig
from hacaudit.errors import ConfigError

ALGORITHMS = ("hac-general-teacher", "hac-general", "hac")


def with_algorithm(cfg: TrainConfig, name: str) -> TrainConfig:
    """``cfg`` set up for the algorithm ``name`` (one of :data:`ALGORITHMS`)."""
    if name == "hac-general-teacher":
        teacher = cfg.teacher if cfg.teacher != "none" else "heuristic"
        return dataclasses.replace(cfg, algo="hac-general", teacher=teacher)
    if name == "hac-general":
        return dataclasses.replace(cfg, algo="hac-general", teacher="none")
    if name == "hac":
        return dataclasses.replace(cfg, algo="hac", teacher="none")
    raise ConfigError(f"unknown algorithm {name!r}: use one of {', '.join(ALGORITHMS)}")


def algorithm_name(cfg: TrainConfig) -> str:
    """The name of the algorithm ``cfg`` trains with."""
    if cfg.algo == "hac":
        return "hac"
    return "hac-general-teacher" if cfg.teacher_enabled else "hac-general"


def parse_algorithms(text: str) -> tuple[str, ...]:
    """A comma-separated list of algorithm names, checked, in the order given, without repeats."""
    names = tuple(dict.fromkeys(n.strip() for n in text.split(",") if n.strip()))
    if not names:
        raise ConfigError(f"--algo needs at least one of {', '.join(ALGORITHMS)}")
    for n in names:
        if n not in ALGORITHMS:
            raise ConfigError(f"unknown algorithm {n!r}: use one of {', '.join(ALGORITHMS)}")
    return names
