import dataclasses
import math
from pathlib import Path

import pytest

from hacaudit.config import HACConfig, LearnerConfig, TrainConfig
from hacaudit.config.data import from_dict, to_dict
from hacaudit.envs.registry import builtin_spec
from hacaudit.envs.spec import with_overrides
from hacaudit.errors import ConfigError


def test_config_round_trips_through_json():
    cfg = TrainConfig(seed=3, max_wall_s=math.inf)
    again = TrainConfig.from_json(cfg.to_json())
    assert again == cfg


def test_unknown_key_is_named():
    data = to_dict(TrainConfig())
    data["hac"]["horizon"] = 5
    with pytest.raises(ConfigError, match="hac.horizon"):
        from_dict(TrainConfig, data)


def test_wrong_type_is_named():
    data = to_dict(TrainConfig())
    data["hac"]["H"] = "twenty"
    with pytest.raises(ConfigError, match="hac.H"):
        from_dict(TrainConfig, data)


@pytest.mark.parametrize(
    "make",
    [
        lambda: HACConfig(H=0),
        lambda: HACConfig(teacher_prob=1.5),
        lambda: LearnerConfig(algo="ppo"),
        lambda: LearnerConfig(gamma=2.0),
        lambda: TrainConfig(max_env_steps=0),
    ],
)
def test_impossible_values_are_refused(make):
    with pytest.raises(ConfigError):
        make()


def test_unknown_env_lists_the_known_ones():
    with pytest.raises(ConfigError, match="MountainCarContinuous-v0"):
        builtin_spec("CartPole-v1")


def test_env_spec_checks_lengths():
    with pytest.raises(ConfigError, match="thresholds"):
        with_overrides(builtin_spec("MountainCarContinuous-v0"), thresholds=(0.1,))


def test_configs_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        TrainConfig().seed = 1  # type: ignore[misc]


def test_settings_override_nested_fields():
    from hacaudit.config import with_settings

    cfg = with_settings(TrainConfig(), ["hac.H=10", "hac.top.hidden=[32,32]", "teacher=none"])
    assert cfg.hac.H == 10 and cfg.hac.top.hidden == (32, 32) and cfg.teacher == "none"


@pytest.mark.parametrize("bad, match", [("hac.horizon=3", "hac.horizon"), ("hac.H=x", "hac.H"), ("noequals", "key.path=value")])
def test_bad_settings_name_the_problem(bad, match):
    from hacaudit.config import with_settings

    with pytest.raises(ConfigError, match=match):
        with_settings(TrainConfig(), [bad])


# ---- files saved while the config was five modules (hacaudit/config_*.py) ----------------
ROOT = Path(__file__).resolve().parents[1]
SAVED_LOGS = sorted([*(ROOT / "sample_logs").rglob("*.mcap"), *(ROOT / "tests" / "golden").rglob("*.mcap")])
SAVED_CHECKPOINTS = sorted((ROOT / "sample_logs").rglob("checkpoint.pt"))


@pytest.mark.parametrize("path", SAVED_LOGS, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_a_log_written_before_the_config_package_loads(path):
    """The sample and golden logs were written when the config lived in hacaudit/config.py and
    hacaudit/config_eval.py: a log holds its config as JSON of its fields, naming no module."""
    from hacaudit.config import EvalConfig
    from hacaudit.recording import LogReader

    text = LogReader(path).metadata.config_json
    assert text and "hacaudit.config" not in text
    cfg = TrainConfig.from_json(text)
    assert isinstance(cfg.eval, EvalConfig) and TrainConfig.from_json(cfg.to_json()) == cfg


@pytest.mark.parametrize("path", SAVED_CHECKPOINTS, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_a_checkpoint_written_before_the_config_package_loads(path):
    """A checkpoint's pickle names only torch's and collections' classes (its config is JSON),
    so the move of the config's modules leaves every checkpoint loadable."""
    import pickletools
    import zipfile

    from hacaudit.persist.checkpoint import load_checkpoint

    with zipfile.ZipFile(path) as z:
        pickles = [z.read(n) for n in z.namelist() if n.endswith("data.pkl")]
    assert pickles
    named = {arg.split()[0] for data in pickles for op, arg, _ in pickletools.genops(data)
             if op.name in ("GLOBAL", "INST")}
    assert "torch._utils" in named and named <= {"torch", "torch._utils", "collections"}, named
    from hacaudit.recording import LogReader

    cfg, _ = load_checkpoint(path)
    assert cfg.to_json() == TrainConfig.from_json(LogReader(path.parent / "eval.mcap").metadata.config_json).to_json()
