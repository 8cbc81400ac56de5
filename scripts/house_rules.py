"""The house's size rules: no module over 400 lines, no function over 80, under hacaudit/
and cli/ (tests and generated code aside). Prints each breach; exits 1 when there is one.

    python scripts/house_rules.py
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 80
GENERATED = ("_pb2.py",)


def breaches(root: Path = ROOT) -> list[str]:
    found = []
    for folder in ("hacaudit", "cli"):
        for path in sorted((root / folder).rglob("*.py")):
            if path.name.endswith(GENERATED):
                continue
            text = path.read_text()
            rel = path.relative_to(root)
            lines = len(text.splitlines())
            if lines > MAX_MODULE_LINES:
                found.append(f"{rel}: {lines} lines (at most {MAX_MODULE_LINES})")
            for node in ast.walk(ast.parse(text)):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    n = node.end_lineno - node.lineno + 1
                    if n > MAX_FUNCTION_LINES:
                        found.append(f"{rel}:{node.lineno} {node.name}: {n} lines (at most {MAX_FUNCTION_LINES})")
    return found


if __name__ == "__main__":
    out = breaches()
    print("\n".join(out) or "no breach")
    sys.exit(1 if out else 0)
