"""``--env`` on the command line: a gymnasium id (``module:Name-v0`` included) or a module:factory."""

from __future__ import annotations

import pytest
from cli_helpers import invoke, one_line_error

from hacaudit.envs.registry import spec_from_arg
from hacaudit.errors import ConfigError
from hacaudit.recording import LogReader


def test_the_registry_is_read_first():
    spec = spec_from_arg("registered_envs:PointMassReg-v0")
    assert spec.env_id == "registered_envs:PointMassReg-v0" and spec.entry_point == ""


def test_then_a_factory():
    spec = spec_from_arg("fake_envs:make_env")
    assert spec.entry_point == "fake_envs:make_env"


def test_plain_ids_are_unchanged():
    assert spec_from_arg("Pendulum-v1").env_id == "Pendulum-v1"
    assert spec_from_arg("MountainCarContinuous-v0").complete


@pytest.mark.parametrize("arg, factory_words", [
    ("fake_envs:nothing_here", "has no 'nothing_here'"),
    ("no_such_module_here:Thing-v0", "cannot import module"),
    ("fake_envs:TARGET", "is not callable"),
])
def test_an_error_names_both_readings(arg, factory_words):
    with pytest.raises(ConfigError) as e:
        spec_from_arg(arg)
    msg = str(e.value)
    assert "neither a gymnasium env" in msg and "nor a module:factory" in msg
    assert factory_words in msg and "\n" not in msg


def _train(tmp_path, env):
    out = tmp_path / "run"
    r = invoke("train", "--env", env, "--out", out, "-q", "--steps", "120", "--teacher", "none",
               "--eval-episodes", "1", "--set", "hac.warmup_steps=60",
               "--set", "hac.top.batch_size=16", "--set", "hac.bottom.batch_size=16")
    return out, r


@pytest.mark.parametrize("env", ["fake_envs:make_env", "registered_envs:PointMassReg-v0"])
def test_train_takes_either_on_the_command_line(tmp_path, env):
    out, r = _train(tmp_path, env)
    assert r.exit_code == 0, r.output
    log = LogReader(out / "train.mcap")
    assert log.metadata.env_id == env


def test_train_with_neither_is_exit_2_and_writes_nothing(tmp_path):
    out, r = _train(tmp_path, "fake_envs:nothing_here")
    assert r.exit_code == 2 and one_line_error(r)
    assert "neither a gymnasium env" in r.stderr
    assert not out.exists()


def test_config_show_takes_a_factory_as_env():
    r = invoke("config", "show", "fake_envs:make_env")
    assert r.exit_code == 0, r.output
    assert 'entry_point = "fake_envs:make_env"' in r.stdout
