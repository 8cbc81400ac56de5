"""Write and read back EnvStep events through the recording layer; print events/s.

    python benchmarks/bench_recording.py [--steps 200000] [--keep out.mcap]

Write: McapRecorder.emit for every step (LunarLander-sized arrays: state 8, action 2,
goal state 8) with an EpisodeSummary (and so a flush) every 500 steps.
Read: LogReader.events() (decoded dataclasses), LogReader.messages() (protobuf
messages only), and the baseline, mcap's own reader on the same file:
make_reader(...).iter_messages(log_time_order=False), bare and with the protobuf
parse of each message. Ratios are against the bare mcap iteration.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from mcap.reader import make_reader

try:
    import hacaudit  # noqa: F401
except ImportError:  # run from a checkout that is not pip-installed
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hacaudit.events import Actor, EnvStep, EpisodeSummary, Mode, RunStarted
from hacaudit.recording import LogReader, McapRecorder
from hacaudit.recording.schema import MESSAGE_CLASSES

EPISODE = 500


def make_steps(n: int, seed: int = 0) -> list[EnvStep]:
    rng = np.random.default_rng(seed)
    # float32 like gymnasium observations and actions; goals are float64
    states = rng.standard_normal((n + 1, 8)).astype(np.float32)
    actions = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
    goals = rng.standard_normal((n, 8))
    actors = (Actor.AGENT, Actor.TEACHER, Actor.RANDOM)
    return [
        EnvStep(
            step=i,
            episode=i // EPISODE,
            t=i % EPISODE,
            state=states[i],
            action=actions[i],
            reward=float(states[i, 0]),
            next_state=states[i + 1],
            terminated=False,
            truncated=(i % EPISODE) == EPISODE - 1,
            actor=actors[i % 3],
            goal_index=(i % EPISODE) // 40,
            goal_state=goals[i],
            goal_reward=0.5,
        )
        for i in range(n)
    ]


def run(n: int, path: Path) -> None:
    steps = make_steps(n)
    run_started = RunStarted(
        step=0,
        kind="train",
        config_json="{}",
        seed=0,
        versions={},
        wall_time_unix=time.time(),
        env_id="LunarLander-v3",
        goal_dims=tuple(range(8)),
        thresholds=np.full(8, 0.1),
    )

    t0 = time.perf_counter()
    with McapRecorder(path, overwrite=True) as rec:
        rec.emit(run_started)
        for ev in steps:
            rec.emit(ev)
            if ev.t == EPISODE - 1:
                rec.emit(
                    EpisodeSummary(
                        ev.step,
                        ev.episode,
                        Mode.TRAIN,
                        0.0,
                        EPISODE,
                        13,
                        5,
                        EPISODE,
                        0,
                        0,
                        False,
                        True,
                    )
                )
    t_write = time.perf_counter() - t0
    size = path.stat().st_size

    reader = LogReader(path)
    t0 = time.perf_counter()
    count_events = sum(1 for _ in reader.events("/env/step"))
    t_events = time.perf_counter() - t0

    t0 = time.perf_counter()
    count_msgs = sum(1 for _ in reader.messages("/env/step"))
    t_msgs = time.perf_counter() - t0

    t0 = time.perf_counter()
    with open(path, "rb") as f:
        count_bare = sum(
            1 for _ in make_reader(f).iter_messages(topics=["/env/step"], log_time_order=False)
        )
    t_bare = time.perf_counter() - t0

    parse = MESSAGE_CLASSES[EnvStep].FromString
    t0 = time.perf_counter()
    with open(path, "rb") as f:
        count_bare_pb = 0
        for _, _, m in make_reader(f).iter_messages(topics=["/env/step"], log_time_order=False):
            parse(m.data)
            count_bare_pb += 1
    t_bare_pb = time.perf_counter() - t0

    assert count_events == count_msgs == count_bare == count_bare_pb == n, (
        count_events,
        count_msgs,
        count_bare,
        count_bare_pb,
    )
    bare = n / t_bare
    print(f"{n} EnvStep events, file {size / 1e6:.1f} MB ({size / n:.0f} B/step)")
    print(f"write   McapRecorder.emit            {n / t_write:>10,.0f} events/s")
    print(f"read    mcap iter_messages (bare)    {bare:>10,.0f} msgs/s   (baseline)")
    print(
        f"read    mcap + protobuf parse        {n / t_bare_pb:>10,.0f} msgs/s   "
        f"x{n / t_bare_pb / bare:.2f}"
    )
    print(
        f"read    LogReader.messages()         {n / t_msgs:>10,.0f} msgs/s   "
        f"x{n / t_msgs / bare:.2f}"
    )
    print(
        f"read    LogReader.events()           {n / t_events:>10,.0f} events/s "
        f"x{n / t_events / bare:.2f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200_000)
    parser.add_argument("--keep", type=Path, default=None, help="write the log here and keep it")
    args = parser.parse_args()
    if args.keep is not None:
        run(args.steps, args.keep)
        return
    with tempfile.TemporaryDirectory() as tmp:
        run(args.steps, Path(tmp) / "bench.mcap")


if __name__ == "__main__":
    main()
