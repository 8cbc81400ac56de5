"""The algorithm registry: the three names, their trainers and teacher rules, and an algorithm
variant added as one new module plus one registry line, which trains and is reported."""

from __future__ import annotations

import dataclasses

import pytest
from cli_helpers import invoke

from hacaudit.algo import registry
from hacaudit.algo.hac import HAC
from hacaudit.algo.hac_general import HACGeneral
from hacaudit.config import EvalConfig, TrainConfig
from hacaudit.errors import ConfigError

#: The whole variant: HAC-General that never acts at random (the bottom level always acts).
VARIANT_MODULE = '''
"""HAC-General without random actions."""

from hacaudit.algo.hac_general import HACGeneral


class NoRandomActions(HACGeneral):
    """HAC-General whose bottom level never takes a random action."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.random_prob = 0.0
'''

#: ... and its registry line.
VARIANT = registry.Algorithm("hac-general-norandom", "hac-general-norandom",
                             "norandom_variant:NoRandomActions", registry.NO_TEACHER, "norandom")


def test_the_paper_algorithms_and_their_rules():
    assert registry.names() == ("hac-general-teacher", "hac-general-teacher+bc", "hac-general", "hac")
    assert registry.trainers() == ("hac-general", "hac")
    base = TrainConfig(teacher="none")
    teacher = registry.with_algorithm(base, "hac-general-teacher")
    assert (teacher.algo, teacher.teacher) == ("hac-general", "heuristic")
    assert registry.with_algorithm(TrainConfig(teacher="m:f"), "hac-general-teacher").teacher == "m:f"
    assert registry.trainer_class(teacher) is HACGeneral
    hac = registry.with_algorithm(TrainConfig(), "hac")
    assert registry.trainer_class(hac) is HAC and HAC.agent_class is not HACGeneral.agent_class
    assert [registry.algorithm_name(c) for c in (teacher, base, hac)] == ["hac-general-teacher", "hac-general", "hac"]
    assert registry.parse_algorithms("hac, hac-general,hac") == ("hac", "hac-general")
    for bad in ("", "ppo"):
        with pytest.raises(ConfigError):
            registry.parse_algorithms(bad)


def test_cloning_the_teacher_is_its_own_algorithm():
    """A run that clones the teacher is never labelled as the paper's algorithm: the
    LunarLander defaults are hac-general-teacher+bc, and naming hac-general-teacher turns
    cloning off; +bc on a config with no bc weight is refused."""
    from hacaudit.config import config_for_env
    from hacaudit.envs.registry import spec_for

    lunar = config_for_env(spec_for("LunarLander-v3"))
    assert registry.algorithm_name(lunar) == "hac-general-teacher+bc"
    paper = registry.with_algorithm(lunar, "hac-general-teacher")
    assert (paper.hac.top.bc_weight, paper.hac.bottom.bc_weight) == (0.0, 0.0)
    assert paper.hac.H == lunar.hac.H and registry.algorithm_name(paper) == "hac-general-teacher"
    cloned = registry.with_algorithm(lunar, "hac-general-teacher+bc")
    assert cloned == lunar
    registry.check_algorithm(cloned, "hac-general-teacher+bc")
    mountain = registry.with_algorithm(TrainConfig(), "hac-general-teacher+bc")
    with pytest.raises(ConfigError, match="no bc_weight"):
        registry.check_algorithm(mountain, "hac-general-teacher+bc")
    # without a teacher there is nothing to clone: the name is hac-general, bc weights or not
    assert registry.algorithm_name(registry.with_algorithm(lunar, "hac-general")) == "hac-general"


def test_an_algorithm_variant_is_one_module_and_one_registry_line(tmp_path, monkeypatch):
    from hacaudit import runs
    from hacaudit.audit.results.curves import learning_curves
    from hacaudit.audit.results.runs import summarize_run
    from hacaudit.events import Actor, EnvStep
    from hacaudit.recording import LogReader

    (tmp_path / "norandom_variant.py").write_text(VARIANT_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(registry, "REGISTRY", (*registry.REGISTRY, VARIANT))

    env = dataclasses.replace(TrainConfig().env, env_kwargs={"max_episode_steps": 150})
    base = TrainConfig(env=env, seed=0, max_env_steps=300,
                       eval=EvalConfig(episodes=1, every_episodes=1, screen_episodes=1))
    cfg = registry.with_algorithm(base, "hac-general-norandom")
    assert (cfg.algo, cfg.teacher) == ("hac-general-norandom", "none")
    folder = tmp_path / "run"
    outcome = runs.train(cfg, folder, warn=None)
    assert outcome.final_eval is not None and outcome.eval_log == folder / runs.EVAL_LOG

    actors = {e.actor for e in LogReader(folder / runs.TRAIN_LOG).events(EnvStep)}
    assert actors == {Actor.AGENT}, "the variant's trainer trained (no random actions)"
    summary = summarize_run(folder)
    assert summary.finished and summary.algorithm == "hac-general-norandom"
    assert [c.algorithm for c in learning_curves([summary])[0].curves] == ["hac-general-norandom"]
    r = invoke("report", folder / runs.EVAL_LOG, "--format", "json")
    assert r.exit_code == 0, r.output
    r = invoke("report", folder / runs.TRAIN_LOG, "--format", "json")
    assert r.exit_code == 0, r.output
