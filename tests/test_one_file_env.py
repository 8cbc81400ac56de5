"""A new built-in env is one new module plus one registry line, and then it trains,
reports and views through the command line like the others.

The test copies the installed package, adds ``tests/data/point_target.py`` as
``hacaudit/envs/point_target.py`` and one line to ``BUILTIN_MODULES`` in
``hacaudit/envs/registry.py``, checks that nothing else differs, and runs
``hacaudit train``, ``report`` and ``view`` on the copy in a subprocess.
"""

from __future__ import annotations

import filecmp
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import hacaudit
from hacaudit.envs.registry import builtin

pytestmark = pytest.mark.slow

HERE = Path(__file__).parent
LINE = '    "hacaudit.envs.pendulum",\n'


def _differences(a: Path, b: Path) -> list[str]:
    """Files that differ between two trees, or are in one only (relative to ``b``)."""
    cmp = filecmp.dircmp(a, b, ignore=["__pycache__"])
    out = [f"{n} (only in the copy)" for n in cmp.right_only] + [f"{n} (missing)" for n in cmp.left_only]
    out += [n for n in cmp.common_files if not filecmp.cmp(a / n, b / n, shallow=False)]
    for sub in cmp.common_dirs:
        out += [f"{sub}/{n}" for n in _differences(a / sub, b / sub)]
    return out


@pytest.fixture(scope="module")
def package(tmp_path_factory) -> Path:
    """A copy of hacaudit with PointTarget-v0 added as a built-in env: the folder to run in."""
    root = tmp_path_factory.mktemp("one_file_env")
    original = Path(hacaudit.__file__).parent
    copy = root / "hacaudit"
    shutil.copytree(original, copy, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(HERE / "data" / "point_target.py", copy / "envs" / "point_target.py")
    registry = copy / "envs" / "registry.py"
    text = registry.read_text()
    assert text.count(LINE) == 1
    registry.write_text(text.replace(LINE, LINE + '    "hacaudit.envs.point_target",\n'))
    assert sorted(_differences(original, copy)) == ["envs/point_target.py (only in the copy)",
                                                    "envs/registry.py"]
    added = set(registry.read_text().splitlines()) - set(text.splitlines())
    assert added == {'    "hacaudit.envs.point_target",'}
    return root


def hacaudit_cli(root: Path, *args) -> subprocess.CompletedProcess:
    """``hacaudit ARGS...`` on the copy (its folder first on sys.path)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(root), str(HERE)])}  # HERE: fake_envs
    return subprocess.run([sys.executable, "-m", "hacaudit_cli.main", *map(str, args)], cwd=root,
                          env=env, capture_output=True, text=True, timeout=600)


def test_the_env_is_not_built_in_without_its_line():
    assert builtin("PointTarget-v0") is None


def test_a_new_env_trains_reports_and_views(package):
    r = hacaudit_cli(package, "config", "show", "PointTargetAlias-v0")
    assert r.returncode == 0, r.stderr
    assert 'env_id = "PointTarget-v0"' in r.stdout and "max_env_steps = 400" in r.stdout

    r = hacaudit_cli(package, "train", "--env", "PointTarget-v0", "--teacher", "heuristic",
                     "--seed", "0", "--out", "run", "-q")
    assert r.returncode == 0, r.stderr
    log = package / "run" / "train.mcap"
    assert log.is_file() and (package / "run" / "eval.mcap").is_file()

    r = hacaudit_cli(package, "report", log, "--format", "json")
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    assert report["meta"]["env_id"] == "PointTarget-v0" and report["meta"]["env_steps"] == 400
    assert report["meta"]["H"] == 10  # the env module's defaults applied
    assert report["teacher"]["teacher"]["count"] > 0  # its heuristic teacher acted

    r = hacaudit_cli(package, "view", log, "--save", "x.rrd")
    assert r.returncode == 0, r.stderr
    assert "no 2D picture" not in r.stderr
    rerun_chunk = pytest.importorskip("rerun.chunk", reason="pip install 'hacaudit[rerun]'")
    static, temporal = set(), set()
    for chunk in rerun_chunk.RrdReader(package / "x.rrd").stream():
        (static if chunk.is_static else temporal).add(chunk.entity_path)
    assert {"/plane/world/target", "/plane/world/bounds"} <= static  # its picture's decorations
    assert {"/plane/world/point", "/plane/world/goal", "/dims/x/state"} <= temporal
