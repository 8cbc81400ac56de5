"""What the CLI tests share: invoking ``hacaudit`` in-process, and the one-line error rule."""

from __future__ import annotations

from hacaudit_cli.main import app
from typer.testing import CliRunner

runner = CliRunner()


def invoke(*args):
    """``hacaudit ARGS...`` in-process (arguments may be paths or numbers)."""
    return runner.invoke(app, [str(a) for a in args])


def is_one_line_error(text: str) -> bool:
    text = text.strip()
    return text.startswith("error:") and "\n" not in text and "Traceback" not in text


def one_line_error(result) -> bool:
    """stderr is one line starting with ``error:``, without a traceback."""
    return is_one_line_error(result.stderr)


def one_line_error_in_output(result) -> bool:
    """The same rule on the whole output (stdout and stderr together)."""
    return is_one_line_error(result.output)
