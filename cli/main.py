"""The ``hacaudit`` command: thin typer commands over the hacaudit library.

Exit codes: 0 ok, 1 check failed, 2 usage or configuration error, 3 unreadable
log or checkpoint, 4 training stopped on a fault (a NaN or infinite value), 5 an
output could not be written (disk full, no permission). Errors are one line on
stderr, never a traceback.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import typer
from rich.console import Console
from rich.markup import escape

from hacaudit.errors import ConfigError, HacauditError, LogError, OutputExistsError, RecordingError

EXIT_OK, EXIT_CHECK_FAILED, EXIT_USAGE, EXIT_UNREADABLE, EXIT_FAULT, EXIT_WRITE_FAILED = 0, 1, 2, 3, 4, 5

HELP = """Goal-based explanations for deep RL agents.

Train a two-level HAC-General agent with a teacher, record every step, goal and
plan into MCAP, and audit the agent from its logs.

Exit codes: 0 ok, 1 check failed, 2 usage or configuration error, 3 unreadable log
or checkpoint, 4 training stopped on a fault (a NaN or infinite value; the checkpoint
is from before it), 5 an output could not be written (disk full, no permission; what
was written is kept), 130 interrupted (Ctrl-C; log finished, checkpoint saved).
"""

app = typer.Typer(help=HELP, add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False)
err = Console(stderr=True, highlight=False)
out = Console(highlight=False)


def fail(message: str, code: int) -> None:
    err.print(f"[red]error:[/red] {escape(message)}", soft_wrap=True)
    raise typer.Exit(code)


def guarded(fn):
    """Run a command body, mapping hacaudit's errors to one line and an exit code."""
    from hacaudit.errors import CheckpointError

    try:
        return fn()
    except (ConfigError, OutputExistsError) as e:
        fail(str(e), EXIT_USAGE)
    except (LogError, CheckpointError) as e:
        fail(str(e), EXIT_UNREADABLE)
    except RecordingError as e:
        fail(str(e), EXIT_WRITE_FAILED)
    except HacauditError as e:
        fail(str(e), EXIT_USAGE)


