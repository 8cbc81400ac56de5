"""LogReader.table: one topic as a pyarrow table, checked value by value against the events."""

from __future__ import annotations

import dataclasses
import enum

import numpy as np
import pyarrow as pa
import pytest
from samples import LUNARLANDER, MOUNTAINCAR

from hacaudit.events import EnvStep, GoalOutcome, Plan, RunStarted
from hacaudit.recording import TOPICS, LogReader

LOGS = [MOUNTAINCAR / "train.mcap", LUNARLANDER / "eval.mcap"]


def expected(value):
    """An event field as the table holds it."""
    if isinstance(value, enum.Enum):
        return value.name.lower()
    if isinstance(value, np.ndarray):
        return value.ravel().tolist()  # Plan.goal_states: flat, as in the schema
    if isinstance(value, (tuple, list)):
        return [expected(v) for v in value]
    if isinstance(value, dict):
        return sorted(value.items())
    if isinstance(value, np.generic):
        return value.item()
    return value


@pytest.mark.parametrize("path", LOGS, ids=lambda p: p.parent.name + "/" + p.name)
def test_every_topic_matches_its_events(path):
    log = LogReader(path)
    seen = 0
    for cls, topic in TOPICS.items():
        events = list(log.events(cls))
        table = log.table(topic)
        assert table.num_rows == len(events), topic
        names = {f.name for f in dataclasses.fields(cls)}
        extra = {"goal_dims"} if cls is Plan else set()  # the width of the flat goal_states
        assert set(table.column_names) == names | extra, topic
        if cls is Plan:
            assert all(row["goal_dims"] == event.goal_states.shape[1]
                       for event, row in zip(events, table.select(["goal_dims"]).to_pylist()))
        rows = table.to_pylist()
        for event, row in zip(events, rows):
            for name in names:
                got, want = row[name], expected(getattr(event, name))
                if isinstance(got, list) and got and isinstance(got[0], tuple):
                    got = sorted(got)
                if isinstance(want, float) and np.isnan(want):
                    assert np.isnan(got)
                else:
                    assert got == want, (topic, name)
        seen += len(events) > 0
    assert seen >= 5  # the logs hold most topics


def test_types_lists_and_enums():
    log = LogReader(LOGS[0])
    steps = log.table(EnvStep)
    assert steps.schema.field("state").type == pa.list_(pa.float64())
    assert steps.schema.field("step").type == pa.int64()
    assert steps.schema.field("terminated").type == pa.bool_()
    assert pa.types.is_dictionary(steps.schema.field("actor").type)
    assert set(steps.column("actor").to_pylist()) <= {"agent", "teacher", "random"}
    assert "teacher" in steps.column("actor").to_pylist()  # a training log with the teacher
    outcomes = log.table("/goal/outcome")
    assert outcomes.schema.field("reached_dims").type == pa.list_(pa.bool_())
    run = log.table(RunStarted)
    assert run.num_rows == 1 and dict(run.column("versions")[0].as_py())["hacaudit"]
    assert log.table(Plan).schema.metadata[b"hacaudit.topic"] == b"/plan"


def test_pandas_one_liner_gives_the_reach_rate():
    log = LogReader(LOGS[1])
    df = log.table(GoalOutcome).to_pandas()
    outcomes = list(log.events(GoalOutcome))
    assert df["reached"].mean() == pytest.approx(np.mean([o.reached for o in outcomes]))
    per_episode = df.groupby("episode")["reached"].mean()
    assert len(per_episode) == len({o.episode for o in outcomes})


def test_empty_and_unknown_topics():
    log = LogReader(LOGS[1])  # an evaluation: no training metrics
    empty = log.table("/train/metrics")
    assert empty.num_rows == 0 and "critic_loss" in empty.column_names
    with pytest.raises(ValueError, match="unknown topic '/nope'"):
        log.table("/nope")
