"""The recording layer: schema files, McapRecorder, LogReader."""

from __future__ import annotations

import dataclasses
import importlib.util
import io
import json
import re
from pathlib import Path

import numpy as np
import pytest
from event_samples import env_step, one_of_each, run_started
from google.protobuf import descriptor_pb2, descriptor_pool
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.writer import Writer

from hacaudit import __version__
from hacaudit.errors import LogError, OutputExistsError
from hacaudit.events import (
    SCHEMA_VERSION,
    Actor,
    EnvStep,
    EpisodeSummary,
    EvalResult,
    GoalSpace,
    Mode,
    Plan,
    PlanStop,
    RunStarted,
)
from hacaudit.recording import STEP_NS, LogReader, McapRecorder, codec, iter_events
from hacaudit.recording import schema as schema_mod
from hacaudit.recording import writer as writer_mod
from hacaudit.recording.schema import EVENT_TYPES, MESSAGE_NAMES, TOPICS, schema_dir
from hacaudit.recording.writer import end_chunk

# --------------------------------------------------------------------------- helpers


def assert_same_event(got, want) -> None:
    assert type(got) is type(want)
    for f in dataclasses.fields(want):
        a, b = getattr(got, f.name), getattr(want, f.name)
        if isinstance(b, np.ndarray):
            assert isinstance(a, np.ndarray), f.name
            assert a.shape == b.shape, f.name
            if b.dtype == bool:
                assert a.dtype == bool, f.name
            else:
                assert a.dtype == np.float64, f.name  # arrays decode as float64
            np.testing.assert_array_equal(a, b, err_msg=f.name)
        else:
            assert type(a) is type(b), (f.name, type(a), type(b))
            assert a == b, f.name


def write_log(path: Path, events, **kw) -> Path:
    with McapRecorder(path, **kw) as rec:
        for ev in events:
            rec.emit(ev)
    return path


def episodes(n_episodes: int, steps_per_episode: int, seed: int = 0):
    """RunStarted, then per episode: its steps, one goal outcome and its summary."""
    rng = np.random.default_rng(seed)
    out = [run_started()]
    step = 0
    for ep in range(n_episodes):
        for t in range(steps_per_episode):
            step += 1
            out.append(env_step(step, ep, t, rng))
        out.append(
            EpisodeSummary(
                step,
                ep,
                Mode.TRAIN,
                float(ep),
                steps_per_episode,
                1,
                0,
                steps_per_episode,
                0,
                0,
                False,
                True,
            )
        )
    return out


# --------------------------------------------------------------------------- schema files

_MESSAGE_RE = re.compile(r"^message (\w+) \{(.*?)^\}", re.M | re.S)
_ENUM_RE = re.compile(r"^enum (\w+) \{(.*?)^\}", re.M | re.S)
_FIELD_RE = re.compile(r"^\s*(?:repeated\s+)?(?:map<[^>]+>|[\w.]+)\s+(\w+)\s*=\s*(\d+)\s*;", re.M)
_ENUM_VALUE_RE = re.compile(r"^\s*(\w+)\s*=\s*(-?\d+)\s*;", re.M)


def _proto_text() -> str:
    text = (schema_dir() / "hacaudit.proto").read_text()
    return re.sub(r"//[^\n]*", "", text)


def _descriptor_file() -> descriptor_pb2.FileDescriptorProto:
    fds = descriptor_pb2.FileDescriptorSet.FromString(
        (schema_dir() / "hacaudit.binpb").read_bytes()
    )
    (f,) = [f for f in fds.file if f.name == "hacaudit.proto"]
    return f


