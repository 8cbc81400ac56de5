"""Where the sample logs are: sample_logs/ (made by scripts/make_sample_logs.py).

A module, not only a fixture, because ``parametrize`` needs the paths when the
tests are collected. Tests read these files and never write into the folder.
"""

from __future__ import annotations

from pathlib import Path

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"
MOUNTAINCAR = SAMPLES / "mountaincar"  #: train.mcap, eval.mcap, checkpoint.pt
LUNARLANDER = SAMPLES / "lunarlander"  #: eval.mcap, checkpoint.pt
