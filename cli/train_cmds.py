"""``train`` and ``config show``: a run's config from its flags, training, and the summary."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import typer
from hacaudit_cli.flags import ENV_IDS, PRESET_HELP, config_from_flags, with_env_ids
from hacaudit_cli.terminal import (
    EXIT_FAULT,
    EXIT_INTERRUPTED,
    NUMERICS_HELP,
    err,
    eval_line,
    exit_codes,
    missed,
    out,
    progress,
    say,
    use_numerics,
    warn,
)
from rich.markup import escape


@with_env_ids
@exit_codes
def train(
    config: Path | None = typer.Option(None, "--config", "-c", help="A TOML config file (hacaudit config show ENV prints one); the options below override it."),
    env: str | None = typer.Option(None, help="Env id: a built-in one, any registered gymnasium env with Box spaces (its goal space is then derived; module:Name-v0 imports module first), or module:factory, a function of yours that makes the env. "
                              f"Default: {ENV_IDS.DEFAULT}."),
    teacher: str | None = typer.Option(None, help="heuristic, none, module:callable, or sb3:PATH.zip[?vecnormalize=STATS.pkl] (a Stable-Baselines3 model, loaded without running code from it). Default: heuristic."),
    algo: str | None = typer.Option(None, "--algo", help="hac-general-teacher (the paper's: no cloning of the teacher), hac-general-teacher+bc (also clones the teacher: the LunarLander and Pendulum defaults), hac-general (no teacher) or hac (the original HAC baseline: state-only goals, the env's end goal, no teacher). Default: the config's own."),
    preset: str | None = typer.Option(None, "--preset", help=PRESET_HELP),
    seed: int | None = typer.Option(None, help="Seeds the env, the networks and every random choice. Default: 0."),
    steps: int | None = typer.Option(None, help="Training budget in env steps (teacher steps count)."),
    max_wall: float | None = typer.Option(None, help="Training budget in wall-clock seconds."),
    out_dir: Path | None = typer.Option(None, "--out", help="Run folder (default: a new folder under runs/)."),
    eval_episodes: int | None = typer.Option(None, help="Episodes of the final evaluation."),
    no_log: bool = typer.Option(False, "--no-log", help="Do not record train.mcap / eval.mcap."),
    overwrite: bool = typer.Option(False, help="Replace existing outputs in the run folder."),
    threads: int | None = typer.Option(None, help="torch threads (one per process is fastest on small CPUs). Default: 1."),
    numerics: str | None = typer.Option(None, "--numerics", help=NUMERICS_HELP),
    settings: list[str] = typer.Option([], "--set", help="Any config field, e.g. --set hac.H=10 (repeatable; applied last)."),
    tensorboard: Path | None = typer.Option(None, "--tensorboard", help="Also write TensorBoard scalars into this folder (needs: pip install \"hacaudit\\[tensorboard]\")."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar; print only the summary."),
    resume: Path | None = typer.Option(None, "--resume", help="Continue the killed or interrupted run in this folder from its last resume.pt, with its own config (no other option but --quiet, --tensorboard, and --steps or --max-wall: a new budget, which also trains on a run that ended on its budget; its earlier outputs are kept in RUN/ended-at-STEP/)."),
) -> None:
    """Train HAC-General with Teacher (or --algo); write train.mcap, checkpoint.pt and eval.mcap.

    Example: hacaudit train --env {mountain_car} --teacher heuristic --seed 0

    Example: hacaudit train --algo hac --steps 100000

    Example: hacaudit train --env {lunar_lander} --preset paper   (H = 40, no cloning)

    Example: hacaudit train --config run.toml --seed 3

    Example: hacaudit train --resume runs/x   (after a crash or Ctrl-C)

    Example: hacaudit train --resume runs/x --steps 2000000   (train a finished run further)

    Example: hacaudit train --numerics portable   (the same bits on any CPU with AVX2)
    """
    use_numerics(numerics)
    from hacaudit import runs

    if resume is not None:
        from hacaudit.persist.resume_state import RESUME_STATE, load_resume_state

        _check_resume_alone(resume, {
            "--config": config, "--env": env, "--teacher": teacher, "--seed": seed, "--out": out_dir,
            "--eval-episodes": eval_episodes, "--threads": threads, "--set": settings or None, "--algo": algo, "--preset": preset,
            "--no-log": no_log or None, "--overwrite": overwrite or None})
        cfg, _ = load_resume_state(resume / RESUME_STATE)
        budget = runs.Budget(max_env_steps=steps, max_wall_s=max_wall)
        if steps is not None:  # the progress bar's end
            cfg = replace(cfg, max_env_steps=steps)
        folder, record = resume, True
    else:
        from hacaudit.config import with_settings

        cfg = with_settings(config_from_flags(
            config, env, algo, preset, teacher=teacher, seed=seed, steps=steps, max_wall=max_wall,
            threads=threads, eval_episodes=eval_episodes), settings)
        if algo is not None:
            from hacaudit.algo.registry import check_algorithm

            check_algorithm(cfg, algo)
        folder, record = out_dir or runs.new_run_dir(Path("runs"), cfg), not no_log
    tb = _tensorboard(tensorboard)  # before the progress bar starts: it may fail
    watchers = (*(() if quiet else (progress(cfg.max_env_steps, "train"),)), *tb)
    eval_watchers = (*(() if quiet else (progress(cfg.eval.episodes, "eval", per_episode=True),)),
                     *_tensorboard(tensorboard))
    final = runs.FinalEval(watchers=eval_watchers, on_trained=_say_how_training_ended)
    if resume is not None:
        outcome = runs.resume(folder, budget=budget, final_eval=final, watchers=watchers, warn=warn)
    else:
        outcome = runs.train(cfg, folder, record=record, overwrite=overwrite, final_eval=final,
                             watchers=watchers, warn=warn)
    _say_how_it_ended(outcome, folder, tensorboard, cfg)


def _check_resume_alone(resume: Path, given: dict[str, object]) -> None:
    """``--resume`` takes no config flag (a ``ConfigError`` names the ones given), and a run folder."""
    from hacaudit.errors import ConfigError

    named = [flag for flag, value in given.items() if value is not None]
    if named:
        raise ConfigError(f"--resume continues a run with the config it was started with; "
                          f"leave out {', '.join(named)}")
    if not resume.is_dir():
        raise ConfigError(f"--resume {resume}: not a run folder")


def _tensorboard(folder: Path | None) -> tuple:
    """A TensorBoard sink writing into ``folder``, or none when no folder is given."""
    if folder is None:
        return ()
    from hacaudit.sinks.tensorboard import TensorBoardSink

    return (TensorBoardSink(folder),)


def _say_how_training_ended(outcome) -> None:
    """The line said once training is over, before the final evaluation (if any) starts."""
    p = outcome.progress
    if outcome.trained:
        say(out, f"trained {p.env_steps:,} env steps, {p.episodes} episodes in {outcome.wall_s:.1f} s "
                 f"(stopped: {p.stop_reason})")
    else:
        say(out, f"training had ended ({p.stop_reason}) at {p.env_steps:,} env steps; "
                 "running its final evaluation")


def _say_how_it_ended(outcome, folder: Path, tensorboard: Path | None, cfg) -> None:
    """Say what the run wrote, each line whole (never wrapped: stdout may be a file or a CI
    log), and what to run next; a fault ends the command with exit code 4, an interruption
    with 130."""
    p = outcome.progress
    if outcome.complete:
        say(out, f"nothing to resume: the run in {folder} ended ({p.stop_reason}) at "
                 f"{p.env_steps:,} env steps and was evaluated ({outcome.eval_log})")
        return
    if outcome.fault:
        err.print(f"[red]error:[/red] training stopped: {escape(outcome.fault)}", soft_wrap=True)
        say(out, f"checkpoint (from before the fault): {outcome.checkpoint}")
    elif outcome.interrupted:
        say(out, f"checkpoint: {outcome.checkpoint}")
    if outcome.fault or outcome.interrupted:
        if outcome.train_log:
            say(out, f"log:        {outcome.train_log}")
        raise typer.Exit(EXIT_FAULT if outcome.fault else EXIT_INTERRUPTED)
    result = outcome.final_eval
    say(out, f"evaluation: {eval_line(result, cfg)}")
    for bar in missed(result, cfg):
        say(out, f"missed:     {bar}")
    if outcome.held_out_eval is not None:
        say(out, f"held out:   {eval_line(outcome.held_out_eval, cfg)} (held-out env seeds)")
    for label, path in (("log:", outcome.train_log), ("checkpoint:", outcome.checkpoint),
                        ("evaluation:", outcome.eval_log), ("held out:", outcome.held_out_log),
                        ("probe:", outcome.probe_log)):
        if path:
            say(out, f"{label:<11} {path}")
    if outcome.kept_outputs:
        say(out, f"earlier:    {outcome.kept_outputs} (the outputs of the run's earlier end)")
    if tensorboard is not None:
        say(out, f"tensorboard: {tensorboard}")
    if outcome.eval_log:
        say(out, f"next: hacaudit report {outcome.eval_log}")
        say(out, f"      hacaudit view {outcome.eval_log}")
    else:
        say(out, f"next: hacaudit eval {outcome.checkpoint} --episodes 100 --out {folder}/eval.mcap")


@with_env_ids
@exit_codes
def config_show(
    env: str | None = typer.Argument(None, help=f"A built-in env id, or any registered gymnasium env with Box spaces (default: {ENV_IDS.DEFAULT})."),
    entry_point: str | None = typer.Option(None, "--entry-point", help="An env made by module:factory instead (ENV is then its name)."),
    teacher: str | None = typer.Option(None, help="Teacher to put in the file (default: heuristic for built-in envs, else none)."),
    preset: str | None = typer.Option(None, "--preset", help=PRESET_HELP),
    no_comments: bool = typer.Option(False, "--no-comments", help="Leave out the comment above each key."),
) -> None:
    """Print the full configuration of a run of ENV as a TOML file to start from.

    For a built-in env ({builtin_envs})
    this is its built-in configuration. For any other env the goal space is
    derived, as training would derive it, from the observation space and a short
    seeded rollout (said on stderr).

    Example: hacaudit config show {pendulum} > pendulum.toml && hacaudit train --config pendulum.toml

    Example: hacaudit config show {lunar_lander} --preset paper   (the paper's setting)
    """
    from hacaudit import runs as run
    from hacaudit.config.files import to_toml

    factory = entry_point
    if not factory and env and ":" in env:
        from hacaudit.envs.registry import spec_from_arg

        factory = spec_from_arg(env).entry_point or None  # a registry id stays env
    if factory:
        cfg = run.starting_config(env or "", factory, teacher, warn=warn)
    else:
        from hacaudit.config import TrainConfig

        cfg = run.starting_config(env or TrainConfig().env.env_id, "", teacher, warn=warn)
    if preset is not None:
        from hacaudit.config import with_preset

        cfg = with_preset(cfg, preset)
    name = factory or cfg.env.env_id
    header = (f"hacaudit training config for {name}: hacaudit train --config THIS_FILE\n"
              "Printed by hacaudit config show. Every key is optional (left out, it keeps its default);\n"
              "command-line options override the file.")
    sys.stdout.write(to_toml(cfg, header=header, comments=not no_comments))
