"""Fixtures that the whole suite shares.

``short_run`` is one short real MountainCar training run per session (train.mcap,
  checkpoint.pt, resume.pt, eval.mcap), for the tests that need a trained agent
  or real logs but do not test training itself. Tests read it and never write
  into its folder; one that needs a writable copy copies it. ``pytest`` runs the
  test files in worker processes (pyproject.toml), and each worker's session trains
  its own, the same run by determinism.

The sample logs in sample_logs/ are named once, in tests/samples.py (a module, since
``parametrize`` needs their paths at collection time).

Tests whose point is training itself (determinism, resume, kill, interrupt, a
full disk, non-finite values, custom envs) still train their own agents.

The suite runs in the portable numerics (``HACAUDIT_NUMERICS=portable``, set here before
anything imports hacaudit, and inherited by the processes tests start): the sample logs
and the golden files were recorded in it, and so hold on any CPU with AVX2. The fast
default is tested in processes started for it (tests/test_reproducibility.py).
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import pytest

os.environ["HACAUDIT_NUMERICS"] = "portable"


@dataclasses.dataclass(frozen=True)
class ShortRun:
    cfg: object  #: the TrainConfig given to hacaudit.runs.train
    outcome: object  #: hacaudit.runs.TrainOutcome

    @property
    def folder(self) -> Path:
        return self.outcome.checkpoint.parent


def short_config():
    """1,500 env steps, plans every 50 training steps, a 2-episode final evaluation."""
    from hacaudit.config import EvalConfig, PlanConfig, TrainConfig

    cfg = TrainConfig(
        seed=0,
        max_env_steps=1500,
        eval=EvalConfig(episodes=2, every_episodes=1000),
        plan=PlanConfig(every_train_steps=50),
    )
    top = dataclasses.replace(cfg.hac.top, batch_size=32)
    return dataclasses.replace(cfg, hac=dataclasses.replace(cfg.hac, warmup_steps=300, top=top))


@pytest.fixture(scope="session")
def short_run(tmp_path_factory) -> ShortRun:
    from hacaudit import runs

    cfg = short_config()
    outcome = runs.train(cfg, tmp_path_factory.mktemp("short_run") / "run", final_eval=True)
    return ShortRun(cfg, outcome)

