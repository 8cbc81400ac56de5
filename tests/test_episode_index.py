"""Reading some episodes through the log's index, and copying a log's first events chunk by chunk.

Logs written now carry an episode index (``hacaudit.episodes`` metadata); logs that
predate it (made here by closing without it) are read linearly. Either way the messages of the chosen episodes
must be exactly those a full scan finds.
"""

from __future__ import annotations

import itertools
import json
import random
from pathlib import Path

import pytest
from cli_helpers import invoke, one_line_error
from mcap.reader import make_reader
from samples import MOUNTAINCAR

from hacaudit.errors import LogError
from hacaudit.recording import LogReader, McapRecorder

TRAIN = MOUNTAINCAR / "train.mcap"
EVAL = MOUNTAINCAR / "eval.mcap"


def rewrite(src: Path, out: Path, chunk_size: int = 1024 * 1024) -> Path:
    """The same events, written by today's recorder (so with an episode index)."""
    with McapRecorder(out, overwrite=True, chunk_size=chunk_size) as rec:
        for e in LogReader(src).events():
            rec.emit(e)
    return out


def raw(reader: LogReader, **kw) -> list[tuple[str, bytes]]:
    return [(t, m.SerializeToString()) for t, m in reader.messages(**kw)]


def linear(path: Path, episodes) -> list[tuple[str, bytes]]:
    r = LogReader(path)
    r._index = None  # as a log without an index is read
    return raw(r, episodes=episodes)


@pytest.fixture(scope="module", params=["train", "eval"])
def indexed(request, tmp_path_factory):
    src = TRAIN if request.param == "train" else EVAL
    return rewrite(src, tmp_path_factory.mktemp("idx") / f"{request.param}.mcap")


def test_selected_episodes_read_through_the_index_equal_a_full_scan(indexed):
    reader = LogReader(indexed)
    idx = reader.episode_index()
    assert idx is not None and len(idx.chunk_start) > 10
    eps = list(idx.episodes)
    rng = random.Random(0)
    for sel in [{eps[0]}, {eps[1], eps[2]}, set(eps[-2:]), set(rng.sample(eps, 7))]:
        got = raw(reader, episodes=sel)
        assert got == linear(indexed, sel)
        assert {t for t, _ in got} >= {"/run", "/env/step", "/episode"}
        # and only a few of the chunks were read
        assert len(idx.chunks_of(frozenset(sel))) < len(idx.chunk_start) // 3


def test_the_index_names_every_complete_episode(indexed):
    reader = LogReader(indexed)
    assert reader.episode_numbers() == [m.episode for _, m in reader.messages("/episode")]


def old_style(src: Path, out: Path, monkeypatch) -> Path:
    """The same events as a log written before the episode index existed (none at close)."""
    import hacaudit.recording.writer as writer

    with monkeypatch.context() as m:
        real = writer.McapRecorder.close

        def close_without_index(self):
            self._run_channel = None  # close() then writes no episode index
            real(self)

        m.setattr(writer.McapRecorder, "close", close_without_index)
        rewrite(src, out)
    return out


def test_old_logs_have_no_index_and_give_the_same_selection(tmp_path, monkeypatch):
    old = LogReader(old_style(EVAL, tmp_path / "old.mcap", monkeypatch))
    assert old.episode_index() is None
    new = LogReader(rewrite(EVAL, tmp_path / "eval.mcap"))
    assert new.episode_index() is not None
    def steps(r):  # RunStarted is re-encoded by the rewrite (its map's order): leave it out
        return [x for x in raw(r, episodes={3, 4}) if x[0] != "/run"]

    assert steps(old) == steps(new) and len(steps(old)) > 100


def test_messages_of_no_episode_are_left_out_of_a_selection(indexed):
    topics = {t for t, _ in raw(LogReader(indexed), episodes={0})}
    assert "/eval" not in topics and "/train/metrics" not in topics and "/run" in topics


