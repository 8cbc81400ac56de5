"""The end of ``train``: the bar an unsolved run missed, the next commands on the run's own
``eval.mcap``, and lines that stdout (not a terminal here) never breaks inside a word.

"Solved" has one meaning everywhere: :func:`hacaudit.solved.passes` (the return,
the reach rate and the run's own bars), in ``train``, ``eval`` and ``report``.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from cli_helpers import invoke

from hacaudit.config import EvalConfig
from hacaudit.events import EvalResult
from hacaudit.solved import missed_bars, passes


@pytest.fixture(scope="module")
def unsolved(tmp_path_factory):
    """A 300-step run of MountainCar: nowhere near solved (its final evaluation: 2 episodes)."""
    folder = tmp_path_factory.mktemp("end") / "run"
    r = invoke("train", "--steps", "300", "--eval-episodes", "2", "--out", folder, "-q")
    assert r.exit_code == 0, r.output
    return folder, r.stdout


def test_an_unsolved_run_names_the_bar_it_missed(unsolved):
    folder, said = unsolved
    line = next(x for x in said.splitlines() if x.startswith("evaluation: mean return"))
    assert line.endswith("not solved")  # the whole evaluation on one line
    missed = next(x for x in said.splitlines() if x.startswith("missed:"))
    assert "eval.min_reach_rate" in missed or "solved return" in missed


def test_the_next_commands_are_on_the_runs_own_eval_log(unsolved):
    folder, said = unsolved
    lines = said.splitlines()
    assert f"next: hacaudit report {folder}/eval.mcap" in lines
    assert f"      hacaudit view {folder}/eval.mcap" in lines
    assert "my_eval.mcap" not in said


def test_no_line_is_broken_inside_a_word(unsolved):
    folder, said = unsolved
    for line in said.splitlines():
        assert not line.endswith(" ") or line.strip() == "", repr(line)  # no wrapped remainder
    assert f"checkpoint: {folder}/checkpoint.pt" in said.splitlines()


def test_report_says_solved_with_the_same_meaning_as_train(unsolved):
    folder, said = unsolved
    data = json.loads(invoke("report", folder / "train.mcap", "--format", "json").stdout)
    evals = data["evals"]
    assert evals["last_solved"] is False
    assert evals["last_missed"]
    text = invoke("report", folder / "train.mcap").stdout
    words = " ".join(text.split())  # the summary's lines joined where the terminal wrapped them
    assert "solved (the run's own bars, point estimates): no; missed" in words
    assert "(eval.min_reach_rate)" in words
    assert "not solved (missed:" in invoke("report", folder / "train.mcap", "--full").stdout


def test_a_return_above_the_bar_with_no_reach_is_not_solved():
    r = EvalResult(step=0, episodes=4, mean_return=95.0, std_return=0.0, mean_reach_rate=0.0,
                   solved=True, returns=np.array([95.0] * 4))
    assert not passes(r, 90.0, EvalConfig())
    assert missed_bars(r, 90.0, EvalConfig()) == ["goal reach 0.0% < 95% (eval.min_reach_rate)"]
    r = EvalResult(step=0, episodes=4, mean_return=80.0, std_return=0.0, mean_reach_rate=1.0,
                   solved=False, returns=np.array([80.0] * 4))
    assert missed_bars(r, 90.0, EvalConfig()) == ["mean return 80.00 < 90 (the env's solved return)"]
