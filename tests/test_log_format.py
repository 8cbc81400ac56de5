"""docs/log_format.md is the contract: it names every topic and field of the events the audit
reads, and a log written from it alone, with only ``mcap``, ``protobuf`` and
``schemas/hacaudit.proto`` (no import of hacaudit), is audited and viewed like any other."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from cli_helpers import invoke
from google.protobuf import descriptor_pb2

from hacaudit.audit import audit_log
from hacaudit.recording.schema import TOPICS

ROOT = Path(__file__).resolve().parents[1]
DOC = (ROOT / "docs" / "log_format.md").read_text(encoding="utf-8")
#: the messages whose every field the page describes (the others: named, fields in the .proto)
DESCRIBED = ("RunStarted", "GoalSpace", "GoalProposed", "Plan", "EnvStep", "GoalOutcome", "EpisodeSummary",
             "EvalResult")


def _messages() -> dict[str, list[str]]:
    fds = descriptor_pb2.FileDescriptorSet.FromString((ROOT / "schemas" / "hacaudit.binpb").read_bytes())
    (fd,) = [f for f in fds.file if f.package == "hacaudit.v1"]
    return {m.name: [f.name for f in m.field] for m in fd.message_type}


def test_the_page_names_every_topic_and_message():
    for cls, topic in TOPICS.items():
        assert f"`{topic}`" in DOC and cls.__name__ in DOC, topic
    assert set(DESCRIBED) <= set(_messages())


@pytest.mark.parametrize("message", DESCRIBED)
def test_the_page_describes_every_field(message):
    missing = [f for f in _messages()[message] if f"`{f}`" not in DOC]
    assert not missing, f"{message}: {missing}"


#: Writes a small evaluation log from the .proto alone; prints its own counts as JSON.
WRITER = r'''
import json, sys
import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.writer import Writer

fds = descriptor_pb2.FileDescriptorSet.FromString(open(sys.argv[1], "rb").read())
pool = descriptor_pool.DescriptorPool()
for f in fds.file:
    pool.Add(f)
def cls(name):
    return message_factory.GetMessageClass(pool.FindMessageTypeByName("hacaudit.v1." + name))
TOPIC = {"RunStarted": "/run", "GoalProposed": "/goal/proposed", "EnvStep": "/env/step",
         "GoalOutcome": "/goal/outcome", "EpisodeSummary": "/episode", "Plan": "/plan"}
out = open(sys.argv[2], "wb")
w = Writer(out)
w.start(profile="", library="a writer of its own")
w.add_metadata("hacaudit", {"schema_version": "1.6", "kind": "eval"})
channels = {}
for name, topic in TOPIC.items():
    sid = w.register_schema(name="hacaudit.v1." + name, encoding="protobuf", data=fds.SerializeToString())
    channels[name] = w.register_channel(topic=topic, message_encoding="protobuf", schema_id=sid)
def emit(name, **fields):
    m = cls(name)(**fields)
    t = fields.get("step", 0) * 1_000_000
    w.add_message(channel_id=channels[name], log_time=t, publish_time=t, data=m.SerializeToString())

H, thr = 3, 0.5
gs = cls("GoalSpace")(env_id="Line-v0", observation_low=[-10.0], observation_high=[10.0], goal_dims=[0],
                      goal_dim_names=["x"], thresholds=[thr], horizons=[H], reward_goals=False)
emit("RunStarted", step=0, kind="eval", config_json="{}", seed=0, env_id="Line-v0", goal_dims=[0],
     thresholds=[thr], schema_version="1.6", goal_space=gs)
step, reached, goals = 0, 0, 0
rng = np.random.default_rng(0)
for ep in range(4):
    x, t, start, gi = 0.0, 0, step, 0
    while t < 12:
        g = x + 1.0
        emit("GoalProposed", step=step, episode=ep, goal_index=gi, level=1, state=[x], goal_state=[g],
             goal_reward=float("nan"))
        t0, collected = t, 0.0
        while True:
            emit("Plan", step=step, episode=ep, mode=1, state=[x], goal_states=[x + 1.0, x + 2.0], goal_dims=1,
                 goal_rewards=[float("nan")] * 2, stop=0, end=1)
            v = float(rng.choice([0.35, 0.5]))
            emit("EnvStep", step=step, episode=ep, t=t, state=[x], action=[v], reward=-1.0, next_state=[x + v],
                 goal_index=gi, goal_state=[g], goal_reward=float("nan"), truncated=(t == 11))
            x, t, step, collected = x + v, t + 1, step + 1, collected - 1.0
            if abs(x - g) < thr or t - t0 == H or t == 12:
                break
        hit = abs(x - g) < thr
        reached, goals = reached + hit, goals + 1
        emit("GoalOutcome", step=step, episode=ep, goal_index=gi, level=1, goal_state=[g], goal_reward=float("nan"),
             reached=hit, reached_dims=[hit], reward_met=True, state_reached=[x], reward_collected=collected,
             steps_used=t - t0)
        gi += 1
    emit("EpisodeSummary", step=step, episode=ep, mode=1, episode_return=-12.0, length=12, goals=gi,
         goals_reached=0, agent_steps=12, truncated=True)
w.finish()
out.close()
assert not [m for m in sys.modules if m == "hacaudit" or m.startswith("hacaudit.")]
print(json.dumps({"goals": goals, "reached": int(reached), "steps": step}))
'''


@pytest.fixture(scope="module")
def outside_log(tmp_path_factory) -> tuple[Path, dict]:
    """The proto compiled by protoc (grpcio-tools, a dev dependency) and a log written with it."""
    d = tmp_path_factory.mktemp("outside")
    fds = d / "hacaudit.binpb"
    subprocess.run([sys.executable, "-m", "grpc_tools.protoc", f"--proto_path={ROOT / 'schemas'}",
                    "--include_imports", f"--descriptor_set_out={fds}", str(ROOT / "schemas" / "hacaudit.proto")],
                   check=True)
    (d / "writer.py").write_text(WRITER)
    log = d / "outside.mcap"
    res = subprocess.run([sys.executable, "-I", str(d / "writer.py"), str(fds), str(log)], capture_output=True,
                         text=True, cwd=d)
    assert res.returncode == 0, res.stderr
    return log, json.loads(res.stdout)


def test_a_log_written_from_the_proto_alone_is_audited(outside_log):
    log, counts = outside_log
    r = audit_log(log)
    assert r.meta.env_id == "Line-v0" and r.meta.H == 3 and r.meta.H_source == "goal space"
    assert r.meta.goal_space["source"] == "log" and r.meta.goal_space["goal_dim_names"] == ["x"]
    assert (r.reach.goals.count, r.reach.goals.total) == (counts["reached"], counts["goals"])
    assert r.meta.env_steps == counts["steps"] == 48 and r.meta.episodes == 4
    # its summaries say 0 goals reached: the audit counts them from the states and says so
    assert [c["kind"] for c in r.meta.corrections] == ["goals"]
    assert r.reliability.per_k[0].realised.n > 0
    res = invoke("report", log)
    assert res.exit_code == 0 and "EpisodeSummary.goals/goals_reached differ" in " ".join(res.stdout.split())


def test_a_log_written_from_the_proto_alone_is_viewed(outside_log, tmp_path):
    pytest.importorskip("rerun")
    log, _ = outside_log
    res = invoke("view", log, "--save", tmp_path / "x.rrd")
    assert res.exit_code == 0, res.output
    assert (tmp_path / "x.rrd").stat().st_size > 0
