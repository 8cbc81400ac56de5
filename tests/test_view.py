"""hacaudit view / eval --rerun: the Rerun recording of a log, read back and checked.

Logs are written by hand with McapRecorder (as in synth_logs.py), so every
expected value is known; recordings are saved to .rrd files and read back with
``rerun.chunk.RrdReader``. The screenshot test renders a recording with the real
viewer, headless, on the CPU (Vulkan lavapipe); without it, it is skipped with the command
that installs it (``tests/system_deps.py``), and fails under ``CI=true``.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import invoke
from system_deps import require_vulkan
from typer.testing import CliRunner

from hacaudit import runs
from hacaudit.algo.progress import TrainProgress
from hacaudit.config import TrainConfig
from hacaudit.envs.lunar_lander import LANDER
from hacaudit.envs.mountain_car import hill
from hacaudit.errors import ConfigError
from hacaudit.events import (
    Actor,
    EnvStep,
    EpisodeSummary,
    EvalResult,
    GoalOutcome,
    GoalProposed,
    Mode,
    Plan,
    PlanStop,
    RunStarted,
    SubgoalPenalty,
)
from hacaudit.persist.checkpoint import save_checkpoint
from hacaudit.recording import LogReader, McapRecorder
from hacaudit.viz import convert_log, new_recording, parse_episodes
from hacaudit.viz.send import AGENT_GOAL, MISSED, REACHED, TEACHER_GOAL, plan_colors

rr = pytest.importorskip("rerun", reason="pip install 'hacaudit[rerun]'")  # in the dev extra
from rerun.chunk import RrdReader  # noqa: E402

runner = CliRunner()
MC = "MountainCarContinuous-v0"
LL = "LunarLander-v3"
H = 5
APT = "bash scripts/install_test_deps.sh"


# --------------------------------------------------------------------------- synthetic logs
def mc_state(e: int, t: int) -> np.ndarray:
    return np.array([-0.5 + 0.02 * t * (1 + e), 0.001 * t - 0.002 * e])


def fake_state(e: int, t: int) -> np.ndarray:
    return np.array([0.1 * t, -0.05 * t + e, 7.0 + t, 0.3 * np.sin(t)])


def ll_state(e: int, t: int) -> np.ndarray:
    return np.array([0.5 - 0.04 * t, 1.2 - 0.1 * t, -0.4, -0.6, 0.15 * t - 0.3, 0.1, 0.0,
                     float(t > 8)])


def reward(e: int, t: int) -> float:
    return -0.1 * (t % 4) + 0.05 * e


def plan_goals(state: np.ndarray, gd: list[int], t: int) -> np.ndarray:
    return np.array([state[gd] + 0.1 * (k + 1) for k in range(1 + t % 3)])


def write_run(path: Path, env_id: str = MC, goal_dims=(0, 1), thresholds=(0.05, 0.05),
              state=mc_state, lengths=(12, 9), plans: bool = True, partial: int | None = None
              ) -> Path:
    """Episodes of ``lengths`` steps, goal windows of H steps: even goals reached, odd
    ones missed; goal 1 of episode 0 is the teacher's, goal 2 is a failed subgoal test.
    ``partial``: then an episode of that many steps without its end, and a cut record."""
    gd = list(goal_dims)
    thr = np.array(thresholds, dtype=float)
    cut = partial is not None
    rec = McapRecorder(path.with_suffix(".full") if cut else path, overwrite=True)
    rec.emit(RunStarted(step=0, kind="eval", config_json=json.dumps({"hac": {"H": H}}), seed=5,
                        versions={}, wall_time_unix=0.0, env_id=env_id, goal_dims=tuple(gd),
                        thresholds=thr))
    step = 0
    episodes = [(T, True) for T in lengths] + ([(partial, False)] if cut else [])
    for e, (T, finished) in enumerate(episodes):
        ret, reached_n, n_goals = 0.0, 0, 0
        for gi, t0 in enumerate(range(0, T, H)):
            t1 = min(t0 + H, T)
            who = Actor.TEACHER if (e, gi) == (0, 1) else Actor.AGENT
            reached = gi % 2 == 0
            goal = state(e, t1)[gd] + (0.0 if reached else 3.0 * thr)
            desired = -5.0
            rec.emit(GoalProposed(step + t0, e, gi, 1, state(e, t0), goal, desired, who, gi == 2))
            collected = 0.0
            for t in range(t0, t1):
                if plans:
                    gs = plan_goals(state(e, t), gd, t)
                    rec.emit(Plan(step + t, e, Mode.EVAL, state(e, t), gs, np.full(len(gs), -1.0),
                                  PlanStop.STABILISED))
                r = reward(e, t)
                collected += r
                rec.emit(EnvStep(step + t, e, t, state(e, t), np.zeros(1), r, state(e, t + 1),
                                 False, finished and t == T - 1, who, gi, goal, desired))
            rec.emit(GoalOutcome(step + t1, e, gi, 1, who, goal, desired, reached,
                                 np.full(len(gd), reached), True, state(e, t1)[gd], collected,
                                 t1 - t0))
            if gi == 2 and not reached:
                rec.emit(SubgoalPenalty(step + t1, e, gi, goal, desired, -100.0))
            ret += collected
            reached_n += reached
            n_goals += 1
        if finished:
            rec.emit(EpisodeSummary(step + T, e, Mode.EVAL, ret, T, n_goals, reached_n, T, 0, 0,
                                    False, True))
        step += T
    if not cut:
        rec.emit(EvalResult(step, len(lengths), -1.0, 0.0, 0.5, False))
        rec.close()
        return path
    rec.flush()
    data = path.with_suffix(".full").read_bytes()
    rec.close()
    path.write_bytes(data + b"\x06\x40\x00\x00\x00\x00\x00\x00\x00partial")
    return path


def goal_windows(T: int) -> list[tuple[int, int]]:
    return [(t0, min(t0 + H, T)) for t0 in range(0, T, H)]


# --------------------------------------------------------------------------- reading back
def to_rrd(log: Path, out: Path, episodes: str | None = None):
    rec = new_recording(LogReader(log).metadata, extra=episodes or "")
    rec.save(str(out))
    result = convert_log(log, rec, episodes=episodes)
    rec.flush()
    rec.disconnect()
    return result


class Rrd:
    """The temporal and static rows of each entity of a recording file."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.temporal: dict[str, list] = {}
        self.static: dict[str, dict] = {}
        for chunk in RrdReader(path).stream():
            rb = chunk.to_record_batch()
            if chunk.is_static:
                self.static.setdefault(chunk.entity_path, {}).update(
                    {k: v[-1] for k, v in rb.to_pydict().items()})
            else:
                self.temporal.setdefault(chunk.entity_path, []).append(rb)
        self.blueprints = RrdReader(path).blueprints()

    def entities(self) -> set[str]:
        return set(self.temporal)

    def n(self, entity: str) -> int:
        return sum(rb.num_rows for rb in self.temporal.get(entity, []))

    def col(self, entity: str, name: str) -> list:
        """A column of an entity's rows (component ``Archetype:field``, or a timeline), by step."""
        rows: list = []
        for rb in self.temporal[entity]:
            d = rb.to_pydict()
            rows += list(zip(d["step"], range(len(d["step"])), d[name]))
        rows.sort(key=lambda r: r[:2])
        return [r[2] for r in rows]

    def at(self, entity: str, name: str, step: int):
        steps = self.col(entity, "step")
        vals = self.col(entity, name)
        hits = [v for s, v in zip(steps, vals) if s == step]
        assert len(hits) == 1, f"{entity} has {len(hits)} rows at step {step}"
        return hits[0]


