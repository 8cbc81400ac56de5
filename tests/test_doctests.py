"""The examples in hacaudit's docstrings run, against the installed package (editable or not)."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import hacaudit

MODULES = sorted(m.name for m in pkgutil.walk_packages(hacaudit.__path__, "hacaudit."))


def test_some_modules_have_examples():
    finder = doctest.DocTestFinder()
    examples = sum(len(t.examples) for m in MODULES for t in finder.find(importlib.import_module(m)))
    assert examples >= 10 and len(MODULES) > 30, (examples, len(MODULES))


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    result = doctest.testmod(importlib.import_module(name), verbose=False, report=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples in {name} failed"
