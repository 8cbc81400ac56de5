"""The command layer's imports run one way, and its start loads no library.

* Read from every module of ``cli/`` (module level and inside functions): the imports
  among them form no cycle, and no command module imports ``main``, which assembles
  them.
* In a fresh interpreter, importing ``main`` (all that ``hacaudit --help`` needs) loads
  neither ``hacaudit`` nor numpy nor torch, and then each module imports on its own
  (the command layer's modules forgotten before each).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from graphlib import CycleError, TopologicalSorter
from pathlib import Path

CLI = Path(__file__).resolve().parents[1] / "cli"
PACKAGE = "hacaudit_cli"
MODULES = sorted(f"{PACKAGE}.{p.stem}" for p in CLI.glob("*.py") if p.name != "__init__.py")


def cli_imports(module: str) -> set[str]:
    """The ``hacaudit_cli`` modules that ``module`` imports, wherever the import stands."""
    tree = ast.parse((CLI / f"{module.rpartition('.')[2]}.py").read_text(encoding="utf-8"))
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            found.add(node.module)
            found.update(f"{node.module}.{a.name}" for a in node.names)  # `from pkg import module`
    return {name for name in found if name in MODULES}


GRAPH = {m: cli_imports(m) for m in MODULES}


def test_the_graph_sees_every_module():
    assert {"hacaudit_cli.main", "hacaudit_cli.terminal", "hacaudit_cli.audit_cmds"} <= set(MODULES)
    assert "hacaudit_cli.terminal" in GRAPH["hacaudit_cli.audit_cmds"]


def test_the_cli_imports_form_no_cycle():
    try:
        tuple(TopologicalSorter(GRAPH).static_order())
    except CycleError as e:
        raise AssertionError(f"circular import in the command layer: {e.args[1]}") from None


def test_only_main_knows_main():
    importers = sorted(m for m, deps in GRAPH.items() if "hacaudit_cli.main" in deps)
    assert not importers, f"{importers} import hacaudit_cli.main"


_ALONE = """
import importlib, sys
import hacaudit_cli.main
print(sorted(m for m in ("hacaudit", "numpy", "torch") if m in sys.modules))
for name in sys.argv[1:]:
    for loaded in [m for m in sys.modules if m.startswith("hacaudit_cli")]:
        del sys.modules[loaded]
    importlib.import_module(name)
"""


def test_main_loads_no_library_and_each_module_imports_alone():
    r = subprocess.run([sys.executable, "-c", _ALONE, *MODULES], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip().splitlines()[0] == "[]", r.stdout
