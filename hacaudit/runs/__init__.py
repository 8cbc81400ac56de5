"""Runs: what ``hacaudit train``, ``eval``, ``explain`` and ``sweep`` do, as a library.

* :mod:`~hacaudit.runs.setup`: a run's env, agent, teacher and starting config;
* :mod:`~hacaudit.runs.training`: training into a run folder, then its final evaluation;
* :mod:`~hacaudit.runs.resuming`: continuing a killed or interrupted run, or one whose budget is raised;
* :mod:`~hacaudit.runs.evaluation`: evaluating a checkpoint;
* :mod:`~hacaudit.runs.explanation`: a plan from a given state, from a checkpoint;
* :mod:`~hacaudit.runs.sweep`: many runs (algorithms x seeds), each in a process of its own;
* :mod:`~hacaudit.runs.folders`: what a run folder holds.

The names below are the API the command layer calls.
"""

from hacaudit.run_files import CHECKPOINT, EVAL_LOG, TRAIN_LOG
from hacaudit.runs.evaluation import HELD_OUT_SEEDS, evaluate_checkpoint
from hacaudit.runs.folders import new_run_dir
from hacaudit.runs.resuming import Budget, resume
from hacaudit.runs.setup import build_agent, make_env, prepare, run_started, starting_config
from hacaudit.runs.training import FinalEval, TrainOutcome, train

__all__ = [
    "CHECKPOINT", "EVAL_LOG", "HELD_OUT_SEEDS", "TRAIN_LOG", "Budget", "FinalEval", "TrainOutcome", "build_agent",
    "evaluate_checkpoint", "make_env", "new_run_dir", "prepare", "resume", "run_started", "starting_config",
    "train",
]