def test_proto_and_binpb_agree():
    text = _proto_text()
    fd = _descriptor_file()
    assert re.search(r"^package hacaudit\.v1;", text, re.M)
    assert fd.package == "hacaudit.v1"
    proto_msgs = {
        name: {f: int(n) for f, n in _FIELD_RE.findall(body)}
        for name, body in _MESSAGE_RE.findall(text)
    }
    desc_msgs = {m.name: {f.name: f.number for f in m.field} for m in fd.message_type}
    assert proto_msgs == desc_msgs
    proto_enums = {
        name: {v: int(n) for v, n in _ENUM_VALUE_RE.findall(body)}
        for name, body in _ENUM_RE.findall(text)
    }
    desc_enums = {e.name: {v.name: v.number for v in e.value} for e in fd.enum_type}
    assert proto_enums == desc_enums


def test_proto_matches_event_classes():
    fd = _descriptor_file()
    desc_msgs = {m.name: [f.name for f in m.field] for m in fd.message_type}
    # GoalSpace is a part of RunStarted (schema 1.6), not an event of its own
    assert sorted(desc_msgs) == sorted([cls.__name__ for cls in EVENT_TYPES] + ["GoalSpace"])
    for cls in (*EVENT_TYPES, GoalSpace):
        names = [f.name for f in dataclasses.fields(cls)]
        proto_names = [n for n in desc_msgs[cls.__name__] if not (cls is Plan and n == "goal_dims")]
        assert proto_names == names, cls.__name__
    enums = {e.name: {v.number for v in e.value} for e in fd.enum_type}
    for enum_cls in (Actor, Mode, PlanStop):
        assert enums[enum_cls.__name__] == {int(v) for v in enum_cls}


def test_binpb_is_protoc_output():
    pytest.importorskip("grpc_tools")
    spec = importlib.util.spec_from_file_location(
        "_hacaudit_schema_build", schema_dir() / "build.py"
    )
    build = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(build)
    assert build.compile_descriptor_set() == (schema_dir() / "hacaudit.binpb").read_bytes(), (
        "schemas/hacaudit.binpb is stale: run python schemas/build.py"
    )


