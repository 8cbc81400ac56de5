"""A user's own env and teacher, given only by configuration: trained, audited, shown.

``fake_envs`` lives in this folder, not in hacaudit: the env is named by
``env.entry_point = "fake_envs:make_env"`` and the teacher by
``teacher = "fake_envs:teacher"``. Its observation space is unbounded, so the
goal space is derived (and recorded in the log).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from cli_helpers import invoke, one_line_error
from hacaudit_cli.main import app
from typer.testing import CliRunner

from hacaudit.config import TrainConfig
from hacaudit.events import Actor, EnvStep, RunStarted
from hacaudit.recording import LogReader

runner = CliRunner()

CONFIG = """
teacher = "fake_envs:teacher"
max_env_steps = 600

[env]
env_id = "PointMass-v0"
entry_point = "fake_envs:make_env"
env_kwargs = { max_steps = 50 }

[hac]
warmup_steps = 200

[hac.top]
batch_size = 32

[hac.bottom]
batch_size = 32

[eval]
episodes = 3
every_episodes = 1000

[plan]
every_train_steps = 50
"""


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    d = tmp_path_factory.mktemp("custom")
    (d / "run.toml").write_text(CONFIG)
    r = invoke("train", "--config", d / "run.toml", "--out", d / "run", "-q", "--tensorboard", d / "tb")
    return d, r


def test_trains_from_a_config_with_a_factory_env_and_a_callable_teacher(trained):
    d, r = trained
    assert r.exit_code == 0, r.output
    for name in ("train.mcap", "checkpoint.pt", "eval.mcap"):
        assert (d / "run" / name).is_file()
    steps = list(LogReader(d / "run" / "train.mcap").events(EnvStep))
    assert len(steps) == 600
    assert any(s.actor == Actor.TEACHER for s in steps)


def test_the_derived_goal_space_is_warned_about_and_logged(trained):
    d, r = trained
    warnings = [line for line in r.stderr.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1 and "PointMass-v0" in warnings[0] and "derived" in warnings[0]
    started = next(LogReader(d / "run" / "train.mcap").events(RunStarted))
    cfg = TrainConfig.from_json(started.config_json)
    assert cfg.env.entry_point == "fake_envs:make_env" and cfg.env.env_kwargs == {"max_steps": 50}
    assert cfg.env.goal_dims == (0, 1)
    low, high = np.array(cfg.env.goal_low), np.array(cfg.env.goal_high)
    assert np.all(np.isfinite(low)) and np.all(np.isfinite(high))
    # the teacher's rollout went to the target at (1, 1): the box holds it, the start, and a margin
    assert np.all(low < -0.1) and np.all(high > 1.0)
    np.testing.assert_allclose(cfg.env.thresholds, 0.05 * (high - low), rtol=0.01)
    assert tuple(started.thresholds) == cfg.env.thresholds


def test_the_run_is_audited(trained):
    d, _ = trained
    r = invoke("report", d / "run" / "eval.mcap")
    assert r.exit_code == 0, r.output
    assert "PointMass-v0" in r.stdout and "Goal-reach rate" in r.stdout
    r = invoke("report", d / "run" / "train.mcap", "--format", "json")
    assert r.exit_code == 0
    doc = json.loads(r.stdout)
    # A teacher goal is where its window ended, so it is reached, unless that state lies
    # outside the derived goal box (the untrained agent wanders off) and was clipped into it.
    assert doc["reach"]["by_proposer"]["teacher"]["share"] > 0.8


def test_the_run_is_shown_when_the_viewer_is_there(trained):
    d, _ = trained
    if "view" not in {c.name for c in app.registered_commands}:
        pytest.skip("hacaudit view is not part of this build")
    pytest.importorskip("rerun")
    r = invoke("view", d / "run" / "eval.mcap", "--save", d / "run.rrd")
    assert r.exit_code == 0, r.output
    assert (d / "run.rrd").stat().st_size > 0


def test_tensorboard_scalars_are_written(trained):
    d, _ = trained
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(d / "tb"))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    for tag in ("train/episode_return", "train/episode_length", "train/goal_reach_rate",
                "train/agent_goal_reach_rate", "train/teacher_share", "level0/critic_loss",
                "level1/actor_loss", "level1/q_mean", "eval/mean_return", "eval/reach_rate"):
        assert tag in tags, tag
    share = [e.value for e in acc.Scalars("train/teacher_share")]
    assert all(0.0 <= v <= 1.0 for v in share) and max(share) > 0
    final = acc.Scalars("eval/mean_return")[-1]
    assert final.step == 600


def test_the_starting_file_of_a_factory_env_round_trips(tmp_path):
    from hacaudit.config.files import load_config_file

    r = invoke("config", "show", "PointMass-v0", "--entry-point", "fake_envs:make_env",
               "--teacher", "fake_envs:expert")
    assert r.exit_code == 0, r.output
    assert r.stderr.startswith("warning:")
    path = tmp_path / "pm.toml"
    path.write_text(r.stdout)
    cfg = load_config_file(path)
    assert cfg.env.complete and cfg.env.entry_point == "fake_envs:make_env"
    assert cfg.teacher == "fake_envs:expert" and cfg.env.env_id == "PointMass-v0"


@pytest.mark.parametrize("teacher, words", [
    ("fake_envs:expert", None),
    ("fake_envs:Expert", None),
    ("fake_envs:wrong_size_teacher", "returned an action of shape (3,)"),
    ("fake_envs:broken_teacher", "the expert is offline"),
    ("fake_envs:no_such", "has no 'no_such'"),
    ("fake_envs_missing:teacher", "cannot import module"),
])
def test_teacher_objects_and_bad_teachers(tmp_path, teacher, words):
    from hacaudit import runs
    from hacaudit.config.files import config_from_data
    from hacaudit.errors import ConfigError

    cfg = config_from_data({"teacher": teacher, "env": {"env_id": "PM", "entry_point": "fake_envs:make_env"}})
    if words is None:
        cfg2, env, eval_env, t = runs.prepare(cfg, warn=None)
        assert t is not None and cfg2.env.complete
        assert np.asarray(t(np.zeros(2))).shape == (2,)
        return
    with pytest.raises(ConfigError, match=words.replace("(", r"\(").replace(")", r"\)")):
        runs.prepare(cfg, warn=None)


@pytest.mark.parametrize("env_table, words", [
    ('entry_point = "fake_envs:broken_env"', "no simulator licence"),
    ('entry_point = "fake_envs:discrete_env"', "must have Box observation and action spaces"),
    ('entry_point = "fake_envs:nothing_here"', "has no 'nothing_here'"),
    ('entry_point = "no_module_zz:make"', "cannot import module 'no_module_zz'"),
    ('entry_point = "fake_envs"', "must look like module:factory"),
    ('entry_point = "fake_envs:make_env"\nenv_kwargs = { wings = 2 }', "unexpected keyword argument 'wings'"),
    ('entry_point = "fake_envs:make_env"\ngoal_dims = [0, 5]', "goal_dims (0, 5) do not fit the 2-dim observation"),
])
def test_bad_envs_fail_in_one_line_and_write_nothing(tmp_path, env_table, words):
    path = tmp_path / "bad.toml"
    path.write_text(f'teacher = "none"\n[env]\nenv_id = "PM"\n{env_table}\n')
    r = invoke("train", "--config", path, "--out", tmp_path / "run", "-q")
    assert r.exit_code == 2, r.output
    assert one_line_error(r) and words in r.stderr, r.stderr
    assert not (tmp_path / "run").exists()


def test_a_nan_observation_stops_training_with_a_checkpoint_and_a_record(tmp_path):
    """A failing sensor: exit 4, one line that says what and where, the log says why."""
    from hacaudit_cli.main import app
    from typer.testing import CliRunner

    from hacaudit.events import EnvStep, RunEnded
    from hacaudit.persist.checkpoint import load_checkpoint
    from hacaudit.recording import LogReader

    cfg = tmp_path / "broken.toml"
    cfg.write_text(
        '[env]\nenv_id = "BrokenSensor"\nentry_point = "fake_envs:make_broken_env"\n'
        "goal_dims = [0, 1]\ngoal_low = [-2.0, -2.0]\ngoal_high = [2.0, 2.0]\n"
        "thresholds = [0.2, 0.2]\nreward_low = -10.0\nreward_high = 10.0\n"
    )
    out = tmp_path / "run"
    r = CliRunner().invoke(app, ["train", "--config", str(cfg), "--teacher", "fake_envs:teacher",
                                 "--steps", "500", "--out", str(out), "-q"])
    assert r.exit_code == 4, r.output
    import re

    where = re.search(r"non-finite observation at env step (\d+)", r.output)
    assert where, r.output
    assert "Traceback" not in r.output
    events = list(LogReader(out / "train.mcap").events((EnvStep, RunEnded)))
    end = events[-1]
    assert isinstance(end, RunEnded) and end.reason == "non-finite" and f"env step {where[1]}" in end.message
    steps = [e for e in events if isinstance(e, EnvStep)]
    assert len(steps) == int(where[1]) == end.step
    assert all(np.isfinite(e.next_state).all() for e in steps)  # the NaN step was not stored
    _, state = load_checkpoint(out / "checkpoint.pt")
    assert state["progress"]["stop_reason"] == "non-finite"
