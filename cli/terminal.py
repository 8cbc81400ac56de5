"""What every command shares: the consoles, the exit codes and the one error decorator.

Command modules import from here, never from :mod:`hacaudit_cli.main`, which only
assembles them. Importing this module loads typer and rich, not the library: ``--help``
answers without numpy, and the log-only commands start without torch.
"""

from __future__ import annotations

import functools
import math
import os
import sys

import typer
from rich.console import Console
from rich.markup import escape

EXIT_OK, EXIT_CHECK_FAILED, EXIT_USAGE, EXIT_UNREADABLE, EXIT_FAULT, EXIT_WRITE_FAILED = 0, 1, 2, 3, 4, 5
EXIT_INTERRUPTED = 130

err = Console(stderr=True, highlight=False)
out = Console(highlight=False)


def missed(result, cfg) -> list[str]:
    """The bars of ``cfg`` (a TrainConfig) that the evaluation ``result`` misses: empty when
    it is solved, the one meaning of the word (:func:`hacaudit.solved.missed_bars`)."""
    from hacaudit.solved import missed_bars

    return missed_bars(result, cfg.env.solved_return, cfg.eval)


def eval_line(result, cfg) -> str:
    """One evaluation (an EvalResult) in words: return, goal reach (and of the goals not
    satisfied at proposal, where the log counts them), plan goals 2 and 3 realised (where
    the evaluation made plans), solved or not (by the bars of ``cfg``, the run's config)."""
    hard = plans = ""
    if result.nontrivial_goals:
        hard = (f" ({result.nontrivial_reach_rate:.1%} of the {result.nontrivial_goals:,} goals not "
                f"satisfied at proposal)")
    came = [f"{k} {result.reliability(k):.1%} (n = {result.plan_goals_evaluated[k - 1]:,})"
            for k in (2, 3) if not math.isnan(result.reliability(k))]
    if came:
        plans = f", plan goal {', goal '.join(came)} realised"
    return (f"mean return {result.mean_return:.2f} ± {result.std_return:.2f} over {result.episodes} episodes, "
            f"goal reach {result.mean_reach_rate:.1%}{hard}{plans}, {'not solved' if missed(result, cfg) else 'solved'}")


NUMERICS_HELP = ("fast (this machine's fastest code paths: the same bits on the same CPU model) or "
                 "portable (the same bits on any x86-64 CPU with AVX2, Intel or AMD; slower: docs/robustness.md's "
                 "faults table says how much). Default: $HACAUDIT_NUMERICS, else fast.")


def use_numerics(mode: str | None) -> None:
    """Run this command in the numerics mode ``mode`` (None: ``$HACAUDIT_NUMERICS``'s, else fast).

    hacaudit reads the mode once, when it is first imported (hacaudit/numerics.py), so the
    variable is set before that; child processes inherit it.
    """
    if mode is not None and "hacaudit" not in sys.modules:
        os.environ["HACAUDIT_NUMERICS"] = mode
    from hacaudit import numerics

    numerics.choose(mode)


def fail(message: str, code: int) -> None:
    """End the command with ``error: MESSAGE`` on stderr and exit code ``code``."""
    err.print(f"[red]error:[/red] {escape(message)}", soft_wrap=True)
    raise typer.Exit(code)


def warn(message: str) -> None:
    """``warning: MESSAGE`` on stderr; the command goes on."""
    err.print(f"[yellow]warning:[/yellow] {escape(message)}", soft_wrap=True)


def say(console: Console, text: str) -> None:
    """One line of plain text: no markup, no highlighting, never wrapped."""
    console.print(text, soft_wrap=True, markup=False, highlight=False)


def exit_code(error: BaseException) -> int | None:
    """The exit code that ends a command on ``error``; None for an error hacaudit did not raise.

    The first match wins: a ``RecordingError`` is an ``OSError`` too, every one of them a
    ``HacauditError``, the usage error that remains.
    """
    from hacaudit import errors

    for kind, code in ((errors.ConfigError, EXIT_USAGE), (errors.OutputExistsError, EXIT_USAGE),
                       (errors.LogError, EXIT_UNREADABLE), (errors.CheckpointError, EXIT_UNREADABLE),
                       (errors.RecordingError, EXIT_WRITE_FAILED), (errors.HacauditError, EXIT_USAGE)):
        if isinstance(error, kind):
            return code
    return None


def _worded(error: Exception) -> str:
    """The one line of an error, with the flag that would get past it where there is one."""
    from hacaudit.errors import OutputExistsError

    if isinstance(error, OutputExistsError) and error.replaceable:
        return f"{error} (pass --overwrite to replace it)"
    return str(error)


def exit_codes(command):
    """Decorate a command so that hacaudit's errors end it as one line and their exit code.

    ``hacaudit.errors`` is imported when an error comes, so that ``--help`` never loads the library.
    """

    @functools.wraps(command)
    def guarded(*args, **kwargs):
        try:
            return command(*args, **kwargs)
        except Exception as e:
            code = exit_code(e)
            if code is None:
                raise
            fail(_worded(e), code)

    return guarded


def progress(total: int, name: str, per_episode: bool = False):
    """The live progress bar on stderr: ``total`` env steps, or episodes when ``per_episode``."""
    from hacaudit_cli.progress import ProgressSink

    return ProgressSink(total, name, per_episode=per_episode, console=err)