# --------------------------------------------------------------------------- copying a prefix
@pytest.mark.parametrize("chunk_size", [1024 * 1024, 2000])
def test_copying_the_first_events_equals_them_wherever_the_count_falls(tmp_path, chunk_size):
    src = rewrite(TRAIN, tmp_path / "src.mcap", chunk_size=chunk_size)
    total = sum(1 for _ in LogReader(src).messages())
    for n in (1, 2, 57, 1000, total - 1, total):
        out = tmp_path / f"keep{n}.mcap"
        rec = McapRecorder(out, overwrite=True, keep_from=(src, n))
        rec.close()
        assert rec.messages == n
        assert raw(LogReader(out)) == list(itertools.islice(raw(LogReader(src)), n))
        with open(out, "rb") as f:  # what other MCAP tools see: a valid summary
            reader = make_reader(f, validate_crcs=True)
            assert reader.get_summary().statistics.message_count == n
            assert sum(1 for _ in reader.iter_messages()) == n
        copied = LogReader(out)
        if copied.episode_index() is not None:  # the index covers the copied episodes
            assert copied.episode_numbers() == [m.episode for _, m in copied.messages("/episode")]


def test_events_written_after_a_copy_follow_it(tmp_path):
    src = rewrite(TRAIN, tmp_path / "src.mcap")
    events = list(LogReader(src).events())
    n = 3000
    rec = McapRecorder(tmp_path / "out.mcap", keep_from=(src, n))
    for e in events[n:]:
        rec.emit(e)
    rec.close()
    assert raw(LogReader(tmp_path / "out.mcap")) == raw(LogReader(src))
    assert LogReader(tmp_path / "out.mcap").episode_numbers() == LogReader(src).episode_numbers()


def test_a_killed_source_is_copied_up_to_its_last_whole_chunk(tmp_path):
    src = rewrite(TRAIN, tmp_path / "src.mcap")
    data = src.read_bytes()
    killed = tmp_path / "killed.mcap"
    killed.write_bytes(data[: len(data) * 2 // 3])
    readable = sum(1 for _ in LogReader(killed).messages())
    rec = McapRecorder(tmp_path / "out.mcap", keep_from=(killed, readable))
    rec.close()
    assert raw(LogReader(tmp_path / "out.mcap")) == raw(LogReader(killed))
    with pytest.raises(LogError, match="fewer than"):
        McapRecorder(tmp_path / "more.mcap", keep_from=(killed, readable + 1))


def test_a_log_killed_anywhere_is_copied_with_every_message_a_reader_finds(tmp_path):
    """Cut at 40 places, some of them between a whole chunk and the end of its message
    indexes (where the copy once counted only the channels whose index was whole, and
    refused to continue the log)."""
    src = rewrite(TRAIN, tmp_path / "src.mcap", chunk_size=64 * 1024)
    data = src.read_bytes()
    killed, out = tmp_path / "killed.mcap", tmp_path / "out.mcap"
    for i in range(1, 41):
        killed.write_bytes(data[: len(data) * i // 41])
        readable = sum(1 for _ in LogReader(killed).messages())
        McapRecorder(out, overwrite=True, keep_from=(killed, readable)).close()
        assert raw(LogReader(out)) == raw(LogReader(killed)), f"cut at {i}/41"


# --------------------------------------------------------------------------- commands
def test_view_and_report_outside_the_log_exit_2_naming_its_range(tmp_path):
    out = tmp_path / "x.rrd"
    r = invoke("view", EVAL, "--episodes", "500-510", "--save", out)
    assert r.exit_code == 2 and one_line_error(r) and "episodes 0-99" in r.stderr
    assert not out.exists()
    r = invoke("report", EVAL, "--episodes", "500-510")
    assert r.exit_code == 2 and one_line_error(r) and "episodes 0-99" in r.stderr


def test_report_of_some_episodes(indexed):
    r = invoke("report", indexed, "--episodes", "0-4", "--format", "json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["meta"]["episodes"] == 5
    full = json.loads(invoke("report", indexed, "--format", "json").stdout)
    assert full["meta"]["episodes"] > 5


def test_without_a_writer_that_can_continue_the_events_are_re_encoded(tmp_path, monkeypatch):
    from hacaudit.recording import prefix

    src = rewrite(TRAIN, tmp_path / "src.mcap")
    monkeypatch.setattr(prefix, "can_continue", lambda writer: False)  # a future mcap
    rec = McapRecorder(tmp_path / "out.mcap", keep_from=(src, 2000))
    rec.close()
    got = [x for x in raw(LogReader(tmp_path / "out.mcap")) if x[0] != "/run"]
    assert got == [x for x in itertools.islice(raw(LogReader(src)), 2000) if x[0] != "/run"]
    with pytest.raises(LogError, match="fewer than"):
        McapRecorder(tmp_path / "more.mcap", keep_from=(src, 10**9))