def test_schemas_package_api():
    spec = importlib.util.spec_from_file_location(
        "hacaudit_schemas_t", schema_dir() / "__init__.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.SCHEMA_DIR == schema_dir().resolve()
    assert mod.descriptor_set_bytes() == schema_mod.schema_data()


# --------------------------------------------------------------------------- round trip


def test_round_trip_every_event_type(tmp_path):
    events = one_of_each()
    assert {type(e) for e in events} == set(EVENT_TYPES)
    path = write_log(tmp_path / "run.mcap", events)
    reader = LogReader(path)
    assert not reader.truncated and reader.stop_reason is None
    assert reader.kind == "train" and reader.schema_version == SCHEMA_VERSION
    assert reader.library == f"hacaudit {__version__}"
    assert_same_event(reader.metadata, events[0])
    got = list(reader.events())
    assert len(got) == len(events)
    for g, w in zip(got, events, strict=True):
        assert_same_event(g, w)
    assert not reader.truncated
    # messages(): topics and raw protobuf
    pairs = list(reader.messages())
    assert [t for t, _ in pairs] == [TOPICS[type(e)] for e in events]
    assert [m.DESCRIPTOR.full_name for _, m in pairs] == [MESSAGE_NAMES[type(e)] for e in events]
    for (_, m), e in zip(pairs, events, strict=True):
        assert_same_event(codec.from_message(m), e)
        assert_same_event(codec.decode(type(e), m.SerializeToString()), e)
    # iter_events convenience
    assert len(list(iter_events(path))) == len(events)


def test_topic_filter(tmp_path):
    events = one_of_each()
    path = write_log(tmp_path / "run.mcap", events)
    reader = LogReader(path)
    assert [type(e) for e in reader.events(EnvStep)] == [EnvStep]
    assert [type(e) for e in reader.events(["/plan", EvalResult])] == [Plan, Plan, EvalResult]
    assert [t for t, _ in reader.messages("/episode")] == ["/episode"]
    assert list(reader.events("/nope")) == []


@pytest.mark.parametrize("compression", ["lz4", "none"])
def test_other_compressions(tmp_path, compression):
    if compression == "lz4":
        pytest.importorskip("lz4")
    events = episodes(2, 5)
    path = write_log(tmp_path / "run.mcap", events, compression=compression)
    for g, w in zip(LogReader(path).events(), events, strict=True):
        assert_same_event(g, w)


def test_mcap_layout(tmp_path):
    """What other MCAP tools see: header, metadata, per-type schemas, times, sequences."""
    events = episodes(3, 4) + [one_of_each()[-1]]
    path = write_log(tmp_path / "run.mcap", events, chunk_size=64)
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        header = reader.get_header()
        assert header.profile == "" and header.library == f"hacaudit {__version__}"
        meta, index = list(reader.iter_metadata())
        assert meta.name == "hacaudit"
        assert meta.metadata == {"schema_version": SCHEMA_VERSION, "kind": "train"}
        # the episode index, written at close: each episode and its span of log times
        summaries = [e for e in events if isinstance(e, EpisodeSummary)]
        assert index.name == "hacaudit.episodes" and index.metadata["version"] == "1"
        assert index.metadata["episodes"] == ",".join(str(e.episode) for e in summaries)
        last = [int(v) for v in index.metadata["last_ns"].split(",")]
        assert last == [e.step * STEP_NS for e in summaries]
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == len(events)
        topics = {c.topic: c for c in summary.channels.values()}
        assert set(topics) == {"/run", "/env/step", "/episode", "/eval"}
        for cls in (RunStarted, EnvStep, EpisodeSummary, EvalResult):
            channel = topics[TOPICS[cls]]
            assert channel.message_encoding == "protobuf"
            schema = summary.schemas[channel.schema_id]
            assert schema.encoding == "protobuf" and schema.name == MESSAGE_NAMES[cls]
            assert schema.data == schema_mod.schema_data()
            # what a generic protobuf MCAP reader does: a pool from the schema data
            pool = descriptor_pool.DescriptorPool()
            for fdp in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
                pool.Add(fdp)
            assert pool.FindMessageTypeByName(schema.name).full_name == schema.name
        seqs: dict[str, list[int]] = {}
        got = []
        for _, channel, msg in reader.iter_messages(log_time_order=False):
            assert msg.log_time == msg.publish_time
            seqs.setdefault(channel.topic, []).append(msg.sequence)
            got.append((channel.topic, msg.log_time))
    assert got == [(TOPICS[type(e)], e.step * STEP_NS) for e in events]
    assert STEP_NS == 1_000_000
    for s in seqs.values():
        assert s == list(range(len(s)))


# --------------------------------------------------------------------------- killed writer


def test_killed_writer_copy_before_close(tmp_path):
    """Copy the file while the recorder is open, as a killed process would leave it."""
    path = tmp_path / "run.mcap"
    events = episodes(5, 30)
    rng = np.random.default_rng(9)
    rec = McapRecorder(path)
    for ev in events:
        rec.emit(ev)
        if isinstance(ev, EpisodeSummary) and ev.episode == 2:
            snapshot_3 = path.read_bytes()
    evaluation = one_of_each()[-1]
    rec.emit(evaluation)  # flushed too
    for t in range(10):  # an unfinished episode, still in the open chunk
        rec.emit(env_step(1000 + t, 5, t, rng))
    snapshot_5 = path.read_bytes()
    rec.close()

    for snap, n_episodes in ((snapshot_3, 3), (snapshot_5, 5)):
        cut = tmp_path / f"cut{n_episodes}.mcap"
        cut.write_bytes(snap)
        reader = LogReader(cut)
        assert reader.truncated
        got = list(reader.events())
        want = [e for e in events if getattr(e, "episode", 0) < n_episodes]
        if n_episodes == 5:
            want.append(evaluation)
        assert len(got) == len(want)
        for g, w in zip(got, want, strict=True):
            assert_same_event(g, w)
        assert reader.truncated


def test_truncated_at_many_offsets(tmp_path):
    path = tmp_path / "run.mcap"
    n_episodes = 6
    events = episodes(n_episodes, 12)
    write_log(path, events)
    data = path.read_bytes()
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    # One chunk per flush: chunk 0 holds RunStarted, chunk i holds episode i - 1.
    chunk_ends = sorted(c.chunk_start_offset + c.chunk_length for c in summary.chunk_indexes)
    assert len(chunk_ends) == n_episodes + 1
    data_end = len(data) - 8  # inside the footer / magic
    offsets = {data_end, len(data) - 1, chunk_ends[-1] + 5, chunk_ends[0], chunk_ends[0] + 1}
    for end in chunk_ends[1:]:
        offsets |= {end - 1, end, end + 1}
    rng = np.random.default_rng(3)
    offsets |= set(rng.integers(chunk_ends[0], len(data), 25).tolist())
    by_episode = {
        ep: [e for e in events if getattr(e, "episode", -1) == ep] for ep in range(n_episodes)
    }
    cut = tmp_path / "cut.mcap"
    for offset in sorted(offsets):
        cut.write_bytes(data[:offset])
        reader = LogReader(cut)
        assert reader.truncated, offset
        complete = sum(1 for end in chunk_ends[1:] if end <= offset)
        got = list(reader.events())
        want = [events[0]] + [e for ep in range(complete) for e in by_episode[ep]]
        assert len(got) == len(want), offset
        for g, w in zip(got, want, strict=True):
            assert_same_event(g, w)
        if offset < chunk_ends[-1]:
            assert reader.stop_reason, offset
    # Cut inside the first chunk: not even RunStarted is there.
    cut.write_bytes(data[: chunk_ends[0] - 1])
    with pytest.raises(LogError, match="no RunStarted"):
        LogReader(cut)


def test_truncated_before_run_metadata(tmp_path):
    path = tmp_path / "run.mcap"
    write_log(path, episodes(1, 3))
    data = path.read_bytes()
    with open(path, "rb") as f:
        records = list(StreamReader(f).records)
    header_len = 8 + 9 + len(records[0].library) + 8  # magic + header record
    for offset in (8, 12, header_len, header_len + 3):
        path.write_bytes(data[:offset])
        with pytest.raises(LogError):
            LogReader(path)


def test_end_chunk_writes_the_open_chunk():
    """end_chunk writes the open chunk out (Writer.flush), so a reader sees its messages."""
    stream = io.BytesIO()
    writer = Writer(stream)
    writer.start()
    sid = writer.register_schema("s", "jsonschema", b"{}")
    cid = writer.register_channel("/t", "json", sid)
    for i in range(3):
        writer.add_message(cid, i, b"{}", i)
    before = len(stream.getvalue())
    end_chunk(writer, stream)
    data = stream.getvalue()
    assert len(data) > before
    msgs = []
    with pytest.raises(EndOfFile):  # no footer yet
        for rec in StreamReader(io.BytesIO(data)).records:
            msgs.append(rec)
    assert sum(type(r).__name__ == "Message" for r in msgs) == 3


# --------------------------------------------------------------------------- bad input


def _assert_one_line_log_error(path) -> str:
    with pytest.raises(LogError) as info:
        LogReader(path)
    msg = str(info.value)
    assert msg and "\n" not in msg
    return msg


def test_missing_file(tmp_path):
    assert "no such log" in _assert_one_line_log_error(tmp_path / "nope.mcap")


def test_empty_file(tmp_path):
    p = tmp_path / "empty.mcap"
    p.write_bytes(b"")
    assert "empty" in _assert_one_line_log_error(p)


def test_random_bytes(tmp_path):
    p = tmp_path / "random.mcap"
    p.write_bytes(np.random.default_rng(0).bytes(4096))
    assert "not an MCAP file" in _assert_one_line_log_error(p)


def test_directory(tmp_path):
    _assert_one_line_log_error(tmp_path)


def test_other_tools_mcap(tmp_path):
    p = tmp_path / "other.mcap"
    with open(p, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="some-other-tool")
        sid = w.register_schema("Point", "jsonschema", json.dumps({"type": "object"}).encode())
        cid = w.register_channel("/env/step", "json", sid)
        for i in range(5):
            w.add_message(cid, i, json.dumps({"x": i}).encode(), i)
        w.add_metadata("other", {"a": "b"})
        w.finish()
    msg = _assert_one_line_log_error(p)
    assert "not a hacaudit log" in msg and "some-other-tool" in msg


def test_unknown_schema_major_version(tmp_path, monkeypatch):
    monkeypatch.setattr(writer_mod, "SCHEMA_VERSION", "99.0")
    p = write_log(tmp_path / "future.mcap", episodes(1, 2))
    monkeypatch.undo()
    assert "99.0" in _assert_one_line_log_error(p)


def test_same_major_newer_minor_reads(tmp_path, monkeypatch):
    monkeypatch.setattr(writer_mod, "SCHEMA_VERSION", f"{SCHEMA_VERSION.split('.')[0]}.99")
    p = write_log(tmp_path / "newer.mcap", episodes(1, 2))
    monkeypatch.undo()
    assert len(list(LogReader(p).events())) == 4


def test_foreign_channels_in_a_hacaudit_log_are_skipped(tmp_path):
    """Channels whose schema is not a hacaudit message are ignored, not misdecoded."""
    p = tmp_path / "mixed.mcap"
    events = episodes(1, 3)
    with McapRecorder(p) as rec:
        rec.emit(events[0])
        w = rec._writer
        sid = w.register_schema("Point", "jsonschema", b"{}")
        cid = w.register_channel("/env/step", "json", sid)
        w.add_message(cid, 0, b'{"x": 1}', 0)
        for ev in events[1:]:
            rec.emit(ev)
    got = list(LogReader(p).events())
    assert [type(e) for e in got] == [type(e) for e in events]


# --------------------------------------------------------------------------- recorder rules


def test_overwrite_refused_and_allowed(tmp_path):
    p = tmp_path / "deep" / "er" / "run.mcap"
    write_log(p, episodes(1, 2))  # creates parent folders
    before = p.read_bytes()
    with pytest.raises(OutputExistsError):
        McapRecorder(p)
    assert p.read_bytes() == before
    write_log(p, episodes(2, 2), overwrite=True)
    assert len(list(LogReader(p).events())) == 7
    with pytest.raises(OutputExistsError):
        McapRecorder(tmp_path)


def test_recorder_rules(tmp_path):
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="first event"):
        with McapRecorder(tmp_path / "a.mcap") as rec:
            rec.emit(env_step(1, 0, 0, rng))
    rec = McapRecorder(tmp_path / "b.mcap")
    rec.emit(run_started())
    with pytest.raises(ValueError, match="one RunStarted"):
        rec.emit(run_started())
    with pytest.raises(TypeError):
        rec.emit(object())  # type: ignore[arg-type]
    rec.emit(env_step(1, 0, 0, rng))
    rec.close()
    rec.close()  # idempotent
    assert rec.closed
    with pytest.raises(ValueError, match="closed"):
        rec.emit(env_step(2, 0, 1, rng))
    assert len(list(LogReader(tmp_path / "b.mcap").events())) == 2
    with pytest.raises(ValueError, match="compression"):
        McapRecorder(tmp_path / "c.mcap", compression="gzip")


def test_context_manager_finishes_file_on_error(tmp_path):
    p = tmp_path / "run.mcap"
    with pytest.raises(RuntimeError):
        with McapRecorder(p) as rec:
            for ev in episodes(2, 3):
                rec.emit(ev)
            raise RuntimeError("training crashed")
    reader = LogReader(p)
    assert not reader.truncated
    assert len(list(reader.events())) == 9
