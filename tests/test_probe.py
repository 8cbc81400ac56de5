"""hacaudit probe (Appendix D.2) and the sensitivity figures of hacaudit report."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import invoke, one_line_error
from synth_logs import golden_episodes
from synth_logs import run_started as synth_run_started
from synth_logs import write_log as write_synth_log
from typer.testing import CliRunner

from hacaudit import runs
from hacaudit.algo.progress import TrainProgress
from hacaudit.audit import audit_log
from hacaudit.audit.engine.aggregate import read_probe_log
from hacaudit.config import TrainConfig
from hacaudit.envs.goals import goal_distance
from hacaudit.envs.mountain_car import MOUNTAIN_CAR
from hacaudit.errors import ConfigError, LogError, OutputExistsError
from hacaudit.events import EnvStep, ProbeResult, RunStarted
from hacaudit.persist.checkpoint import save_checkpoint
from hacaudit.recording import LogReader, McapRecorder
from hacaudit.runs.explanation import explain_state
from hacaudit.runs.probe import companion_path, parse_noise_scales, probe, reservoir

runner = CliRunner()


def make_run(folder: Path, cfg: TrainConfig) -> tuple[Path, Path]:
    """An untrained agent saved as a checkpoint, and a real 1-episode eval log of it."""
    folder.mkdir(parents=True, exist_ok=True)
    env = runs.make_env(cfg)
    agent = runs.build_agent(cfg, env)
    env.close()
    ckpt = folder / "checkpoint.pt"
    save_checkpoint(ckpt, cfg, agent, TrainProgress())
    log = folder / "eval.mcap"
    runs.evaluate_checkpoint(ckpt, log, episodes=1, overwrite=True, plans=False)
    return ckpt, log


@pytest.fixture(scope="module")
def real(tmp_path_factory):
    cfg = TrainConfig(seed=3)
    return (cfg, *make_run(tmp_path_factory.mktemp("real"), cfg))


def probe_events(path: Path) -> tuple[RunStarted, list[ProbeResult]]:
    reader = LogReader(path)
    events = list(reader.events())
    assert isinstance(events[0], RunStarted)
    assert all(isinstance(e, ProbeResult) for e in events[1:])
    return events[0], events[1:]


def same(a, b) -> bool:
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            if not np.array_equal(x, y):
                return False
        elif x != y:
            return False
    return True


# ----------------------------------------------------------------- the probe on a real checkpoint


def test_probe_writes_samples_times_scales_to_the_companion_log(real, tmp_path):
    cfg, ckpt, log = real
    out = probe(ckpt, log, tmp_path / "p.mcap", samples=12, noise_scales=(0.0, 0.5, 1.0), seed=1)
    assert out.samples == 12 and out.env_steps == 999 and len(out.results) == 36
    run_ev, results = probe_events(out.path)
    assert run_ev.kind == "probe" and LogReader(out.path).kind == "probe"
    assert TrainConfig.from_json(run_ev.config_json) == cfg and run_ev.seed == 1
    assert run_ev.env_id == cfg.env.env_id and run_ev.goal_dims == cfg.env.goal_dims
    assert [r.step for r in results] == [i for i in range(12) for _ in range(3)]
    assert [r.noise_scale for r in results] == [0.0, 0.5, 1.0] * 12
    for got, kept in zip(results, out.results, strict=True):
        assert same(got, kept)

    logged = {e.step: e for e in LogReader(log).events(EnvStep)}
    sources = [r.source_step for r in results[::3]]
    assert sources == sorted(set(sources))  # 12 distinct states, in log order
    thr = np.asarray(cfg.env.thresholds)
    dims = list(cfg.env.goal_dims)
    for r in results:
        src = logged[r.source_step]
        assert r.episode == src.episode
        np.testing.assert_array_equal(r.state, src.state)
        np.testing.assert_allclose(r.perturbation, goal_distance(r.perturbed_state[dims], r.state[dims], thr))
        np.testing.assert_allclose(r.goal_change, goal_distance(r.perturbed_goal_state, r.goal_state, thr))
        assert r.beyond_threshold == (r.goal_change >= 1.0)
        assert r.plan_change >= r.goal_change - 1e-12  # the plan's first goal is the goal
        assert 1 <= r.plan_goals <= cfg.plan.max_goals
    # the goal is what the checkpoint's agent proposes from the logged state
    r = results[4]
    plan, _ = explain_state(ckpt, r.state, cfg.plan.max_goals, cfg.plan.stop_when_stable)
    np.testing.assert_allclose(plan.goal_states[0], r.goal_state)
    np.testing.assert_allclose(plan.goal_rewards[0], r.goal_reward)


def test_zero_noise_gives_zero_change(real, tmp_path):
    _, ckpt, log = real
    out = probe(ckpt, log, tmp_path / "p.mcap", samples=10, noise_scales=(0.0, 1.0), seed=0)
    zero = [r for r in out.results if r.noise_scale == 0.0]
    assert len(zero) == 10
    for r in zero:
        np.testing.assert_array_equal(r.perturbed_state, r.state)
        np.testing.assert_array_equal(r.perturbed_goal_state, r.goal_state)
        assert r.perturbed_goal_reward == r.goal_reward
        assert r.goal_change == r.plan_change == r.perturbation == 0.0 and not r.beyond_threshold
    noisy = [r for r in out.results if r.noise_scale == 1.0]
    assert all(r.perturbation > 0 for r in noisy)
    assert any(r.goal_change > 0 for r in noisy)


def test_probe_is_deterministic_for_a_seed(real, tmp_path):
    _, ckpt, log = real
    a = probe(ckpt, log, tmp_path / "a.mcap", samples=8, seed=5)
    b = probe(ckpt, log, tmp_path / "b.mcap", samples=8, seed=5)
    c = probe(ckpt, log, tmp_path / "c.mcap", samples=8, seed=6)
    ea, eb, ec = probe_events(a.path)[1], probe_events(b.path)[1], probe_events(c.path)[1]
    assert len(ea) == 24 and all(same(x, y) for x, y in zip(ea, eb, strict=True))
    assert [x.source_step for x in ea] != [x.source_step for x in ec]


def test_scales_share_one_noise_direction(real, tmp_path):
    _, ckpt, log = real
    out = probe(ckpt, log, tmp_path / "p.mcap", samples=6, noise_scales=(0.25, 1.0), seed=2)
    for small, big in zip(out.results[::2], out.results[1::2], strict=True):
        d_small, d_big = small.perturbed_state - small.state, big.perturbed_state - big.state
        if np.all((big.perturbed_state > [-1.2, -0.07]) & (big.perturbed_state < [0.6, 0.07])):
            np.testing.assert_allclose(d_big, 4 * d_small, rtol=1e-9, atol=1e-15)


def test_only_goal_dims_are_perturbed(tmp_path):
    spec = dataclasses.replace(MOUNTAIN_CAR, goal_dims=(0,), goal_low=(-1.2,), goal_high=(0.5,), thresholds=(0.05,),
                               end_goal=(0.48,), terminal_low=(0.45,), terminal_high=(0.5,), rest_dims=())
    ckpt, log = make_run(tmp_path, TrainConfig(env=spec, seed=1))
    out = probe(ckpt, log, samples=10, noise_scales=(1.0,), seed=0)
    assert out.path == tmp_path / "eval.probe.mcap"
    for r in out.results:
        assert r.perturbed_state[1] == r.state[1]  # velocity: not a goal dim
        assert r.perturbed_state[0] != r.state[0]
        assert r.goal_state.shape == (1,)


def test_a_short_log_is_probed_whole(real, tmp_path):
    _, ckpt, log = real
    out = probe(ckpt, log, tmp_path / "p.mcap", samples=5000, noise_scales=(0.5,))
    assert out.samples == 999 and len(out.results) == 999
    assert [r.source_step for r in out.results] == list(range(999))


def test_reservoir_is_uniform_and_seeded():
    rng = np.random.default_rng(0)
    counts = np.zeros(40)
    for _ in range(4000):
        picked = reservoir(iter(range(40)), 4, rng)
        assert len({i for i, _ in picked}) == 4
        for i, x in picked:
            assert i == x
            counts[i] += 1
    assert abs(counts.mean() - 400) < 1e-9 and counts.min() > 320 and counts.max() < 480
    draw = [reservoir(iter(range(1000)), 7, np.random.default_rng(9)) for _ in range(2)]
    assert draw[0] == draw[1]
    assert reservoir(iter(range(3)), 7, rng) == [(0, 0), (1, 1), (2, 2)]


def test_probe_argument_errors(real, tmp_path):
    _, ckpt, log = real
    with pytest.raises(ConfigError):
        probe(ckpt, log, tmp_path / "p.mcap", samples=0)
    with pytest.raises(ConfigError):
        probe(ckpt, log, tmp_path / "p.mcap", noise_scales=())
    with pytest.raises(ConfigError):
        probe(ckpt, log, tmp_path / "p.mcap", noise_scales=(0.5, -1.0))
    with pytest.raises(ConfigError):
        probe(ckpt, log, log, overwrite=True)  # never over the probed log
    (tmp_path / "exists.mcap").write_bytes(b"x")
    with pytest.raises(OutputExistsError):
        probe(ckpt, log, tmp_path / "exists.mcap")
    assert parse_noise_scales("0.25, 0.5,1") == (0.25, 0.5, 1.0)
    for bad in ("", "a,b", "0.5,0.5", "nan"):
        with pytest.raises(ConfigError):
            parse_noise_scales(bad)


def test_log_of_another_env_is_refused(real, tmp_path):
    _, ckpt, _ = real
    other = write_synth_log(tmp_path / "synth.mcap", golden_episodes())
    with pytest.raises(ConfigError, match="Synthetic-v0"):
        probe(ckpt, other, tmp_path / "p.mcap")


# ----------------------------------------------------------------- the report picks probes up


def test_report_picks_up_the_companion_log(real, tmp_path):
    cfg, ckpt, log = real
    folder = tmp_path / "run"
    folder.mkdir()
    run_log = folder / "eval.mcap"
    run_log.write_bytes(log.read_bytes())
    r = invoke("probe", ckpt, run_log, "--samples", 10, "--noise", "0.5,1")
    assert r.exit_code == 0, r.output
    assert (folder / "eval.probe.mcap").is_file() and "probed 10 of 999" in r.stdout
    assert "Sensitivity (Appendix D.2)" in r.stdout
    again = invoke("probe", ckpt, run_log, "--samples", 10)
    assert again.exit_code == 2 and one_line_error(again)  # exists: --overwrite needed
    assert invoke("probe", ckpt, run_log, "--samples", 10, "--noise", "0.5,1", "--overwrite").exit_code == 0

    text = invoke("report", run_log, "--full")
    assert text.exit_code == 0, text.output
    assert "mean / unit" in text.stdout and "20 probes of 10 logged states" in text.stdout
    assert "eval.probe.mcap" in "".join(text.stdout.split())  # rich may wrap the path
    assert "no probe data" not in text.stdout
    md = invoke("report", run_log, "--format", "markdown")
    assert "| goal >= 1 thr. |" in md.stdout and "| length changed | reward change, median |" in md.stdout
    js = invoke("report", run_log, "--format", "json")
    data = json.loads(js.stdout)
    assert data["schema"] == "hacaudit.report/3"
    sens = data["sensitivity"]
    assert sens["available"] and sens["probes"] == 20 and sens["samples"] == 10
    assert sens["source"] == str(folder / "eval.probe.mcap")
    assert [s["noise_scale"] for s in sens["per_scale"]] == [0.5, 1.0]
    assert all(s["n"] == 10 and s["goal_beyond"]["total"] == 10 for s in sens["per_scale"])
    # the same figures as from the probe's own results
    res = probe(ckpt, run_log, tmp_path / "again.mcap", samples=10, noise_scales=(0.5, 1.0))
    ones = [x for x in res.results if x.noise_scale == 1.0]
    per_unit = [x.goal_change / x.perturbation for x in ones]
    assert sens["per_scale"][1]["per_unit"]["mean"] == pytest.approx(np.mean(per_unit))
    assert sens["per_scale"][1]["per_unit"]["median"] == pytest.approx(np.median(per_unit))
    assert sens["per_scale"][1]["plan_beyond"]["count"] == sum(x.plan_change >= 1 for x in ones)

    # --probe names a probe log explicitly
    explicit = invoke("report", run_log, "--probe", tmp_path / "again.mcap", "--format", "json")
    assert json.loads(explicit.stdout)["sensitivity"]["source"] == str(tmp_path / "again.mcap")


def test_report_without_probe_data_says_how_to_get_it(real):
    _, _, log = real
    report = audit_log(log, companion=True)
    assert not report.sensitivity.available and "no probe data" in report.sensitivity.note
    assert "hacaudit probe" in report.sensitivity.note
    assert not audit_log(log).sensitivity.available


# ----------------------------------------------------------------- hand-computed figures

# (noise scale, goal change, perturbation, plan change) of hand-made probes
HAND = [
    (0.5, 0.2, 0.4, 0.3),  # per unit 0.5
    (0.5, 1.5, 0.5, 1.5),  # per unit 3.0; goal and plan beyond
    (0.5, 0.0, 0.0, 0.0),  # no perturbation: left out of per unit
    (0.5, 0.9, 0.3, 1.2),  # per unit 3.0; plan beyond
    (1.0, 2.0, 1.0, 2.5),  # per unit 2.0; goal and plan beyond
    (1.0, 0.5, 2.0, 0.5),  # per unit 0.25
]


def hand_probes(step0: int = 0) -> list[ProbeResult]:
    out = []
    for i, (scale, gc, pert, pc) in enumerate(HAND):
        sample = i if scale == 0.5 else i - 4
        z = np.zeros(2)
        out.append(ProbeResult(step=step0 + sample, source_step=sample, episode=0, noise_scale=scale,
                               state=np.zeros(3), perturbed_state=np.zeros(3), goal_state=z,
                               goal_reward=-1.0, perturbed_goal_state=z, perturbed_goal_reward=-1.0,
                               goal_change=gc, plan_goals=2, plan_change=pc,
                               beyond_threshold=gc >= 1.0, perturbation=pert))
    return out


def write_probe_log(path: Path, run_ev: RunStarted | None = None) -> Path:
    run_ev = run_ev or dataclasses.replace(synth_run_started(), kind="probe")
    with McapRecorder(path, overwrite=True) as rec:
        rec.emit(run_ev)
        for p in hand_probes():
            rec.emit(p)
    return path


def check_hand_figures(sens) -> None:
    assert sens.available and sens.probes == 6 and sens.samples == 4
    half, one = sens.per_scale
    assert (half.noise_scale, half.n, one.noise_scale, one.n) == (0.5, 4, 1.0, 2)
    assert half.per_unit.n == 3
    assert half.per_unit.mean == pytest.approx(6.5 / 3)
    assert half.per_unit.median == pytest.approx(3.0)
    assert (half.goal_beyond.count, half.goal_beyond.total, half.goal_beyond.share) == (1, 4, 0.25)
    assert (half.plan_beyond.count, half.plan_beyond.share) == (2, 0.5)
    assert half.goal_change.mean == pytest.approx(2.6 / 4)
    assert one.per_unit.n == 2
    assert one.per_unit.mean == pytest.approx(1.125) and one.per_unit.median == pytest.approx(1.125)
    assert one.goal_beyond.share == 0.5 and one.plan_beyond.share == 0.5
    assert one.plan_change.max == 2.5


@pytest.fixture()
def golden_run(tmp_path):
    return write_synth_log(tmp_path / "golden.mcap", golden_episodes())


def test_hand_made_probe_log_gives_hand_computed_figures(golden_run, tmp_path):
    probe_log = write_probe_log(tmp_path / "hand.probe.mcap")
    check_hand_figures(read_probe_log(probe_log))
    report = audit_log(golden_run, probe=probe_log)
    check_hand_figures(report.sensitivity)
    assert report.sensitivity.source == str(probe_log)
    assert report.reach == audit_log(golden_run).reach  # the rest is the log's own


def test_companion_hand_made_and_rendered(golden_run):
    write_probe_log(companion_path(golden_run))
    assert companion_path(golden_run).name == "golden.probe.mcap"
    check_hand_figures(audit_log(golden_run, companion=True).sensitivity)
    assert not audit_log(golden_run).sensitivity.available  # library default: the log only
    r = invoke("report", golden_run, "--full")
    assert r.exit_code == 0, r.output
    assert "6 probes of 4 logged states at 2 noise scale(s)" in r.stdout
    md = invoke("report", golden_run, "--format", "markdown").stdout
    # shares with their Wilson intervals (checked in test_audit_truth); no plan lengths logged here
    assert "| 0.5 | 4 | 2.167 | 3.000 | 25.0% [" in md and "(2/4) | — | — |" in md
    assert "| 1 | 2 | 1.125 | 1.125 | 50.0% [" in md
    data = json.loads(invoke("report", golden_run, "--format", "json").stdout)
    half = data["sensitivity"]["per_scale"][0]
    assert half["per_unit"]["mean"] == pytest.approx(6.5 / 3) and half["plan_beyond"]["share"] == 0.5


def test_probe_topic_inside_the_log_itself(tmp_path):
    path = tmp_path / "with_probes.mcap"
    with McapRecorder(path) as rec:
        rec.emit(synth_run_started())
        for p in hand_probes():
            rec.emit(p)
    sens = audit_log(path).sensitivity
    check_hand_figures(sens)
    assert sens.source == "log" and "the log's /probe topic" in sens.note


def test_companion_of_another_env_is_not_used_but_reported(golden_run):
    other = dataclasses.replace(synth_run_started(), kind="probe", env_id="Other-v0")
    write_probe_log(companion_path(golden_run), other)
    r = invoke("report", golden_run, "--full")
    assert r.exit_code == 0
    assert "warning:" in r.stderr and "Other-v0" in r.stderr
    assert "no probe data" in r.stdout
    explicit = invoke("report", golden_run, "--probe", companion_path(golden_run), "--full")
    assert explicit.exit_code == 3 and one_line_error(explicit)
    with pytest.raises(LogError):
        audit_log(golden_run, probe=companion_path(golden_run))


# ----------------------------------------------------------------- bad input


@pytest.mark.parametrize("broken", ["checkpoint", "log", "not_mcap", "not_checkpoint"])
def test_probe_bad_input_is_one_line_and_exit_3(real, tmp_path, broken):
    _, ckpt, log = real
    junk = tmp_path / "junk.bin"
    junk.write_bytes(b"not a file of ours" * 10)
    args = {
        "checkpoint": (tmp_path / "missing.pt", log),
        "log": (ckpt, tmp_path / "missing.mcap"),
        "not_mcap": (ckpt, junk),
        "not_checkpoint": (junk, log),
    }[broken]
    r = invoke("probe", *args, "--out", tmp_path / "out.mcap")
    assert r.exit_code == 3, r.output
    assert one_line_error(r)
    assert not (tmp_path / "out.mcap").exists()


def test_probe_usage_errors_exit_2(real, tmp_path):
    _, ckpt, log = real
    for extra in (["--samples", "0"], ["--noise", "x"], ["--noise", "-1"], ["--seed", "-1"]):
        r = invoke("probe", ckpt, log, "--out", tmp_path / "o.mcap", *extra)
        assert r.exit_code == 2, (extra, r.output)
        assert one_line_error(r), extra


def test_report_with_a_missing_probe_log_exits_3(golden_run, tmp_path):
    r = invoke("report", golden_run, "--probe", tmp_path / "nope.probe.mcap")
    assert r.exit_code == 3 and one_line_error(r)


def test_help_documents_probe():
    r = invoke("probe", "--help")
    assert r.exit_code == 0
    for words in ("Exit codes", "--samples", "--noise", "--seed", "--overwrite", "--out"):
        assert words in r.stdout
