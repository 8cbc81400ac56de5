"""The typed goal space of ``RunStarted`` (schema 1.6): written, read back, compared, and
absent from the logs of schema 1.5 and older, which keep working."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from event_samples import goal_space, run_started

from hacaudit.algo.registry import with_algorithm
from hacaudit.audit import audit_log
from hacaudit.config import config_for_env
from hacaudit.envs.lunar_lander import LUNAR_LANDER
from hacaudit.envs.mountain_car import MOUNTAIN_CAR
from hacaudit.events import COMPARED_FIELDS, SCHEMA_VERSION, GoalSpace, RunStarted
from hacaudit.recording import LogReader, McapRecorder
from hacaudit.runs.setup import goal_space as goal_space_of
from hacaudit.runs.setup import make_env
from hacaudit.runs.setup import run_started as run_started_of

ROOT = Path(__file__).resolve().parents[1]
OLD_LOG = ROOT / "sample_logs" / "mountaincar" / "eval.mcap"  # recorded with schema 1.5


def test_equality_is_by_value_arrays_included():
    a, b = goal_space(), goal_space()
    assert a == b and a is not b
    assert a != dataclasses.replace(a, thresholds=np.array([0.05, 0.02]))
    assert a != dataclasses.replace(a, observation_low=np.array([-1.2]))  # another shape
    assert a.differences(b) == ()
    other = dataclasses.replace(a, env_id="X-v0", thresholds=np.array([0.01, 0.02]), horizons=(10,))
    assert a.differences(other) == ("env_id", "thresholds", "horizons")
    assert set(a.differences(dataclasses.replace(a, goal_dims=(0,), reward_goals=False))) == {
        "goal_dims", "reward_goals"}
    assert set(COMPARED_FIELDS) <= {f.name for f in dataclasses.fields(GoalSpace)}
    with pytest.raises(TypeError):
        hash(a)


def test_a_goal_space_survives_the_log(tmp_path):
    gs = goal_space()
    path = tmp_path / "a.mcap"
    with McapRecorder(path) as rec:
        rec.emit(run_started(goal_space=gs))
    got = LogReader(path).metadata
    assert isinstance(got.goal_space, GoalSpace) and got.goal_space == gs
    assert np.isinf(got.goal_space.terminal_low[1])  # unbounded sides survive
    assert got.schema_version == SCHEMA_VERSION == "1.6"
    table = LogReader(path).table(RunStarted)
    row = table.column("goal_space").to_pylist()[0]
    assert row["thresholds"] == [0.05, 0.01] and row["goal_dim_names"] == ["position", "velocity"]
    assert row["horizons"] == [20] and row["reward_goals"] is True


def test_a_run_without_a_goal_space_reads_as_none(tmp_path):
    path = tmp_path / "a.mcap"
    with McapRecorder(path) as rec:
        rec.emit(run_started())
    assert LogReader(path).metadata.goal_space is None
    assert LogReader(path).table(RunStarted).column("goal_space").to_pylist() == [None]


def test_logs_of_schema_1_5_keep_working():
    """A sample log recorded before the goal space: read, and audited with H from its config."""
    reader = LogReader(OLD_LOG)
    assert reader.schema_version == "1.5" and reader.metadata.goal_space is None
    r = audit_log(OLD_LOG)
    assert r.meta.H == 20 and r.meta.H_source == "config"
    assert r.meta.goal_space["source"] == "inferred" and r.meta.goal_space["thresholds"] == [0.05, 0.05]
    assert r.meta.episodes == 100 and r.meta.corrections == ()  # hacaudit's own claims hold


@pytest.mark.parametrize("spec, algo, reward_goals", [
    (MOUNTAIN_CAR, "hac-general", True),
    (MOUNTAIN_CAR, "hac", False),
    (LUNAR_LANDER, "hac-general", True),
])
def test_the_trainer_states_its_goal_space(spec, algo, reward_goals):
    cfg = with_algorithm(config_for_env(spec), algo)
    env = make_env(cfg)
    gs = goal_space_of(cfg, env)
    assert gs.env_id == cfg.env.env_id and gs.goal_dims == tuple(cfg.env.goal_dims)
    np.testing.assert_array_equal(gs.thresholds, cfg.env.thresholds)
    assert gs.horizons == (cfg.hac.H,) and gs.H == cfg.hac.H and gs.reward_goals is reward_goals
    assert len(gs.goal_dim_names) == len(gs.goal_dims) and gs.rest_dims == tuple(cfg.env.rest_dims)
    np.testing.assert_array_equal(gs.observation_low, env.observation_space.low)
    run = run_started_of(cfg, "eval", env)
    assert run.goal_space == gs and run.goal_dims == gs.goal_dims