def rerun_bin() -> str:
    exe = Path(sys.executable).with_name("rerun")
    return str(exe) if exe.exists() else (shutil.which("rerun") or "rerun")


def run_rerun(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    """The rerun CLI (a script that starts the binary as a child: on a timeout, both go)."""
    p = subprocess.Popen([rerun_bin(), *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, start_new_session=True)
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        out, err = p.communicate()
        pytest.fail(f"rerun {' '.join(args)} did not finish in {timeout:g} s:\n{err[-3000:]}")
    return subprocess.CompletedProcess(p.args, p.returncode, out, err)


def verify(path: Path) -> None:
    r = run_rerun("rrd", "verify", str(path))
    assert r.returncode == 0, r.stderr[-2000:]


@pytest.fixture(scope="module")
def mc(tmp_path_factory):
    folder = tmp_path_factory.mktemp("mc")
    log = write_run(folder / "eval.mcap")
    out = folder / "eval.rrd"
    result = to_rrd(log, out)
    return log, out, result, Rrd(out)


# --------------------------------------------------------------------------- MountainCar
def test_mountain_car_entities_and_row_counts(mc):
    log, out, result, rrd = mc
    n_steps, n_goals = 12 + 9, 3 + 2
    assert result.warnings == [] and result.scene == "mountain_car"
    assert (result.env_steps, result.episodes, result.goals) == (n_steps, 2, n_goals)
    for plane, agent in (("/hill", "car"), ("/phase", "state")):
        assert rrd.n(f"{plane}/world/{agent}") == n_steps
        assert rrd.n(f"{plane}/world/goal") == n_goals
        assert rrd.n(f"{plane}/world/plan") == n_steps  # a plan at every step
        assert rrd.n(f"{plane}/world/trajectory") == 2  # one strip per episode
        assert rrd.n(f"{plane}/world/outcomes") == n_goals
    for e in ("/plots/reward", "/plots/goal_reward/collected", "/plots/goal_reward/desired",
              "/plots/goal_distance/distance", "/dims/position/state", "/dims/velocity/high"):
        assert rrd.n(e) == n_steps, e
    assert rrd.n("/plots/reach_rate") == 2 and rrd.n("/plots/return") == 2
    # events: 5 outcomes, 1 teacher window, 2 episode ends, 1 evaluation
    assert rrd.n("/events") == 9
    assert "/hill/world/ground" in rrd.static and "/run" in rrd.static
    assert rrd.blueprints, "the recording carries its blueprint"
    assert result.rows["/hill/world/car"] == n_steps
    verify(out)


def test_mountain_car_values_at_given_steps(mc):
    _, _, _, rrd = mc
    steps = rrd.col("/hill/world/car", "step")
    assert steps == list(range(21))
    assert rrd.col("/hill/world/car", "episode") == [0] * 12 + [1] * 9
    for step, (e, t) in ((0, (0, 0)), (7, (0, 7)), (15, (1, 3))):
        s = mc_state(e, t)
        (car,) = rrd.at("/hill/world/car", "Points2D:positions", step)
        np.testing.assert_allclose(car, [s[0], hill(s[0])], rtol=1e-6)
        (pt,) = rrd.at("/phase/world/state", "Points2D:positions", step)
        np.testing.assert_allclose(pt, s, rtol=1e-6, atol=1e-9)
        # the plan at that step: its goals, progressively darker green
        boxes = rrd.at("/phase/world/plan", "Boxes2D:centers", step)
        np.testing.assert_allclose(boxes, plan_goals(s, [0, 1], t), rtol=1e-6, atol=1e-7)
        colors = rrd.at("/phase/world/plan", "Boxes2D:colors", step)
        assert colors == plan_colors()[: len(boxes)].tolist()
        assert len(set(colors)) == len(colors)  # darker and darker
        # half sizes are the boxes' primary component: one per box, or only one box is drawn
        halves = rrd.at("/phase/world/plan", "Boxes2D:half_sizes", step)
        np.testing.assert_allclose(halves, [[0.05, 0.05]] * len(boxes), rtol=1e-6)
        assert rrd.at("/plots/reward", "Scalars:scalars", step) == [pytest.approx(reward(e, t))]
    # the goal rectangles: thresholds' size, red (agent) or yellow (teacher)
    assert rrd.static["/phase/world/goal"]["Boxes2D:half_sizes"] == [pytest.approx([0.05, 0.05])]
    assert rrd.col("/phase/world/goal", "step") == [0, 5, 10, 12, 17]
    colors = [c[0] for c in rrd.col("/phase/world/goal", "Boxes2D:colors")]
    assert colors == [AGENT_GOAL, TEACHER_GOAL, AGENT_GOAL, AGENT_GOAL, AGENT_GOAL]
    (g,) = rrd.at("/phase/world/goal", "Boxes2D:centers", 5)  # missed goal 1: off by 3 thresholds
    np.testing.assert_allclose(g, mc_state(0, 10) + 0.15, rtol=1e-6)
    label = rrd.at("/hill/world/goal/label", "Points2D:labels", 5)[0]
    assert label.startswith("teacher goal 1") and "-5.00" in label
    # reward collected since the goal was set, and the distance to it after the step
    assert rrd.at("/plots/goal_reward/collected", "Scalars:scalars", 7)[0] == pytest.approx(
        reward(0, 5) + reward(0, 6) + reward(0, 7))
    assert rrd.at("/plots/goal_reward/desired", "Scalars:scalars", 7) == [-5.0]
    # step 7 is in goal 1's window (missed by 3 thresholds at t = 10)
    goal1 = mc_state(0, 10) + 0.15
    want = np.max(np.abs(mc_state(0, 8) - goal1) / 0.05)
    assert rrd.at("/plots/goal_distance/distance", "Scalars:scalars", 7)[0] == pytest.approx(want)
    assert rrd.at("/plots/goal_distance/distance", "Scalars:scalars", 4)[0] == pytest.approx(0.0,
                                                                                               abs=1e-9)
    # the reach band of each goal dim
    lo = rrd.at("/dims/velocity/low", "Scalars:scalars", 7)[0]
    hi = rrd.at("/dims/velocity/high", "Scalars:scalars", 7)[0]
    assert (lo, hi) == (pytest.approx(goal1[1] - 0.05), pytest.approx(goal1[1] + 0.05))


def test_mountain_car_trajectory_outcomes_and_events(mc):
    _, _, _, rrd = mc
    # trajectory: the whole episode at its first step, ending at the last next_state
    assert rrd.col("/phase/world/trajectory", "step") == [0, 12]
    (strip,) = rrd.at("/phase/world/trajectory", "LineStrips2D:strips", 12)
    want = np.array([mc_state(1, t) for t in range(10)])
    np.testing.assert_allclose(strip, want, rtol=1e-6, atol=1e-9)
    # outcomes: each row holds the episode's outcomes so far, cyan reached, magenta missed
    assert rrd.col("/phase/world/outcomes", "step") == [5, 10, 12, 17, 21]
    pts = rrd.at("/phase/world/outcomes", "Points2D:positions", 12)
    np.testing.assert_allclose(pts, [mc_state(0, 5), mc_state(0, 10), mc_state(0, 12)],
                               rtol=1e-6, atol=1e-9)
    assert rrd.at("/phase/world/outcomes", "Points2D:colors", 12) == [REACHED, MISSED, REACHED]
    assert len(rrd.at("/phase/world/outcomes", "Points2D:positions", 17)) == 1  # new episode
    # the reach rate per episode: 2 of 3, then 1 of 2
    assert [v[0] for v in rrd.col("/plots/reach_rate", "Scalars:scalars")] == [
        pytest.approx(2 / 3), pytest.approx(1 / 2)]
    assert rrd.col("/plots/reach_rate", "episode") == [0, 1]
    text = [t[0] for t in rrd.col("/events", "TextLog:text")]
    level = [t[0] for t in rrd.col("/events", "TextLog:level")]
    assert "episode 0 goal 1: teacher took over" in text
    assert any("goal 1 (teacher) missed after 5 steps: state 3.0 thresholds off" in t for t in text)
    assert any(t.startswith("episode 0 goal 0 (agent) reached in 5 steps") for t in text)
    assert level.count("WARN") == 2 and level.count("ERROR") == 0
    assert any(t.startswith("evaluation: mean return") for t in text)


def test_a_failed_subgoal_test_shows(tmp_path):
    log = tmp_path / "p.mcap"
    with McapRecorder(log) as rec:
        rec.emit(RunStarted(0, "train", "{}", 0, {}, 0.0, MC, (0, 1), np.array([0.05, 0.05])))
        rec.emit(GoalProposed(0, 0, 0, 1, mc_state(0, 0), mc_state(0, 1), -1.0, Actor.AGENT, True))
        rec.emit(EnvStep(0, 0, 0, mc_state(0, 0), np.zeros(1), -1.0, mc_state(0, 1), False, True,
                         Actor.AGENT, 0, mc_state(0, 1), -1.0))
        rec.emit(GoalOutcome(1, 0, 0, 1, Actor.AGENT, mc_state(0, 1), -1.0, False,
                             np.array([True, True]), False, mc_state(0, 1), -2.0, 1))
        rec.emit(SubgoalPenalty(1, 0, 0, mc_state(0, 1), -1.0, -100.0))
    result = to_rrd(log, tmp_path / "p.rrd")
    rrd = Rrd(tmp_path / "p.rrd")
    text = [t[0] for t in rrd.col("/events", "TextLog:text")]
    level = [t[0] for t in rrd.col("/events", "TextLog:level")]
    assert "episode 0 goal 0: subgoal test failed (penalty -100)" in text
    assert "ERROR" in level
    assert any("missed after 1 steps: reward -2.00 < -1.00" in t for t in text)
    assert any("no plans" in w for w in result.warnings)


def test_episode_selection(tmp_path):
    log = write_run(tmp_path / "e.mcap", lengths=(6, 7, 8))
    result = to_rrd(log, tmp_path / "e.rrd", episodes="1-2,9")
    rrd = Rrd(tmp_path / "e.rrd")
    assert rrd.col("/hill/world/car", "episode") == [1] * 7 + [2] * 8
    assert rrd.col("/hill/world/car", "step") == list(range(6, 21))  # the log's own steps
    assert rrd.n("/phase/world/trajectory") == 2 and rrd.n("/plots/reach_rate") == 2
    assert result.episodes == 2
    assert result.warnings == [f"1 selected episode is not in {log}: 9"]
    with pytest.raises(ConfigError, match="no episode matches"):
        to_rrd(log, tmp_path / "none.rrd", episodes="5")
    assert parse_episodes("0-4,9") == frozenset({0, 1, 2, 3, 4, 9})
    for bad in ("x", "4-2", "1,,2"):
        with pytest.raises(ConfigError):
            parse_episodes(bad)


# --------------------------------------------------------------------------- degraded logs
def test_log_without_plans_still_gives_a_recording(tmp_path):
    log = write_run(tmp_path / "np.mcap", plans=False)
    result = to_rrd(log, tmp_path / "np.rrd")
    rrd = Rrd(tmp_path / "np.rrd")
    assert len(result.warnings) == 1 and "has no plans" in result.warnings[0]
    assert "/hill/world/plan" not in rrd.entities() and rrd.n("/hill/world/car") == 21
    assert rrd.n("/hill/world/goal") == 5
    verify(tmp_path / "np.rrd")


def test_env_without_a_picture_gets_goal_dim_series(tmp_path):
    log = write_run(tmp_path / "f.mcap", env_id="Fake3D-v0", goal_dims=(0, 1, 3),
                    thresholds=(0.1, 0.2, 0.3), state=fake_state)
    result = to_rrd(log, tmp_path / "f.rrd")
    rrd = Rrd(tmp_path / "f.rrd")
    assert result.scene == "none"
    assert result.warnings == ["no 2D picture for env 'Fake3D-v0': its goal dims are shown as "
                               "time series"]
    assert not any(e.startswith(("/hill", "/phase", "/scene")) for e in rrd.entities())
    for name in ("s0", "s1", "s3"):
        for series in ("state", "goal", "low", "high"):
            assert rrd.n(f"/dims/{name}/{series}") == 21
    assert "/dims/s2/state" not in rrd.entities()  # not a goal dim
    # step 15 = episode 1, t = 3, in goal 0 (reached: goal = state at t = 5)
    assert rrd.at("/dims/s3/state", "Scalars:scalars", 15)[0] == pytest.approx(fake_state(1, 3)[3])
    goal = fake_state(1, 5)[3]
    assert rrd.at("/dims/s3/goal", "Scalars:scalars", 15)[0] == pytest.approx(goal)
    assert rrd.at("/dims/s3/low", "Scalars:scalars", 15)[0] == pytest.approx(goal - 0.3)
    assert rrd.at("/dims/s3/high", "Scalars:scalars", 15)[0] == pytest.approx(goal + 0.3)
    assert rrd.n("/plots/goal_distance/distance") == 21 and rrd.n("/events") == 9
    verify(tmp_path / "f.rrd")


def test_truncated_log_gives_what_is_there(tmp_path):
    log = write_run(tmp_path / "t.mcap", partial=7)
    assert LogReader(log).truncated
    result = to_rrd(log, tmp_path / "t.rrd")
    rrd = Rrd(tmp_path / "t.rrd")
    assert len(result.warnings) == 1
    assert result.warnings[0] == (f"{log} is truncated (a killed run?): the recording holds what "
                                  "was readable: 2 complete episodes and 1 incomplete")
    assert rrd.n("/hill/world/car") == 21 + 7  # the incomplete episode's steps are there too
    assert rrd.col("/hill/world/car", "episode")[-1] == 2
    assert rrd.n("/plots/reach_rate") == 2  # only finished episodes have a rate
    # the cut episode's trajectory ends at the next_state of its last logged step
    (strip,) = rrd.at("/phase/world/trajectory", "LineStrips2D:strips", 21)
    np.testing.assert_allclose(strip[-1], mc_state(2, 7), rtol=1e-6, atol=1e-9)
    verify(tmp_path / "t.rrd")


# --------------------------------------------------------------------------- LunarLander
def test_lunar_lander_scene(tmp_path):
    thr = (0.2, 0.1, 0.2, 0.1, 0.3, 0.5, 1.0, 1.0)
    log = write_run(tmp_path / "ll.mcap", env_id=LL, goal_dims=tuple(range(8)), thresholds=thr,
                    state=ll_state, lengths=(12,))
    result = to_rrd(log, tmp_path / "ll.rrd")
    rrd = Rrd(tmp_path / "ll.rrd")
    assert result.scene == "lunar_lander" and result.warnings == []
    assert rrd.n("/scene/world/lander") == 12 and rrd.n("/scene/world/lander/hull") == 12
    assert rrd.static["/scene/world/goal"]["Boxes2D:half_sizes"] == [pytest.approx([0.2, 0.1])]
    assert "/scene/world/pad" in rrd.static and "/scene/world/ground" in rrd.static
    for t in (0, 6, 11):
        s = ll_state(0, t)
        (pos,) = rrd.at("/scene/world/lander", "Points2D:positions", t)
        np.testing.assert_allclose(pos, s[:2], rtol=1e-6)
        (hull,) = rrd.at("/scene/world/lander/hull", "LineStrips2D:strips", t)
        hull = np.array(hull)
        assert hull.shape == (7, 2)
        # the hull's bottom edge (points 2 -> 3), back in world proportions, is at the angle
        d = (hull[3] - hull[2]) * np.array([10.0, 20.0 / 3.0])
        assert np.arctan2(d[1], d[0]) == pytest.approx(s[4], abs=1e-5)
        np.testing.assert_allclose(hull, LANDER.outlines(np.asarray(s)[None])["hull"][0, 0], rtol=1e-5)
        legs = rrd.at("/scene/world/lander/legs", "LineStrips2D:strips", t)
        assert len(legs) == 2
    # every goal dim of LunarLander is a series too
    assert rrd.n("/dims/angle/state") == 12 and rrd.n("/dims/right_leg/goal") == 12


# --------------------------------------------------------------------------- the command
def test_view_command_saves_and_warns_in_one_line(tmp_path):
    log = write_run(tmp_path / "np.mcap", plans=False)
    out = tmp_path / "np.rrd"
    r = invoke("view", log, "--save", out)
    assert r.exit_code == 0, r.output
    assert "21 env steps, 2 episodes" in r.stdout
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("warning:") and "no plans" in err[0]
    assert Rrd(out).n("/hill/world/car") == 21
    r = invoke("view", log, "--save", out)  # exists
    assert r.exit_code == 2 and "--overwrite" in r.stderr
    assert invoke("view", log, "--save", out, "--overwrite", "--episodes", "1").exit_code == 0
    assert Rrd(out).n("/hill/world/car") == 9
    r = invoke("view", log, "--save", out, "--spawn")
    assert r.exit_code == 2 and "choose one of" in r.stderr
    r = invoke("view", tmp_path / "missing.mcap", "--save", tmp_path / "m.rrd")
    assert r.exit_code == 3 and r.stderr.startswith("error:") and "\n" not in r.stderr.strip()
    r = invoke("view", log, "--save", tmp_path / "x.rrd", "--episodes", "2-1")
    assert r.exit_code == 2 and "runs backwards" in r.stderr


def test_without_rerun_the_command_says_how_to_install_it(tmp_path, monkeypatch):
    log = write_run(tmp_path / "e.mcap", lengths=(3,))
    monkeypatch.setitem(sys.modules, "rerun", None)  # import rerun -> ImportError
    r = invoke("view", log, "--save", tmp_path / "e.rrd")
    assert r.exit_code == 2
    assert "pip install 'rerun-sdk>=0.41,<0.42'" in r.stderr and "\n" not in r.stderr.strip()
    assert not (tmp_path / "e.rrd").exists()
    ckpt = tmp_path / "none.pt"
    r = invoke("eval", ckpt, "--episodes", "1", "--rerun", tmp_path / "live.rrd", "-q")
    assert r.exit_code == 2 and "rerun-sdk" in r.stderr


def test_eval_rerun_streams_the_same_recording_live(tmp_path):
    cfg = TrainConfig(seed=3)
    env = runs.make_env(cfg)
    agent = runs.build_agent(cfg, env)
    env.close()
    ckpt = tmp_path / "checkpoint.pt"
    save_checkpoint(ckpt, cfg, agent, TrainProgress())
    live, log = tmp_path / "live.rrd", tmp_path / "eval.mcap"
    r = invoke("eval", ckpt, "--episodes", "1", "--out", log, "--rerun", live, "-q")
    assert r.exit_code == 0, r.output
    verify(live)
    rrd = Rrd(live)
    steps = [e for e in LogReader(log).events(EnvStep)]
    assert rrd.n("/hill/world/car") == len(steps) > 0
    assert rrd.n("/phase/world/plan") == len(list(LogReader(log).events(Plan)))
    for k in (0, len(steps) // 2, len(steps) - 1):
        (pt,) = rrd.at("/phase/world/state", "Points2D:positions", steps[k].step)
        np.testing.assert_allclose(pt, steps[k].state, rtol=1e-6, atol=1e-9)
    assert rrd.blueprints
    r = invoke("eval", ckpt, "--episodes", "1", "--rerun", live, "-q")
    assert r.exit_code == 2 and "--overwrite" in r.stderr


def test_conversion_is_deterministic(mc, tmp_path):
    log, first, _, _ = mc
    again = tmp_path / "again.rrd"
    to_rrd(log, again)
    r = run_rerun("rrd", "compare", str(first), str(again))
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]


# --------------------------------------------------------------------------- screenshot
def headless_screenshot(rrd: Path, size: str) -> bytes:
    """A PNG of the real viewer, headless on loopback, showing ``rrd`` once it has loaded.

    The viewer is driven through its control API: the test waits until the viewer answers,
    then until the recording has arrived and its views are laid out, and only then asks for
    the screenshot; so a slow or loaded machine only makes the waits longer.
    """
    from rerun.experimental import ViewerClient

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    p = subprocess.Popen([rerun_bin(), "--headless", "--bind", "127.0.0.1", "--port", str(port),
                          "--window-size", size, "--hide-welcome-screen"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        client = None
        while client is None:
            assert p.poll() is None, f"rerun --headless exited ({APT}): {p.stderr.read()[-3000:]}"
            try:
                client = ViewerClient(f"rerun+http://127.0.0.1:{port}/proxy")
                client.get_state()
            except Exception:  # not listening yet
                client = None
                time.sleep(0.05)
        client.open(str(rrd))
        while True:
            state = client.get_state()
            if not state.loading and state.recordings and all(r.timelines for r in state.recordings) \
                    and state.views:
                break
            time.sleep(0.05)
        # Show the first step, paused: where the viewer's cursor stands after a load (or
        # while it plays) must not decide what is on screen.
        step = next(t for r in state.recordings for t in r.timelines if t.name == "step")
        client.set_time("step", sequence=step.start, play_state="paused")
        return client.take_screenshot()
    finally:
        os.killpg(p.pid, signal.SIGKILL)
        p.communicate()


def test_headless_screenshot_of_a_recording(mc, tmp_path):
    require_vulkan()
    _, rrd_path, _, _ = mc
    shot = tmp_path / "shot.png"
    shot.write_bytes(headless_screenshot(rrd_path, "1200x700"))
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from PIL import Image

    img = np.asarray(Image.open(shot).convert("RGB")).astype(np.int64)
    h, w, _ = img.shape
    scale = w / 1200  # the viewer renders at its pixels-per-point (1 or 2)
    assert scale in (1.0, 2.0) and h == 700 * scale, (w, h)
    assert img.std() > 10, "the screenshot is blank"
    # the recording itself is drawn: the hill's brown and the goal's red are on screen
    def count(rgb):
        return int((np.abs(img - np.array(rgb)).sum(axis=2) < 40).sum())
    assert count((160, 125, 85)) > 200 * scale**2, "the hill is not drawn"
    assert count((235, 64, 52)) > 20 * scale**2, "the goal is not drawn"


def test_a_known_env_with_other_goal_dims_falls_back_to_series():
    from hacaudit.viz.scenes import scene_for

    scene, why = scene_for(MC, (0,))
    assert scene.name == "none" and scene.dim_names == ("s0",)
    assert "goal dims [0]" in why and "time series" in why
    assert scene_for(MC, (0, 1))[0].name == "mountain_car"
    assert scene_for("LunarLanderContinuous-v3", tuple(range(8)))[0].name == "lunar_lander"


def test_the_layout_submodule_is_reachable_from_the_package():
    import inspect

    import hacaudit.viz

    assert inspect.ismodule(hacaudit.viz.layout)
