"""hacaudit train --config FILE and hacaudit config show ENV."""

from __future__ import annotations

from pathlib import Path

import pytest
from cli_helpers import invoke, one_line_error
from typer.testing import CliRunner

from hacaudit.config import TrainConfig, config_for_env
from hacaudit.config.files import config_from_data, load_config_file, to_toml
from hacaudit.envs.lunar_lander import LUNAR_LANDER
from hacaudit.envs.pendulum import PENDULUM
from hacaudit.envs.registry import BUILTIN
from hacaudit.persist.checkpoint import load_checkpoint

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = {"MountainCarContinuous-v0": "mountaincar.toml", "LunarLander-v3": "lunarlander.toml",
            "Pendulum-v1": "pendulum.toml"}


@pytest.mark.parametrize("env_id", sorted(BUILTIN))
def test_config_show_round_trips(env_id, tmp_path):
    r = invoke("config", "show", env_id)
    assert r.exit_code == 0, r.output
    assert r.stdout.startswith("# hacaudit training config for")
    assert config_from_data(tomllib.loads(r.stdout)) == config_for_env(BUILTIN[env_id].spec)
    path = tmp_path / "run.toml"
    path.write_text(r.stdout)
    assert load_config_file(path) == config_for_env(BUILTIN[env_id].spec)


def test_config_show_without_an_env_is_the_default_run():
    r = invoke("config", "show", "--no-comments")
    assert r.exit_code == 0
    assert "#" not in r.stdout.split("\n", 3)[3]
    assert config_from_data(tomllib.loads(r.stdout)) == config_for_env(TrainConfig().env)


@pytest.mark.parametrize("env_id", sorted(EXAMPLES))
def test_the_examples_are_the_built_in_configs(env_id):
    path = ROOT / "examples" / EXAMPLES[env_id]
    assert load_config_file(path) == config_for_env(BUILTIN[env_id].spec), (
        f"regenerate: hacaudit config show {env_id} > examples/{EXAMPLES[env_id]}")


def test_toml_writer_handles_odd_values():
    import dataclasses

    spec = dataclasses.replace(PENDULUM, env_kwargs={"g": 9.81, "name with space": 'q"uote\\\n', "n": None},
                               goal_low=(float("-inf"), -1.0, -8.0))
    cfg = TrainConfig(env=spec, max_wall_s=12.5)
    text = to_toml(cfg)
    data = tomllib.loads(text)
    assert data["env"]["env_kwargs"] == {"g": 9.81, "name with space": 'q"uote\\\n'}  # None has no TOML form
    again = config_from_data(data)
    assert again.env.goal_low[0] == float("-inf") and again.max_wall_s == 12.5


def test_a_file_needs_only_what_differs():
    cfg = config_from_data({"env": {"env_id": "LunarLanderContinuous-v3", "env_kwargs": {"enable_wind": True}},
                            "hac": {"H": 30, "top": {"hidden": [32, 32]}}})
    assert cfg.env.goal_low == LUNAR_LANDER.goal_low  # the built-in spec, by its alias
    assert cfg.env.env_kwargs == {"continuous": True, "enable_wind": True}  # merged key by key
    assert cfg.hac.H == 30 and cfg.hac.top.hidden == (32, 32)
    assert cfg.hac.top.batch_size == TrainConfig().hac.top.batch_size


def test_a_subset_of_built_in_goal_dims_keeps_their_bounds():
    cfg = config_from_data({"env": {"env_id": "LunarLander-v3", "goal_dims": [0, 1, 4]}})
    assert cfg.env.goal_low == (-1.0, -0.2, -1.5) and cfg.env.thresholds == (0.2, 0.1, 0.3)
    assert cfg.env.rest_dims == ()  # LunarLander's velocities (dims 2, 3, 5) are not goal dims here
    assert config_from_data({"env": {"env_id": "LunarLander-v3", "goal_dims": [5, 0, 3]}}).env.rest_dims == (0, 2)
    assert cfg.env.end_goal == (0.0, 0.0, 0.0)
    cfg = config_from_data({"env": {"env_id": "Pendulum-v1", "goal_dims": [0, 1], "thresholds": [0.1, 0.1]}})
    assert cfg.env.goal_high == (1.5, 1.5) and cfg.env.thresholds == (0.1, 0.1)


