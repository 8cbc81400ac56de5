"""The Layout section of docs/architecture.md lists every folder and module of the tree, and nothing else."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The folders whose every module (and every subfolder, and every page under docs/) the Layout lists.
COVERED = ("hacaudit", "cli", "schemas", "benchmarks", "scripts", "docs")


def layout_entries() -> set[str]:
    """The paths the Layout block names, from its indentation (two spaces a level)."""
    text = (ROOT / "docs" / "architecture.md").read_text()
    block = text.split("## Layout\n", 1)[1].split("```\n", 2)[1]
    entries, parents = set(), []
    for line in block.splitlines():
        m = re.match(r"^( *)(\S+)", line)
        depth, name = len(m.group(1)) // 2, m.group(2)
        parents = parents[:depth]
        path = "/".join([*parents, name.rstrip("/")])
        entries.add(path)
        if name.endswith("/"):
            parents.append(name.rstrip("/"))
    return entries


def tree_entries() -> set[str]:
    found = set()
    for top in COVERED:
        found.add(top)
        for p in (ROOT / top).rglob("*"):
            rel = p.relative_to(ROOT)
            if "__pycache__" in rel.parts or p.name == "__init__.py":
                continue
            if p.is_dir() or p.suffix in {".py", ".sh", ".proto", ".binpb"} or top == "docs":
                found.add(rel.as_posix())
    return found


def test_the_layout_lists_every_folder_and_module():
    listed = layout_entries()
    missing = tree_entries() - listed
    assert not missing, f"docs/architecture.md's Layout leaves out {sorted(missing)}"


def test_the_layout_lists_nothing_that_is_not_there():
    stale = [e for e in layout_entries() if not (ROOT / e).exists()]
    assert not stale, f"docs/architecture.md's Layout lists {stale}, which do not exist"


def test_the_readme_is_a_newcomer_s_page():
    """At most 250 lines; each of the two set-up commands once; the links it gives exist."""
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 250
    for command in ('pip install -c constraints.txt . && hacaudit train',
                    'pip install -c constraints.txt ".[dev]" && bash scripts/install_test_deps.sh && pytest'):
        assert text.count(command) == 1, command
    for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", text):
        if not target.startswith("http"):
            assert (ROOT / target).exists(), target
