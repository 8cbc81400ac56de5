"""The ``hacaudit`` command: the typer app, and every command registered on it.

The commands live in the ``*_cmds`` modules, which know nothing of this one; the order
of the registrations below is the order ``hacaudit --help`` lists them in.
"""

from __future__ import annotations

import sys

import typer
from hacaudit_cli import agent_cmds, audit_cmds, check_cmds, sweep_cmds, train_cmds, view_cmds
from hacaudit_cli.terminal import EXIT_INTERRUPTED, err
from rich.markup import escape
from typer._click.exceptions import ClickException, NoArgsIsHelpError
from typer.core import TyperGroup

HELP = """Goal-based explanations for deep RL agents.

Train a two-level HAC-General agent with a teacher, record every step, goal and
plan into MCAP, and audit the agent from its logs.

Exit codes: 0 ok, 1 check failed, 2 usage or configuration error, 3 unreadable log
or checkpoint, 4 training stopped on a fault (a NaN or infinite value; the checkpoint
is from before it), 5 an output could not be written (disk full, no permission; what
was written is kept), 130 interrupted (Ctrl-C; log finished, checkpoint saved).
"""

class OneLineErrors(TyperGroup):
    """The ``hacaudit`` group: typer's own usage errors (an unknown option, a value of the
    wrong type, a missing argument) end as one ``error:`` line and exit code 2, as
    hacaudit's own errors do, instead of a framed usage panel."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode, **extra)
        try:
            code = super().main(args, prog_name, complete_var, False, **extra)
        except NoArgsIsHelpError:  # ``hacaudit`` or ``hacaudit config`` alone: the help
            return super().main(args, prog_name, complete_var, True, **extra)
        except ClickException as e:
            ctx = getattr(e, "ctx", None)
            see = f" (see: {ctx.command_path} --help)" if ctx is not None else ""
            err.print(f"[red]error:[/red] {escape(e.format_message())}{see}", soft_wrap=True)
            sys.exit(e.exit_code)
        sys.exit(code if isinstance(code, int) else 0)


app = typer.Typer(help=HELP, add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  cls=OneLineErrors)


def _version(asked: bool) -> None:
    if asked:
        from importlib.metadata import version

        print(f"hacaudit {version('hacaudit')}")
        raise typer.Exit()


@app.callback()
def _main(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="Print hacaudit's version and exit.")) -> None:
    """The options of ``hacaudit`` itself, before a command."""


config_app = typer.Typer(help="Config files for hacaudit train --config.", no_args_is_help=True)
app.add_typer(config_app, name="config")
config_app.command("show")(train_cmds.config_show)
for name, command in (
    ("train", train_cmds.train),
    ("eval", agent_cmds.eval_cmd),
    ("explain", agent_cmds.explain),
    ("report", audit_cmds.report_cmd),
    ("check", check_cmds.check_cmd),
    ("compare", audit_cmds.compare_cmd),
    ("probe", audit_cmds.probe_cmd),
    ("view", view_cmds.view_cmd),
    ("sweep", sweep_cmds.sweep_cmd),
    ("curves", sweep_cmds.curves_cmd),
):
    app.command(name)(command)


def run() -> None:
    """Console-script entry point."""
    try:
        app()
    except KeyboardInterrupt:
        err.print("interrupted")
        sys.exit(EXIT_INTERRUPTED)


if __name__ == "__main__":
    run()