def test_an_unknown_env_starts_with_an_empty_goal_space():
    cfg = config_from_data({"env": {"env_id": "BipedalWalker-v3"}})
    assert cfg.env.goal_dims == () and not cfg.env.complete


@pytest.mark.parametrize("text, words", [
    ("[hac]\nhorizon = 5\n", "unknown config key 'hac.horizon'"),
    ("[hac.top]\nhidden = 64\n", "config key 'hac.top.hidden' must be a list"),
    ("seed = 'zero'\n", "config key 'seed' must be an integer"),
    ("[eval]\nstop_when_solved = 1\n", "config key 'eval.stop_when_solved' must be true or false"),
    ("eval = 5\n", "eval: expected a table"),
    ("[envv]\nenv_id = 'x'\n", "unknown config key 'envv'"),
    ("[env]\nenv_id = 'Pendulum-v1'\nthresholds = [0.1]\n", "thresholds has 1 values, goal_dims has 3"),
    ("[hac]\nH = 0\n", "H must be positive"),
    ("seed = \n", "not valid TOML"),
])
def test_bad_files_name_the_file_and_the_key(tmp_path, text, words):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    r = invoke("train", "--config", path, "--out", tmp_path / "run", "-q")
    assert r.exit_code == 2, r.output
    assert one_line_error(r), r.stderr
    assert str(path) in r.stderr and words in r.stderr, r.stderr
    assert not (tmp_path / "run").exists()


def test_a_missing_file_is_a_usage_error(tmp_path):
    r = invoke("train", "--config", tmp_path / "nope.toml", "-q")
    assert r.exit_code == 2 and one_line_error(r) and "does not exist" in r.stderr


def test_command_line_options_override_the_file(tmp_path):
    path = tmp_path / "run.toml"
    path.write_text("seed = 5\nteacher = 'none'\nmax_env_steps = 999\n"
                    "[hac]\nH = 10\nsubgoal_penalty = -7.0\n[eval]\nepisodes = 1\n")
    r = invoke("train", "--config", path, "--seed", 7, "--steps", 40, "--set", "hac.H=12",
               "--out", tmp_path / "run", "-q", "--no-log")
    assert r.exit_code == 0, r.output
    cfg, _ = load_checkpoint(tmp_path / "run" / "checkpoint.pt")
    assert cfg.seed == 7 and cfg.max_env_steps == 40 and cfg.hac.H == 12  # the options win
    assert cfg.teacher == "none" and cfg.hac.subgoal_penalty == -7.0  # the file where none was given
    assert cfg.eval.episodes == 1 and cfg.torch_threads == 1


def test_an_env_without_a_built_in_spec_is_derived_on_the_command_line(tmp_path):
    r = invoke("train", "--env", "Pendulum-v0-nope", "-q", "--out", tmp_path / "run")
    assert r.exit_code == 2 and one_line_error(r) and "Pendulum-v0-nope" in r.stderr
    r = invoke("config", "show", "BipedalWalker-v3", "--no-comments")
    assert r.exit_code == 0, r.output
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("warning:")
    cfg = config_from_data(tomllib.loads(r.stdout))
    assert cfg.env.complete and len(cfg.env.goal_dims) == 24 and cfg.teacher == "none"


def test_a_config_saved_before_the_terminal_box_takes_the_built_in_one():
    """Checkpoints and logs written before env.terminal_low/high existed plan like new runs."""
    import json

    from hacaudit.config import TrainConfig

    data = json.loads(TrainConfig().to_json())
    for key in ("terminal_low", "terminal_high", "rest_dims"):
        del data["env"][key]
    cfg = TrainConfig.from_json(json.dumps(data))
    assert cfg.env.terminal_low == (0.45, -0.07) and cfg.env.terminal_high == (0.5, 0.07)
    assert cfg.env.rest_dims == (1,)
    data["env"].update(goal_dims=[0], goal_low=[-1.2], goal_high=[0.5], thresholds=[0.05],
                       end_goal=[0.48])
    assert TrainConfig.from_json(json.dumps(data)).env.terminal_low == ()  # other goal dims: none
