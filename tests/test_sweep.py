"""Sweeps (local pool and Ray), learning curves and the results page, on tiny real runs."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import invoke

from hacaudit.audit.results.curves import curves_json, learning_curves, run_values
from hacaudit.audit.results.runs import (
    CurvePoint,
    RunSummary,
    TrainSteps,
    find_runs,
    learning_curve,
    same_config,
    summarize_run,
)
from hacaudit.config import TrainConfig, config_for_env
from hacaudit.errors import ConfigError, LogError
from hacaudit.events import EpisodeSummary, EvalResult, Mode, RunEnded
from hacaudit.runs.sweep import RunResult, SweepRun, plan_runs, run_state, run_sweep

ROOT = Path(__file__).resolve().parents[1]
TESTS = Path(__file__).resolve().parent

# A tiny run: two short episodes of MountainCar (an in-training screen after the
# second), a 1-episode final evaluation.
# MountainCar's built-in config (what `hacaudit sweep` starts from), made tiny.
_MC = config_for_env(TrainConfig().env)
TINY = dataclasses.replace(
    _MC, max_env_steps=1200, eval=dataclasses.replace(_MC.eval, episodes=1, every_episodes=1, screen_episodes=1),
    env=dataclasses.replace(_MC.env, env_kwargs={"max_episode_steps": 300}),
)
TINY = dataclasses.replace(TINY, hac=dataclasses.replace(TINY.hac, warmup_steps=200))


def test_plan_runs_names_folders_and_configs(tmp_path):
    runs = plan_runs(TINY, ["hac-general-teacher", "hac"], [0, 3], tmp_path)
    assert [r.name for r in runs] == [
        "mountaincarcontinuous-hac-general-teacher-s0", "mountaincarcontinuous-hac-general-teacher-s3",
        "mountaincarcontinuous-hac-s0", "mountaincarcontinuous-hac-s3"]
    cfgs = [TrainConfig.from_json(r.config_json) for r in runs]
    assert [(c.algo, c.teacher, c.seed) for c in cfgs] == [
        ("hac-general", "heuristic", 0), ("hac-general", "heuristic", 3), ("hac", "none", 0), ("hac", "none", 3)]
    assert all(r.folder.parent == tmp_path for r in runs)
    with pytest.raises(ConfigError):
        plan_runs(TINY, ["nope"], [0], tmp_path)
    with pytest.raises(ConfigError):
        plan_runs(TINY, ["hac"], [], tmp_path)


def test_same_config_fills_in_derived_goal_spaces():
    req = TrainConfig(env=dataclasses.replace(TrainConfig().env, goal_low=(), goal_high=(), thresholds=()))
    assert same_config(req.to_json(), TrainConfig().to_json())
    assert not same_config(TrainConfig(seed=1).to_json(), TrainConfig().to_json())


def test_a_run_logged_before_a_config_field_existed_matches_that_field_at_its_default():
    import json

    old = json.loads(TrainConfig().to_json())
    del old["hac"]["top"]["lead_weight"]  # as logged before the field was added
    assert same_config(TrainConfig().to_json(), json.dumps(old))
    top = dataclasses.replace(TrainConfig().hac.top, lead_weight=1.0)
    asked = dataclasses.replace(TrainConfig(), hac=dataclasses.replace(TrainConfig().hac, top=top))
    assert not same_config(asked.to_json(), json.dumps(old)), "a switch away from its default is another run"
    assert not same_config(TrainConfig().to_json(), json.dumps(["not", "a", "config"]))


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    """A real local sweep: two algorithms, one seed; a third run whose teacher cannot load."""
    out = tmp_path_factory.mktemp("sweep")
    runs = plan_runs(TINY, ["hac-general-teacher", "hac"], [0], out)
    bad_cfg = dataclasses.replace(TINY, teacher="no_such_module_xyz:teacher")
    bad = SweepRun("broken", "hac-general-teacher", 0, out / "broken", bad_cfg.to_json())
    seen: list[RunResult] = []
    results = run_sweep([*runs, bad], jobs=2, on_result=seen.append)
    return out, runs, bad, results, seen


@pytest.mark.slow
def test_a_failed_run_is_reported_and_the_others_finish(sweep_dir):
    out, runs, bad, results, seen = sweep_dir
    assert [r.status for r in results] == ["done", "done", "failed"]
    assert sorted(r.name for r in seen) == sorted(r.name for r in results)
    assert results[2].error == "ConfigError" and "no_such_module_xyz" in results[2].message
    for r in runs:
        s = summarize_run(r.folder)
        assert s.finished and s.ended.reason == "env steps" and s.final.episodes == 1
        assert s.curve, "the in-training screens are the learning curve"
        assert json.loads((r.folder / "config.json").read_text()) == json.loads(r.config_json)
        steps = s.train_steps
        assert steps.total == s.ended.step  # every training step has its taker
        assert (steps.teacher > 0) == (r.algorithm == "hac-general-teacher") and steps.agent > 0
    assert [run_state(r)[0] for r in runs] == ["finished", "finished"]
    assert run_state(bad)[0] == "todo"


@pytest.mark.slow
def test_the_training_steps_agree_with_the_reports_teacher_section(sweep_dir):
    from hacaudit.audit.engine.aggregate import audit_log

    _, runs, *_ = sweep_dir
    for r in runs:
        steps, te = summarize_run(r.folder).train_steps, audit_log(r.folder / "train.mcap").teacher
        assert (steps.agent, steps.teacher, steps.random) == (te.agent_steps, te.teacher.count, te.random_steps)
        assert steps.total == te.teacher.total


@pytest.mark.slow
def test_rerunning_skips_finished_runs_and_refuses_other_configs(sweep_dir):
    out, runs, *_ = sweep_dir
    before = [(r.folder / "train.mcap").stat().st_mtime_ns for r in runs]
    again = run_sweep(runs, jobs=1)
    assert [r.status for r in again] == ["skipped", "skipped"]
    assert [(r.folder / "train.mcap").stat().st_mtime_ns for r in runs] == before
    other = dataclasses.replace(runs[0], config_json=dataclasses.replace(TINY, max_env_steps=999).to_json())
    assert run_sweep([other])[0].status == "conflict"


def test_the_training_steps_are_counted_by_taker_from_the_training_episodes(tmp_path):
    from hacaudit import runs as hrun
    from hacaudit.audit.results.section import run_row
    from hacaudit.recording import open_recorder

    def episode(i, mode, agent, teacher, rand):
        return EpisodeSummary(step=0, episode=i, mode=mode, episode_return=0.0, length=agent + teacher + rand,
                              goals=1, goals_reached=0, agent_steps=agent, teacher_steps=teacher,
                              random_steps=rand, terminated=False, truncated=True)

    folder = tmp_path / "r"
    folder.mkdir()
    rec = open_recorder(folder / "train.mcap")
    rec.emit(hrun.run_started(TINY, "train"))
    rec.emit(episode(0, Mode.TRAIN, 30, 50, 0))
    rec.emit(episode(0, Mode.EVAL, 300, 0, 0))  # a screen's episode: not a training step
    rec.emit(episode(1, Mode.TRAIN, 15, 0, 5))
    rec.emit(RunEnded(step=100, reason="env steps", message="", episodes=2, solved_at_step=-1, wall_s=1.0))
    rec.close()
    s = summarize_run(folder)
    assert s.train_steps == TrainSteps(agent=45, teacher=50, random=5)
    assert s.train_steps.total == 100 and s.train_steps.agent_share == pytest.approx(0.45)
    assert run_row(s)[6] == "45 (45%)"
    assert TrainSteps(0, 0, 0).agent_share is None
    assert run_row(dataclasses.replace(s, train_steps=None))[6] == "—"


def _interrupted_run(folder: Path, cfg: TrainConfig) -> None:
    """A run folder whose log started ``cfg`` and was interrupted."""
    from hacaudit import runs as hrun
    from hacaudit.recording import open_recorder

    folder.mkdir()
    rec = open_recorder(folder / "train.mcap")
    rec.emit(hrun.run_started(cfg, "train"))
    rec.emit(RunEnded(step=10, reason="interrupted", message="", episodes=0, solved_at_step=-1, wall_s=1.0))
    rec.close()


def test_an_interrupted_run_is_not_finished(tmp_path):
    folder = tmp_path / "r"
    _interrupted_run(folder, TINY)
    s = summarize_run(folder)
    assert s.ended.reason == "interrupted" and not s.finished
    assert run_state(SweepRun("r", "hac-general-teacher", 0, folder, TINY.to_json()))[0] == "todo"


def test_an_unfinished_run_of_another_config_or_an_unreadable_log_is_a_conflict(tmp_path):
    """A sweep never trains over them (test_sweep_interrupt.py: nor over a run it could resume)."""
    folder = tmp_path / "r"
    _interrupted_run(folder, TINY)
    other = SweepRun("r", "hac-general-teacher", 0, folder, dataclasses.replace(TINY, seed=7).to_json())
    state, why = run_state(other)
    assert state == "conflict" and "unfinished run of another config" in why
    (folder / "train.mcap").write_bytes(b"not an mcap file at all")
    state, why = run_state(SweepRun("r", "hac-general-teacher", 0, folder, TINY.to_json()))
    assert state == "conflict" and "cannot be read" in why


def test_the_summary_of_a_folder_whose_log_cannot_be_read_says_why(tmp_path, capsys):
    from hacaudit_cli.sweep_cmds import _print_table, summary_rows

    folder = tmp_path / "r"
    folder.mkdir()
    (folder / "train.mcap").write_bytes(b"not an mcap file at all")
    [row] = summary_rows([folder], {"r": "done"})
    assert row["status"] == "done" and "algorithm" not in row
    with pytest.raises(LogError) as e:
        summarize_run(folder)
    assert row["error"] == str(e.value)
    _print_table([row])
    got = capsys.readouterr()
    assert "unreadable log" in got.out
    assert f"r: its log cannot be read: {e.value}" in got.err


@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="needs ray (the dev extra installs it)")
@pytest.mark.slow
def test_the_ray_engine_runs_on_a_local_ray_cluster(tmp_path, monkeypatch):
    monkeypatch.setenv("RAY_USAGE_STATS_ENABLED", "0")
    runs = plan_runs(TINY, ["hac"], [0, 1], tmp_path)
    broken = SweepRun("broken", "hac", 0, tmp_path / "broken",
                      dataclasses.replace(TINY, teacher="none", max_env_steps=1200).to_json().replace(
                          '"torch_threads": 1', '"torch_threads": 0'))
    results = run_sweep([*runs, broken], jobs=2, engine="ray")
    assert [r.status for r in results] == ["done", "done", "failed"]
    assert "torch_threads must be positive" in results[2].message
    assert all(summarize_run(r.folder).finished for r in runs)
    assert [r.status for r in run_sweep(runs, jobs=2, engine="ray")] == ["skipped", "skipped"]


@pytest.mark.slow
def test_sweep_cli_summary_and_bad_input(sweep_dir, tmp_path):
    out, runs, *_ = sweep_dir
    r = invoke("sweep", "--algo", "hac", "--seeds", "1", "--steps", TINY.max_env_steps, "--eval-episodes", 1,
               "--set", "hac.warmup_steps=200", "--set", "eval.every_episodes=1", "--set", "eval.screen_episodes=1",
               "--set", 'env.env_kwargs={"max_episode_steps": 300}', "--out", out, "--format", "json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert [row["status"] for row in doc["runs"]] == ["skipped"] and doc["runs"][0]["algorithm"] == "hac"
    assert doc["runs"][0]["env_steps"] == TINY.max_env_steps
    for args, text in [
        (("--algo", "ppo"), "unknown algorithm 'ppo'"),
        (("--seeds", "0"), "--seeds must be positive"),
        (("--jobs", "0"), "--jobs must be positive"),
        (("--address", "auto"), "--address is for --engine ray"),
        (("--set", "hac.nope=1"), "unknown config key"),
        (("--env", "NoSuchEnv-v9"), "NoSuchEnv-v9"),
    ]:
        r = invoke("sweep", *args, "--out", tmp_path / "never")
        assert r.exit_code == 2, (args, r.output)
        assert text in r.output and r.output.strip().count("\n") == 0, r.output
    assert not (tmp_path / "never").exists()


# ---- curves -------------------------------------------------------------------------


def _summary(algo, seed, points, end, solved):
    ended = RunEnded(step=end, reason="solved" if solved else "env steps", message="", episodes=1,
                     solved_at_step=end if solved else -1, wall_s=1.0)
    return RunSummary(folder=Path(f"{algo}-{seed}"), env_id="E-v0", algorithm=algo, seed=seed, config_json="{}",
                      solved_return=90.0, ended=ended,
                      curve=tuple(CurvePoint(s, r, 5, 1.0) for s, r in points))


def test_the_last_evaluation_at_a_step_is_its_point():
    def ev(step, ret, n):
        return EvalResult(step=step, episodes=n, mean_return=ret, std_return=0.0, mean_reach_rate=0.5,
                          solved=False, train_steps=step)

    pts = learning_curve([ev(20, 9.0, 5), ev(10, 1.0, 5), ev(20, 8.0, 100)])
    assert [(p.step, p.mean_return, p.episodes) for p in pts] == [(10, 1.0, 5), (20, 8.0, 100)]


def test_solved_runs_carry_forward_and_unsolved_runs_end():
    solved = _summary("hac", 0, [(10, 50.0), (20, 95.0)], 20, True)
    unsolved = _summary("hac", 1, [(10, 10.0), (30, 20.0)], 40, False)
    grid = np.array([0, 10, 20, 30, 40, 50])
    assert run_values(solved, grid).tolist()[1:] == [50.0, 95.0, 95.0, 95.0, 95.0]
    v = run_values(unsolved, grid)
    assert v[1:5].tolist() == [10.0, 10.0, 20.0, 20.0] and math.isnan(v[0]) and math.isnan(v[5])
    (env,) = learning_curves([solved, unsolved], points=6)
    (c,) = env.curves
    assert c.steps.tolist() == [0, 8, 16, 24, 32, 40]
    assert c.n.tolist() == [0, 0, 2, 2, 2, 2]
    assert np.allclose(c.mean[2:], [30.0, 52.5, 57.5, 57.5])  # (50+10)/2, (95+10)/2, (95+20)/2 twice
    assert np.allclose(c.std[2:], [20.0, 42.5, 37.5, 37.5])
    doc = curves_json([env])
    assert doc["envs"][0]["algorithms"][0]["mean"][0] is None
    json.dumps(doc, allow_nan=False)


def test_algorithms_keep_the_papers_order():
    runs = [_summary(a, 0, [(10, 1.0)], 10, False) for a in ("hac", "hac-general", "hac-general-teacher")]
    assert [c.algorithm for c in learning_curves(runs)[0].curves] == ["hac-general-teacher", "hac-general", "hac"]


@pytest.mark.slow
def test_curves_cli(sweep_dir, tmp_path):
    pytest.importorskip("matplotlib")
    out, runs, *_ = sweep_dir
    png = tmp_path / "fig.png"
    r = invoke("curves", *[p.folder / "train.mcap" for p in runs], "--out", png, "--format", "json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    algos = [a["algorithm"] for a in doc["envs"][0]["algorithms"]]
    assert algos == ["hac-general-teacher", "hac"] and doc["envs"][0]["solved_return"] == 90.0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    r = invoke("curves", out)  # a sweep folder: the failed run without a log is left out
    assert r.exit_code == 0 and "hac: 1 runs, 0 solved" in r.output
    r = invoke("curves", tmp_path / "none")
    assert r.exit_code == 3 and r.output.strip().count("\n") == 0
    (tmp_path / "empty").mkdir()
    assert invoke("curves", tmp_path / "empty").exit_code == 3
    assert invoke("curves", out, "--points", "1").exit_code == 2
    with pytest.raises(LogError):
        find_runs([png])


# ---- results page -------------------------------------------------------------------


@pytest.mark.slow
def test_results_page_is_the_same_byte_for_byte(sweep_dir, tmp_path):
    pytest.importorskip("matplotlib")
    out, *_ = sweep_dir
    script = ROOT / "benchmarks" / "make_results.py"
    files = []
    for name in ("a", "b"):
        r = subprocess.run([sys.executable, str(script), str(out), "--out", str(tmp_path / name / "results.md")],
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        files.append(sorted((tmp_path / name).iterdir()))
    assert [p.name for p in files[0]] == ["results.md", "results_mountaincarcontinuous.png"]
    for a, b in zip(*files):
        assert a.read_bytes() == b.read_bytes(), a.name
    md = files[0][0].read_text()
    assert "| hac-general-teacher | 20 | 1,200 | 0 / 1 |" in md and "| hac | 20 | 1,200 | 0 / 1 |" in md
    assert f"Budget per run: {TINY.max_env_steps:,} env steps" in md
    assert "Explanations (final evaluation):" in md and "| reliability k = 2 |" in md
    r = subprocess.run([sys.executable, str(script), str(tmp_path / "nothing")], capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1


def test_results_page_judges_runs_on_their_held_out_episodes_too(tmp_path):
    """A run folder with a held-out evaluation beside eval.mcap gets a second explanation
    table, of those episodes, and says which seeds they used; one without it does not."""
    import shutil

    from samples import MOUNTAINCAR

    from hacaudit.audit.results.runs import explanation_of, last_eval_result
    from hacaudit.audit.results.section import results_markdown
    from hacaudit.run_files import HELD_OUT_LOG
    from hacaudit.runs import HELD_OUT_SEEDS, evaluate_checkpoint

    folder = tmp_path / "run"
    folder.mkdir()
    for name in ("train.mcap", "eval.mcap", "checkpoint.pt"):
        shutil.copy(MOUNTAINCAR / name, folder / name)
    plain = summarize_run(folder, explain=True)
    assert plain.held_out is None
    assert "Returns and explanations on held-out episodes" not in results_markdown([plain], {})
    evaluate_checkpoint(folder / "checkpoint.pt", folder / HELD_OUT_LOG, episodes=2, seed_offset=HELD_OUT_SEEDS)
    s = summarize_run(folder, explain=True)
    assert s.held_out[0] == explanation_of(folder / HELD_OUT_LOG)
    held = last_eval_result(folder / HELD_OUT_LOG)
    assert (s.held_out[1].mean_return, s.held_out[1].episodes) == (held.mean_return, 2)
    assert s.held_out[0] != s.explanation  # other episodes, other figures
    md = results_markdown([s], {})
    assert "Returns and explanations on held-out episodes (1 run, 2 episodes each, env seeds 2**31 + i" in md
    from hacaudit.audit.results.section import explanation_row, held_out_row
    row = held_out_row(s.algorithm, [s], s.solved_return)
    assert row[1:4] == [f"{int(held.mean_return >= s.solved_return)} / 1", f"{held.mean_return:.1f} (n = 1)",
                        f"{100 * held.mean_reach_rate:.1f}% (n = 1)"]
    assert row[4:] == explanation_row(s.algorithm, [s], held_out=True)[1:]
    assert "| " + " | ".join(row) + " |" in md
    assert summarize_run(folder).held_out is None  # only an explaining summary reads it


def test_results_page_rewrites_only_the_sections_of_the_envs_it_has_runs_of(tmp_path):
    """One env's section is written from its runs; another env's section already on the page
    is kept byte for byte, and a stale section of the same env is replaced, not doubled."""
    import dataclasses
    import json

    from samples import MOUNTAINCAR

    from hacaudit.audit.results.section import results_markdown, sections_of

    s = summarize_run(MOUNTAINCAR, explain=True)
    other = "## LunarLander-v3\n\nGenerated from these runs' logs by `an earlier command`.\n\n| a | b |\n"
    stale = "## MountainCarContinuous-v0\n\nan old table\n"
    page = results_markdown([s], {}, "cmd", keep="# Results\n\nold header\n\n" + other + "\n" + stale)
    got = sections_of(page)
    assert list(got) == ["LunarLander-v3", "MountainCarContinuous-v0"]
    assert got["LunarLander-v3"].rstrip("\n") == other.rstrip("\n")
    assert "an old table" not in page and "old header" not in page
    assert got["MountainCarContinuous-v0"].startswith(
        "## MountainCarContinuous-v0\n\nGenerated from these runs' logs by `cmd`.\n")
    assert page == results_markdown([s], {}, "cmd", keep=page)  # writing it again changes nothing
    # what trained is said: the learner, and a plan term where a run had one
    assert " Learner: TD3 at both levels." in page
    assert ("The goal-picker of hac-general-teacher trained with the plan terms smoothness "
            "(`hac.top.smooth_weight` 100).") in page  # the sample's (MountainCar's defaults)
    cfg = json.loads(s.config_json)
    cfg["hac"]["top"]["smooth_weight"] = 0.0
    cfg["hac"]["bottom"]["algo"] = "sac"
    plain = results_markdown([dataclasses.replace(s, config_json=json.dumps(cfg))], {})
    assert "plan terms" not in plain and " Learner: TD3 at the top, SAC at the bottom." in plain


def test_sweep_cli_exits_1_when_a_run_fails(tmp_path):
    r = invoke("sweep", "--algo", "hac-general-teacher", "--seeds", "1", "--steps", "500",
               "--set", "teacher=no_such_module_xyz:teacher", "--out", tmp_path)
    assert r.exit_code == 1, r.output
    assert "mountaincarcontinuous-hac-general-teacher-s0: failed (" in r.output
    assert "0 of 1 runs finished; failed: mountaincarcontinuous-hac-general-teacher-s0" in r.output


@pytest.mark.slow
def test_an_interrupted_run_is_resumed_not_restarted(tmp_path):
    """A run stopped by Ctrl-C goes on from its resume state and ends as if never stopped."""
    import os
    import signal

    from hacaudit import runs as hrun
    from hacaudit.events import EpisodeSummary
    from hacaudit.recording.compare import event_stream, first_difference

    class CtrlCAfterSecondEpisode:
        seen = 0

        def emit(self, event):
            if isinstance(event, EpisodeSummary):
                self.seen += 1
                if self.seen == 2:
                    os.kill(os.getpid(), signal.SIGINT)

        def close(self):
            pass

    cfg = dataclasses.replace(TINY, resume_every_episodes=1)
    runs = plan_runs(cfg, ["hac-general-teacher"], [0], tmp_path / "sweep")
    (ref,) = plan_runs(cfg, ["hac-general-teacher"], [0], tmp_path / "reference")
    hrun.train(TrainConfig.from_json(runs[0].config_json), runs[0].folder, watchers=(CtrlCAfterSecondEpisode(),),
               final_eval=False, warn=None)
    assert run_state(runs[0])[0] == "todo"
    (result,) = run_sweep(runs)
    assert result.status == "done" and result.message == "resumed"
    run_sweep([ref])
    for name in ("train.mcap", "eval.mcap"):
        assert first_difference(event_stream(runs[0].folder / name), event_stream(ref.folder / name)) is None


def test_a_sweep_of_a_built_in_env_uses_its_per_env_defaults(tmp_path, monkeypatch):
    """hacaudit sweep --env LunarLander-v3 --algo hac-general-teacher+bc trains what hacaudit train
    --env LunarLander-v3 trains (the built-in defaults clone the teacher)."""
    import hacaudit.runs.sweep as sweep_module
    from hacaudit.config import config_for_env
    from hacaudit.envs.registry import spec_for

    planned = []
    monkeypatch.setattr(sweep_module, "run_sweep", lambda runs, **kw: planned.extend(runs) or [])
    invoke("sweep", "--env", "LunarLander-v3", "--algo", "hac-general-teacher+bc", "--seeds", "1",
           "--steps", "1000", "--out", tmp_path / "s")
    assert planned, "the sweep planned no run"
    want = config_for_env(spec_for("LunarLander-v3"))
    got = TrainConfig.from_json(planned[0].config_json)
    assert got.hac == want.hac and got.env == want.env and got.eval == want.eval
    assert got.max_env_steps == 1000


def test_explanation_figures_are_those_of_the_report():
    """A results row's explanation figures are the evaluation report's, agent goals only."""
    from samples import MOUNTAINCAR

    from hacaudit.audit import audit_log
    from hacaudit.audit.results.runs import explanation_of

    log = MOUNTAINCAR / "eval.mcap"
    r, e = audit_log(log), explanation_of(log)
    agent = r.goal_lead.by_proposer["agent"]
    assert e.nontrivial_reach == agent.reach_nontrivial.value
    assert e.not_trivial == 1.0 - agent.trivial.value
    at = {a.k: a.realised.value for a in r.reliability.per_k}
    assert (e.reliability_k2, e.reliability_k3) == (at.get(2), at.get(3))
    assert e.horizon_median == r.plan_horizon.steps.median
    assert e.goal_moved is None  # no probe log beside the sample


def test_the_held_out_row_counts_the_runs_at_the_solved_return_and_takes_the_iqm_of_each_figure():
    """Four runs whose held-out returns are known: three lie at -200 or above (one exactly at
    it), one below; the IQM of four values is the mean of the middle two."""
    from hacaudit.audit.results.runs import Explanation, RunSummary
    from hacaudit.audit.results.section import held_out_row
    from hacaudit.events import EvalResult

    def run(seed, ret, reach):
        held = EvalResult(step=0, episodes=200, mean_return=ret, std_return=0.0, mean_reach_rate=reach,
                          solved=False, train_steps=0)
        ex = Explanation(nontrivial_reach=0.5, not_trivial=0.1, reliability_k2=0.4, reliability_k3=0.2,
                         horizon_median=1.0, goal_moved=None)
        return RunSummary(folder=Path("."), env_id="Pendulum-v1", algorithm="hac-general", seed=seed,
                          config_json="{}", solved_return=-200.0, ended=None, held_out=(ex, held))

    runs = [run(0, -190.0, 0.99), run(1, -205.0, 0.97), run(2, -199.9, 0.98), run(3, -200.0, 0.96)]
    row = held_out_row("hac-general", runs, -200.0)
    assert row[0:2] == ["hac-general", "3 / 4"]
    assert row[2].startswith("-199.9 [") and row[2].endswith("(n = 4)")  # mean of -199.9 and -200.0 is -199.95
    assert row[3].startswith("97.5% [")  # mean of 97% and 98%
    assert row[4:] == ["50.0% [50.0, 50.0] (n = 4)", "10.0% [10.0, 10.0] (n = 4)", "40.0% [40.0, 40.0] (n = 4)",
                       "20.0% [20.0, 20.0] (n = 4)", "1 [1, 1] (n = 4)", "—"]


def test_runs_of_one_algorithm_with_two_learners_get_a_row_each():
    """Two hac-general-teacher runs, one with TD3 and one with SAC, and a hac-general run:
    the page never pools the two learners. The SAC run's row (and curve) is named for its
    learner and follows its algorithm; the others keep their names. Naming again changes
    nothing."""
    import json

    from hacaudit.audit.results.curves import learning_curves
    from hacaudit.audit.results.section import labelled, results_markdown

    def run(algo, seed, top, bottom, ret):
        cfg = json.dumps({"hac": {"top": {"algo": top}, "bottom": {"algo": bottom}}})
        ended = RunEnded(step=100, reason="env steps", message="", episodes=1, solved_at_step=-1, wall_s=1.0)
        final = EvalResult(step=100, episodes=10, mean_return=ret, std_return=0.0, mean_reach_rate=0.5,
                           solved=False, train_steps=100)
        return RunSummary(folder=Path(f"{algo}-{seed}"), env_id="E-v0", algorithm=algo, seed=seed, config_json=cfg,
                          solved_return=90.0, ended=ended, final=final, curve=(CurvePoint(100, ret, 10, 1.0),))

    runs = [run("hac-general", 0, "td3", "td3", 1.0), run("hac-general-teacher", 0, "sac", "sac", 2.0),
            run("hac-general-teacher", 1, "td3", "td3", 3.0), run("hac-general-teacher", 2, "sac", "td3", 4.0)]
    names = [r.algorithm for r in labelled(runs)]
    assert names == ["hac-general", "hac-general-teacher (SAC)", "hac-general-teacher (TD3)",
                     "hac-general-teacher (SAC top, TD3 bottom)"]
    assert [r.algorithm for r in labelled(labelled(runs))] == names
    assert [r.algorithm for r in labelled(runs[:1] + runs[2:3])] == ["hac-general", "hac-general-teacher"]
    md = results_markdown(runs, {})
    rows = [line.split(" | ")[0][2:] for line in md.splitlines() if line.startswith("| hac") and "| ? | ? |" in line]
    assert rows == ["hac-general-teacher (SAC top, TD3 bottom)", "hac-general-teacher (SAC)",
                    "hac-general-teacher (TD3)", "hac-general"]  # each its own row, in the paper's order
    assert "| hac-general-teacher (SAC) | ? | ? | 0 / 1 |" in md  # one run: nothing pooled
    (env,) = learning_curves(labelled(runs))
    assert sorted(c.algorithm for c in env.curves) == sorted(names) and all(c.runs == 1 for c in env.curves)


def test_every_curve_of_a_panel_has_a_colour_of_its_own():
    """The paper's algorithms keep their colours; the cloned variant and rows named for a
    learner take others, never one of those (matplotlib's cycle would repeat them)."""
    from hacaudit.audit.results.curves import COLOURS, curve_colours

    names = ["hac-general-teacher", "hac-general-teacher+bc", "hac-general", "hac",
             "hac-general-teacher (SAC)", "hac-general-teacher (TD3)"]
    colours = curve_colours(names)
    assert colours[0] == COLOURS["hac-general-teacher"] and colours[3] == COLOURS["hac"]
    assert len(set(colours)) == len(names) and None not in colours
