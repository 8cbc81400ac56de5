"""``eval`` and ``explain``: what a trained checkpoint does, in the env and from one state."""

from __future__ import annotations

from pathlib import Path

import typer
from hacaudit_cli.terminal import (
    NUMERICS_HELP,
    eval_line,
    exit_codes,
    missed,
    out,
    progress,
    say,
    use_numerics,
)


@exit_codes
def eval_cmd(
    checkpoint: Path = typer.Argument(..., help="A checkpoint.pt written by hacaudit train."),
    episodes: int = typer.Option(100, help="Deterministic episodes to run."),
    out_path: Path | None = typer.Option(None, "--out", help="Evaluation log (MCAP) to write."),
    overwrite: bool = typer.Option(False, help="Replace an existing --out file."),
    no_plans: bool = typer.Option(False, "--no-plans", help="Do not record a plan at every step."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
    rerun_to: str | None = typer.Option(None, "--rerun", help="Also stream it live to Rerun (needs rerun-sdk): spawn (a new viewer), HOST:PORT or rerun+http:// URL (a running viewer), or FILE.rrd."),
    seed_offset: int | None = typer.Option(None, "--seed-offset", help="Episode i uses env seed OFFSET + i (default: the run's eval.seed_offset, 1,000,000). Training's reset seeds all lie below 2147483648, so an offset of at least that evaluates on seeds training never met."),
    numerics: str | None = typer.Option(None, "--numerics", help=NUMERICS_HELP),
) -> None:
    """Evaluate a checkpoint deterministically, without the teacher, a plan logged at every step.

    Example: hacaudit eval runs/x/checkpoint.pt --episodes 100 --out eval.mcap
    Held out: hacaudit eval runs/x/checkpoint.pt --episodes 200 --seed-offset 2147483648 --out held_out.mcap
    """
    use_numerics(numerics)
    from hacaudit import runs as run

    watchers = () if quiet else (progress(episodes, "eval", per_episode=True),)
    if rerun_to:
        from hacaudit_cli.view_cmds import rerun_watcher

        watchers = (*watchers, rerun_watcher(rerun_to, overwrite))
    result = run.evaluate_checkpoint(checkpoint, out_path, episodes=episodes, overwrite=overwrite,
                                     record=out_path is not None, plans=not no_plans, watchers=watchers,
                                     seed_offset=seed_offset)
    from hacaudit.persist.checkpoint import load_checkpoint

    cfg, _ = load_checkpoint(checkpoint)
    say(out, eval_line(result, cfg))
    for bar in missed(result, cfg):
        say(out, f"missed: {bar}")
    if out_path:
        say(out, f"log: {out_path}")


@exit_codes
def explain(
    checkpoint: Path = typer.Argument(..., help="A checkpoint.pt written by hacaudit train (with --picker: a log of the agent, for its goal space)."),
    state: str = typer.Option(..., help="The full observation, comma-separated, e.g. -0.5,0.0"),
    goals: int = typer.Option(10, help="Most goals in the plan."),
    no_stop: bool = typer.Option(False, "--no-stop", help="Do not stop when the plan stabilises."),
    as_json: bool = typer.Option(False, "--json", help="Print the plan as one JSON document."),
    picker: str | None = typer.Option(None, "--picker", help="module:factory: the plan of any agent's goal picker (the factory returns propose(state)), in the goal space of the log given instead of a checkpoint."),
) -> None:
    """Print the plan the agent would follow from a state, without running the env.

    Example: hacaudit explain runs/x/checkpoint.pt --state -0.5,0.0 --goals 8
    Any agent: hacaudit explain mine.mcap --picker my_agent:make_picker --state -0.5,0.0
    """
    import json

    from hacaudit.runs.explanation import explain_state, explain_with_picker, parse_state

    if picker is not None:
        plan, cfg = explain_with_picker(picker, checkpoint, parse_state(state), goals, stop_when_stable=not no_stop)
    else:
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


def _fmt(values) -> str:
    return "[" + ", ".join(f"{v:.3f}" for v in values) + "]"
