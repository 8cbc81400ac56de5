"""The log-only commands never import torch: a report needs the log, not the agent.

Each command runs in a fresh interpreter (``hacaudit_cli.main:run`` with its argv), and
the interpreter then says whether ``torch`` is in ``sys.modules``.
"""

from __future__ import annotations

import subprocess
import sys

import pytest
from synth_logs import golden_episodes, write_log

_DRIVER = """
import sys
from hacaudit_cli import main
sys.argv = ["hacaudit"] + sys.argv[1:]
code = 0
try:
    main.run()
except SystemExit as e:
    code = e.code or 0
print("TORCH" if "torch" in sys.modules else "NO-TORCH", code)
"""


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    return write_log(tmp_path_factory.mktemp("imports") / "eval.mcap", golden_episodes())


@pytest.mark.parametrize("args", [
    ["report", "{log}", "--format", "json"],
    ["check", "{log}", "--min-reach-rate", "0.0"],
    ["compare", "{log}", "{log}"],
    ["view", "{log}", "--save", "{out}"],
])
def test_the_log_only_commands_never_import_torch(log, tmp_path, args):
    argv = [a.format(log=log, out=tmp_path / "v.rrd") for a in args]
    r = subprocess.run([sys.executable, "-c", _DRIVER, *argv], capture_output=True, text=True,
                       timeout=300)
    last = r.stdout.strip().splitlines()[-1]
    assert last.startswith("NO-TORCH"), (last, r.stderr[-2000:])
    assert last.split()[1] in ("0", "1"), r.stderr[-2000:]  # ran (a check may fail: exit 1)