@app.command()
def train(
    config: Path | None = typer.Option(None, "--config", "-c", help="A TOML config file (hacaudit config show ENV prints one); the options below override it."),
    env: str | None = typer.Option(None, help="Env id: a built-in one, any registered gymnasium env with Box spaces (its goal space is then derived; module:Name-v0 imports module first), or module:factory, a function of yours that makes the env. Default: MountainCarContinuous-v0."),
    teacher: str | None = typer.Option(None, help="heuristic, none, module:callable, or sb3:PATH.zip[?vecnormalize=STATS.pkl] (a Stable-Baselines3 model, loaded without running code from it). Default: heuristic."),
    algo: str | None = typer.Option(None, "--algo", help="hac-general-teacher (default), hac-general (no teacher) or hac (the original HAC baseline: state-only goals, the env's end goal, no teacher)."),
    seed: int | None = typer.Option(None, help="Seeds the env, the networks and every random choice. Default: 0."),
    steps: int | None = typer.Option(None, help="Training budget in env steps (teacher steps count)."),
    max_wall: float | None = typer.Option(None, help="Training budget in wall-clock seconds."),
    out_dir: Path | None = typer.Option(None, "--out", help="Run folder (default: a new folder under runs/)."),
    eval_episodes: int | None = typer.Option(None, help="Episodes of the final evaluation."),
    no_log: bool = typer.Option(False, "--no-log", help="Do not record train.mcap / eval.mcap."),
    overwrite: bool = typer.Option(False, help="Replace existing outputs in the run folder."),
    threads: int | None = typer.Option(None, help="torch threads (one per process is fastest on small CPUs). Default: 1."),
    settings: list[str] = typer.Option([], "--set", help="Any config field, e.g. --set hac.H=10 (repeatable; applied last)."),
    tensorboard: Path | None = typer.Option(None, "--tensorboard", help="Also write TensorBoard scalars into this folder (needs: pip install \"hacaudit\\[tensorboard]\")."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar; print only the summary."),
    resume: Path | None = typer.Option(None, "--resume", help="Continue the killed or interrupted run in this folder from its last resume.pt, with its own config (no other option but --quiet and --tensorboard)."),
) -> None:
    """Train HAC-General with Teacher (or --algo); write train.mcap, checkpoint.pt and eval.mcap.

    Example: hacaudit train --env MountainCarContinuous-v0 --teacher heuristic --seed 0

    Example: hacaudit train --algo hac --steps 100000

    Example: hacaudit train --config run.toml --seed 3

    Example: hacaudit train --resume runs/x   (after a crash or Ctrl-C)
    """

    def body():
        from hacaudit import runs as run
        from hacaudit.config import TrainConfig, config_for_env, with_settings
        from hacaudit.config_files import load_config_file
        from hacaudit.envs.registry import spec_from_arg as spec_for
        from hacaudit.persist.resume_state import RESUME_STATE, load_resume_state

        if resume is not None:
            given = [name for name, v in (
                ("--config", config), ("--env", env), ("--teacher", teacher), ("--seed", seed),
                ("--steps", steps), ("--max-wall", max_wall), ("--out", out_dir),
                ("--eval-episodes", eval_episodes), ("--threads", threads), ("--set", settings or None),
                ("--algo", algo),
            ) if v is not None] + [f for f, on in (("--no-log", no_log), ("--overwrite", overwrite)) if on]
            if given:
                raise ConfigError(f"--resume continues a run with the config it was started with; "
                                  f"leave out {', '.join(given)}")
            if not resume.is_dir():
                raise ConfigError(f"--resume {resume}: not a run folder")
            cfg, _ = load_resume_state(resume / RESUME_STATE)
            folder, record = resume, True
        else:
            changes = {}
            if config is not None:
                cfg = load_config_file(config)
                if env is not None:
                    changes["env"] = spec_for(env)
            else:  # the built-in config of the env, its per-env defaults included
                cfg = config_for_env(spec_for(env)) if env is not None else TrainConfig()
            if algo is not None:
                from hacaudit.algo.registry import with_algorithm

                cfg = with_algorithm(dataclasses.replace(cfg, **changes), algo)
                changes = {}
            for name, value in (("teacher", teacher), ("seed", seed), ("max_env_steps", steps),
                                ("max_wall_s", max_wall), ("torch_threads", threads)):
                if value is not None:
                    changes[name] = value
            if eval_episodes is not None:
                changes["eval"] = dataclasses.replace(cfg.eval, episodes=eval_episodes)
            if changes:
                cfg = dataclasses.replace(cfg, **changes)
            cfg = with_settings(cfg, settings)
            folder = out_dir or run.new_run_dir(Path("runs"), cfg)
            record = not no_log
        tb = _tensorboard_sink(tensorboard)
        watchers = () if quiet else (_progress(cfg.max_env_steps, "train"),)
        if tb is not None:
            watchers = (*watchers, tb)
        if resume is not None:
            outcome = run.resume(folder, final_eval=False, watchers=watchers, warn=_warn)
        else:
            outcome = run.train(cfg, folder, record=record, overwrite=overwrite, final_eval=False,
                                watchers=watchers, warn=_warn)
        p = outcome.progress
        if outcome.complete:
            out.print(f"nothing to resume: the run in {folder} ended ({p.stop_reason}) at "
                      f"{p.env_steps:,} env steps and was evaluated ({outcome.eval_log})", soft_wrap=True)
            return
        if outcome.trained:
            out.print(f"trained {p.env_steps:,} env steps, {p.episodes} episodes in {outcome.wall_s:.1f} s "
                      f"(stopped: {p.stop_reason})")
        else:
            out.print(f"training had ended ({p.stop_reason}) at {p.env_steps:,} env steps; "
                      "running its final evaluation")
        if outcome.fault:
            err.print(f"[red]error:[/red] training stopped: {escape(outcome.fault)}", soft_wrap=True)
            out.print(f"checkpoint (from before the fault): {outcome.checkpoint}")
            if outcome.train_log:
                out.print(f"log:        {outcome.train_log}")
            raise typer.Exit(EXIT_FAULT)
        if outcome.interrupted:
            out.print(f"checkpoint: {outcome.checkpoint}")
            if outcome.train_log:
                out.print(f"log:        {outcome.train_log}")
            raise typer.Exit(130)
        ev_watch = () if quiet else (_progress(cfg.eval.episodes, "eval", per_episode=True),)
        if tb is not None:
            ev_watch = (*ev_watch, _tensorboard_sink(tensorboard))
        eval_log = None if no_log else folder / run.EVAL_LOG
        result = run.evaluate_checkpoint(outcome.checkpoint, eval_log, episodes=cfg.eval.episodes,
                                         overwrite=True, record=not no_log, watchers=ev_watch)
        out.print(f"evaluation: mean return {result.mean_return:.2f} ± {result.std_return:.2f} over "
                  f"{result.episodes} episodes, goal reach {result.mean_reach_rate:.1%}, "
                  f"{'solved' if result.solved else 'not solved'}")
        if outcome.train_log:
            out.print(f"log:        {outcome.train_log}")
        out.print(f"checkpoint: {outcome.checkpoint}")
        if eval_log:
            out.print(f"evaluation: {eval_log}")
        if tb is not None:
            out.print(f"tensorboard: {tensorboard}")
        out.print(f"next: hacaudit eval {outcome.checkpoint} --episodes 100 --out my_eval.mcap")

    guarded(body)


def _warn(message: str) -> None:
    err.print(f"[yellow]warning:[/yellow] {escape(message)}", soft_wrap=True)


def _tensorboard_sink(folder: Path | None):
    if folder is None:
        return None
    from hacaudit.sinks.tensorboard import TensorBoardSink

    return TensorBoardSink(folder)


config_app = typer.Typer(help="Config files for hacaudit train --config.", no_args_is_help=True)
app.add_typer(config_app, name="config")


@config_app.command("show")
def config_show(
    env: str | None = typer.Argument(None, help="A built-in env id, or any registered gymnasium env with Box spaces (default: MountainCarContinuous-v0)."),
    entry_point: str | None = typer.Option(None, "--entry-point", help="An env made by module:factory instead (ENV is then its name)."),
    teacher: str | None = typer.Option(None, help="Teacher to put in the file (default: heuristic for built-in envs, else none)."),
    no_comments: bool = typer.Option(False, "--no-comments", help="Leave out the comment above each key."),
) -> None:
    """Print the full configuration of a run of ENV as a TOML file to start from.

    For a built-in env (MountainCarContinuous-v0, LunarLander-v3, Pendulum-v1)
    this is its built-in configuration. For any other env the goal space is
    derived, as training would derive it, from the observation space and a short
    seeded rollout (said on stderr).

    Example: hacaudit config show Pendulum-v1 > pendulum.toml && hacaudit train --config pendulum.toml
    """

    def body():
        from hacaudit import runs as run
        from hacaudit.config_files import to_toml

        factory = entry_point
        if not factory and env and ":" in env:
            from hacaudit.envs.registry import spec_from_arg

            factory = spec_from_arg(env).entry_point or None  # a registry id stays env
        if factory:
            cfg = run.starting_config(env or "", factory, teacher, warn=_warn)
        else:
            cfg = run.starting_config(env or "MountainCarContinuous-v0", "", teacher, warn=_warn)
        name = factory or cfg.env.env_id
        header = (f"hacaudit training config for {name}: hacaudit train --config THIS_FILE\n"
                  "Printed by hacaudit config show. Every key is optional (left out, it keeps its default);\n"
                  "command-line options override the file.")
        sys.stdout.write(to_toml(cfg, header=header, comments=not no_comments))

    guarded(body)


@app.command("eval")
def eval_cmd(
    checkpoint: Path = typer.Argument(..., help="A checkpoint.pt written by hacaudit train."),
    episodes: int = typer.Option(100, help="Deterministic episodes to run."),
    out_path: Path | None = typer.Option(None, "--out", help="Evaluation log (MCAP) to write."),
    overwrite: bool = typer.Option(False, help="Replace an existing --out file."),
    no_plans: bool = typer.Option(False, "--no-plans", help="Do not record a plan at every step."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
    rerun_to: str | None = typer.Option(None, "--rerun", help="Also stream it live to Rerun (needs rerun-sdk): spawn (a new viewer), HOST:PORT or rerun+http:// URL (a running viewer), or FILE.rrd."),
    seed_offset: int | None = typer.Option(None, "--seed-offset", help="Episode i uses env seed OFFSET + i (default: the run's eval.seed_offset, 1,000,000). Training's reset seeds all lie below 2147483648, so an offset of at least that evaluates on seeds training never met."),
) -> None:
    """Evaluate a checkpoint deterministically, without the teacher, a plan logged at every step.

    Example: hacaudit eval runs/x/checkpoint.pt --episodes 100 --out eval.mcap
    Held out: hacaudit eval runs/x/checkpoint.pt --episodes 200 --seed-offset 2147483648 --out held_out.mcap
    """

    def body():
        from hacaudit import runs as run

        watchers = () if quiet else (_progress(episodes, "eval", per_episode=True),)
        if rerun_to:
            from hacaudit_cli.view_cmds import rerun_watcher

            watchers = (*watchers, rerun_watcher(rerun_to, overwrite))
        result = run.evaluate_checkpoint(checkpoint, out_path, episodes=episodes, overwrite=overwrite,
                                         record=out_path is not None, plans=not no_plans, watchers=watchers,
                                         seed_offset=seed_offset)
        out.print(f"mean return {result.mean_return:.2f} ± {result.std_return:.2f} over {result.episodes} "
                  f"episodes, goal reach {result.mean_reach_rate:.1%}, "
                  f"{'solved' if result.solved else 'not solved'}")
        if out_path:
            out.print(f"log: {out_path}")

    guarded(body)


@app.command()
def explain(
    checkpoint: Path = typer.Argument(..., help="A checkpoint.pt written by hacaudit train."),
    state: str = typer.Option(..., help="The full observation, comma-separated, e.g. -0.5,0.0"),
    goals: int = typer.Option(10, help="Most goals in the plan."),
    no_stop: bool = typer.Option(False, "--no-stop", help="Do not stop when the plan stabilises."),
    as_json: bool = typer.Option(False, "--json", help="Print the plan as one JSON document."),
) -> None:
    """Print the plan the agent would follow from a state, without running the env.

    Example: hacaudit explain runs/x/checkpoint.pt --state -0.5,0.0 --goals 8
    """

    def body():
        import json

        from hacaudit.runs.explanation import explain_state, parse_state

        plan, cfg = explain_state(checkpoint, parse_state(state), goals, stop_when_stable=not no_stop)
        dims = list(cfg.env.goal_dims)
        if as_json:
            print(json.dumps({
                "env_id": cfg.env.env_id, "state": plan.state, "goal_dims": dims,
                # a NaN minimum reward (a state-only goal of the HAC baseline) is null
                "goals": [{"state": g, "min_reward": None if r != r else r}
                          for g, r in zip(plan.goal_states, plan.goal_rewards)],
                "stop": plan.stop,
            }))
            return
        out.print(f"{cfg.env.env_id}: plan from state {_fmt(plan.state)} (goal dims {dims})")
        for i, (g, r) in enumerate(zip(plan.goal_states, plan.goal_rewards), 1):
            out.print(f"  g{i}: reach {_fmt(g)}" + ("" if r != r else f" collecting at least {r:.2f}"))
        out.print(f"  ({plan.stop})")

    guarded(body)


def _fmt(values) -> str:
    return "[" + ", ".join(f"{v:.3f}" for v in values) + "]"


def _register_more() -> None:
    from hacaudit_cli import audit_cmds, sweep_cmds, view_cmds

    audit_cmds.register(app)
    view_cmds.register(app)
    sweep_cmds.register(app)


_register_more()


def _progress(total: int, name: str, per_episode: bool = False):
    from hacaudit_cli.progress import ProgressSink

    return ProgressSink(total, name, per_episode=per_episode, console=err)


def run() -> None:
    """Console-script entry point."""
    try:
        app()
    except KeyboardInterrupt:
        err.print("interrupted")
        sys.exit(130)


if __name__ == "__main__":
    run()
