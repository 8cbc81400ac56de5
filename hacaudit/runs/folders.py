"""Run folders: fresh folder names and refusing to overwrite (the file names a run writes
there are :mod:`hacaudit.run_files`)."""

from __future__ import annotations

import re
import time
from pathlib import Path

from hacaudit.algo.registry import algorithm_of
from hacaudit.config import TrainConfig
from hacaudit.errors import OutputExistsError, RecordingError


def env_slug(env_id: str) -> str:
    """A short folder-name form of an env id: ``MountainCarContinuous-v0`` -> ``mountaincarcontinuous``."""
    return re.sub(r"[^a-z0-9_]+", "_", env_id.split("-")[0].lower()).strip("_") or "env"


def new_run_dir(root: Path, cfg: TrainConfig) -> Path:
    """A fresh folder under ``root`` named after the env, the algorithm, the seed and the time."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = Path(root) / f"{env_slug(cfg.env.env_id)}-{algorithm_of(cfg).folder_tag}-s{cfg.seed}-{stamp}"
    path, i = base, 1
    while path.exists():
        i += 1
        path = Path(f"{base}-{i}")
    return path


def check_outputs(paths: list[Path], overwrite: bool) -> None:
    """An OutputExistsError for the first of ``paths`` that exists, unless ``overwrite``."""
    if overwrite:
        return
    for p in paths:
        if p.exists():
            raise OutputExistsError(f"{p} exists")


def make_folder(path: Path) -> None:
    """Create the run folder (and its parents); a RecordingError if that cannot be done."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise RecordingError(f"cannot create the run folder {path}: {e.strerror or e}") from None
