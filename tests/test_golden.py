"""The golden logs: short runs recorded through the command line before the code was
reshaped (tests/golden/record.py). Recording them again must give the same decoded events
and the same reports, wall-clock, version and path fields aside. A change that alters
behaviour on purpose re-records them (``python tests/golden/record.py tests/golden/files``)
and says why in its commit.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / "golden"))
import record  # noqa: E402

from hacaudit.recording import LogReader  # noqa: E402

GOLDEN = Path(__file__).parent / "golden" / "files"
#: fields that say when, where or with what a file was written, not what happened
WALL_FIELDS = {"wall_time_unix", "wall_s", "versions"}
REPORT_WALL_KEYS = {"wall_s", "wall_time_unix", "versions", "elapsed_s"}
#: Config fields added since the golden logs were recorded, each with a default that keeps
#: the old behaviour (a logged config has them; a golden one does not). Left out of the
#: comparison of ``RunStarted.config_json`` on both sides; everything else in it counts.
ADDED_CONFIG_KEYS = tuple(
    ("hac", level, key) for level in ("top", "bottom")
    for key in ("smooth_weight", "smooth_noise", "consistency_weight", "lead_weight", "min_lead")
) + (("hac", "updates_per_episode"),) + tuple(
    ("eval", key) for key in ("min_nontrivial_reach_rate", "min_reliability_k2", "min_reliability_k3",
                              "held_out_episodes", "probe_samples", "return_confidence"))


#: What schema 1.6 added to every log since the golden logs were recorded (schema 1.5): the
#: typed goal space of ``RunStarted`` (and the version that says so). Left out of the
#: comparison of ``RunStarted`` on both sides and checked on its own against the run's config
#: (test_the_added_goal_space_is_the_configs); everything else in the event counts.
ADDED_RUN_FIELDS = {"goal_space": None, "schema_version": "1.5"}
#: What the report added since (``meta``): the goal space the figures used, the claims the audit
#: corrected (none in hacaudit's own logs: checked), and H now said to come from the goal space.
ADDED_META_KEYS = ("goal_space", "corrections")


#: Report fields added (or given their one meaning) since the golden reports were written:
#: the verdict fields. Left out of the comparison on both sides; every other figure counts.
#: ``evals.last_missed``: the bars of the run's config its last evaluation missed
#: (``evals.last_solved`` now means none was missed; no golden report changes by it);
#: ``summary``: the verdict that opens the report (hacaudit/audit/engine/summary.py);
#: ``reach.missed_on_reward``: goals missed on their reward alone, every goal dim reached;
#: ``reach.per_episode_ci``: the headline's mean per-episode rate as a share with a bounded
#: interval (the binomial floor: no interval of zero width), what the gate and the verdict use.
ADDED_REPORT_KEYS = (("evals", "last_missed"), ("summary",), ("reach", "missed_on_reward"),
                     ("reach", "per_episode_ci"))


def without(data: dict, paths) -> dict:
    """``data`` with the keys at ``paths`` (tuples of keys) removed, where they are."""
    for path in paths:
        table = data
        for key in path[:-1]:
            table = table.get(key, {}) if isinstance(table, dict) else {}
        if isinstance(table, dict):
            table.pop(path[-1], None)
    return data


def without_added_keys(config_json: str) -> dict:
    return without(json.loads(config_json), ADDED_CONFIG_KEYS)


def masked(value):
    """``value`` with the wall-clock and version fields replaced by a marker."""
    if type(value).__name__ == "RunStarted":
        value = dataclasses.replace(value, config_json=json.dumps(without_added_keys(value.config_json),
                                                                  sort_keys=True), **ADDED_RUN_FIELDS)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {type(value).__name__: {f.name: "<wall>" if f.name in WALL_FIELDS else masked(getattr(value, f.name))
                                       for f in dataclasses.fields(value)}}
    if isinstance(value, dict):
        return {k: "<wall>" if k in REPORT_WALL_KEYS else masked(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [masked(v) for v in value]
    if hasattr(value, "tolist"):
        return value.tolist()
    return value


def canonical(value) -> str:
    """One line of JSON (NaN written as NaN, so it equals itself; enums by name)."""
    return json.dumps(masked(value), default=str, sort_keys=True)


def events(path: Path) -> list[str]:
    return [canonical(e) for e in LogReader(path).events()]


def report(path: Path) -> str:
    data = json.loads(path.read_text())
    meta = data.get("meta", {})
    for key in ADDED_META_KEYS:
        meta.pop(key, None)
    if meta.get("H_source") == "goal space":  # the same H, now read from the goal space
        meta["H_source"] = "config"
    if meta.get("schema_version") == "1.6":
        meta["schema_version"] = "1.5"
    return canonical(without(data, ADDED_REPORT_KEYS))


def first_difference(a: list, b: list) -> str:
    for i, (x, y) in enumerate(zip(a, b)):
        if x != y:
            return f"event {i}: {x[:400]} != {y[:400]}"
    return f"{len(a)} events against {len(b)}"


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("golden")
    record.record(out)
    return out


GOLDEN_FILES = sorted(str(p.relative_to(GOLDEN)) for p in GOLDEN.rglob("*") if p.suffix in (".mcap", ".json"))


def test_the_golden_set_is_complete(recorded):
    again = sorted(str(p.relative_to(recorded)) for p in recorded.rglob("*") if p.suffix in (".mcap", ".json"))
    assert again == GOLDEN_FILES
    assert len(GOLDEN_FILES) >= 20


@pytest.mark.parametrize("name", GOLDEN_FILES)
def test_recorded_again_the_same(recorded, name):
    golden, again = GOLDEN / name, recorded / name
    if name.endswith(".mcap"):
        a, b = events(golden), events(again)
        assert a == b, f"{name}: {first_difference(a, b)}"
    else:
        assert report(golden) == report(again), name


def test_masking_keeps_what_happened():
    """The comparison can fail: masking hides the wall-clock fields only, not the figures."""
    path = GOLDEN / "mc" / "eval.mcap"
    evs = list(LogReader(path).events())
    first = [canonical(e) for e in evs]
    step = next(i for i, e in enumerate(evs) if type(e).__name__ == "EnvStep")
    changed = list(evs)
    changed[step] = dataclasses.replace(evs[step], reward=evs[step].reward + 1e-12)
    assert [canonical(e) for e in changed] != first
    assert canonical(dataclasses.replace(evs[0], wall_time_unix=0.0)) == first[0]


@pytest.mark.parametrize("name", [n for n in GOLDEN_FILES if n.endswith(".mcap") and ".probe." not in n])
def test_the_added_goal_space_is_the_configs(recorded, name):
    """What the golden logs now hold beyond the old ones: a goal space that says what the
    config says (env, goal dims, thresholds, H, rest dims, terminal box), and reports that
    read H from it and correct nothing."""
    run = LogReader(recorded / name).metadata
    gs, cfg = run.goal_space, json.loads(run.config_json)
    assert LogReader(GOLDEN / name).metadata.goal_space is None  # recorded before schema 1.6
    assert gs is not None and run.schema_version == "1.6"
    assert gs.env_id == cfg["env"]["env_id"] and list(gs.goal_dims) == cfg["env"]["goal_dims"]
    assert gs.thresholds.tolist() == cfg["env"]["thresholds"] and gs.horizons == (cfg["hac"]["H"],)
    assert list(gs.rest_dims) == cfg["env"]["rest_dims"]
    assert gs.terminal_low.tolist() == cfg["env"]["terminal_low"]
    assert gs.reward_goals is (cfg["algo"] != "hac")
    data = json.loads((recorded / name).with_suffix(".report.json").read_text())
    assert data["meta"]["H_source"] == "goal space" and data["meta"]["corrections"] == []
    assert data["meta"]["goal_space"]["source"] == "log"
