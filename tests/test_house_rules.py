"""The house's size rules hold: no module over 400 lines, no function over 80 (hacaudit/, cli/)."""

from __future__ import annotations

from pathlib import Path

from script_modules import load_script

ROOT = Path(__file__).resolve().parents[1]


def load_rules():
    return load_script("scripts/house_rules.py")


def test_no_module_or_function_is_over_its_size(tmp_path):
    rules = load_rules()
    assert rules.breaches() == []
    # the rule can fail: a long function in a copy of the layout is found
    (tmp_path / "hacaudit").mkdir()
    (tmp_path / "cli").mkdir()
    body = "\n".join(f"    x{i} = {i}" for i in range(90))
    (tmp_path / "hacaudit" / "long.py").write_text(f"def f():\n{body}\n")
    assert [b.split(" ")[0] for b in rules.breaches(tmp_path)] == ["hacaudit/long.py:1"]
