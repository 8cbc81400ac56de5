"""Regenerate sample_logs/: small real logs and the checkpoints that made them.

    python scripts/make_sample_logs.py                    # both envs (a few minutes on 2 cores)
    python scripts/make_sample_logs.py --only mountaincar

* ``sample_logs/mountaincar/``: a MountainCar training run with the heuristic teacher
  (``train.mcap``), its checkpoint, and a deterministic 100-episode evaluation with a
  plan at every step (``eval.mcap``).
* ``sample_logs/lunarlander/``: a LunarLander checkpoint and a deterministic
  evaluation of it with a plan at every step (``eval.mcap``, a few episodes, to keep
  the file small). Its training log is not kept (it would be large).

Both trainings use the built-in configuration of their env (``hacaudit config show
ENV``) and only the seed given here, so the samples follow the defaults whenever those
change: re-run this script after tuning an env. ``--lunar-steps`` shortens the
LunarLander training for a quick look; samples committed to the repository are made
without it. One torch thread; deterministic for a seed (wall times aside).
"""

from __future__ import annotations

import argparse
import dataclasses
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "sample_logs"

MOUNTAIN_CAR = dict(env="MountainCarContinuous-v0", folder="mountaincar", seed=1, eval_episodes=100)
LUNAR_LANDER = dict(env="LunarLander-v3", folder="lunarlander", seed=0, eval_episodes=5)


def make(spec: dict, out_root: Path, keep_train_log: bool, steps: int | None = None) -> dict:
    """Train ``spec['env']`` on its built-in config; keep the checkpoint and the logs asked for."""
    from hacaudit import runs

    cfg = dataclasses.replace(runs.starting_config(spec["env"]), seed=spec["seed"])
    if steps is not None:
        cfg = dataclasses.replace(cfg, max_env_steps=steps)
    folder = out_root / spec["folder"]
    with tempfile.TemporaryDirectory() as tmp:
        outcome = runs.train(cfg, Path(tmp), overwrite=True, final_eval=False)
        if outcome.fault or outcome.interrupted:
            raise SystemExit(f"error: training {spec['env']} stopped: {outcome.fault or 'interrupted'}")
        if folder.exists():
            shutil.rmtree(folder)
        folder.mkdir(parents=True)
        shutil.copy(outcome.checkpoint, folder / runs.CHECKPOINT)
        if keep_train_log:
            shutil.copy(Path(tmp) / runs.TRAIN_LOG, folder / runs.TRAIN_LOG)
    result = runs.evaluate_checkpoint(folder / runs.CHECKPOINT, folder / runs.EVAL_LOG,
                                     episodes=spec["eval_episodes"], overwrite=True)
    p = outcome.progress
    return dict(env=spec["env"], folder=spec["folder"], seed=cfg.seed, steps=p.env_steps, budget=cfg.max_env_steps,
                stop=p.stop_reason, ret=result.mean_return, reach=result.mean_reach_rate,
                episodes=result.episodes)


def describe(folder: Path) -> str:
    """A README line about one sample folder, read from its files."""
    from hacaudit.algo.registry import algorithm_name
    from hacaudit.events import EvalResult
    from hacaudit.persist.checkpoint import load_checkpoint
    from hacaudit.recording import LogReader

    cfg, state = load_checkpoint(folder / "checkpoint.pt")
    prog = state["progress"]
    result = [e for e in LogReader(folder / "eval.mcap").events(EvalResult)][-1]
    files = ", ".join(f"`{f.name}` ({f.stat().st_size / 1e6:.1f} MB)" for f in sorted(folder.iterdir()))
    weak = ""
    if result.mean_return < cfg.env.solved_return:
        weak = (f" Below the solved return ({cfg.env.solved_return:g}): the built-in defaults do not solve "
                "this env in their budget yet; regenerate once they do.")
    return (f"- `{folder.name}/`: {cfg.env.env_id}, {algorithm_name(cfg)}, seed {cfg.seed}, trained "
            f"{int(prog['env_steps']):,} of {cfg.max_env_steps:,} env steps (stopped: {prog.get('stop_reason', '?')}). "
            f"Evaluation without the teacher over {result.episodes} episodes: mean return "
            f"{result.mean_return:.2f}, goal reach {result.mean_reach_rate:.1%}.{weak} Files: {files}.\n"
            f"  {explanations(folder / 'eval.mcap')}")


def explanations(eval_log: Path) -> str:
    """The explanation figures of a sample's evaluation, each share with its interval and n."""
    from hacaudit.audit.engine.aggregate import audit_log

    r = audit_log(eval_log)

    def share(e) -> str:
        if e is None or e.value is None:
            return "not enough data"
        interval = f" [{e.low:.1%}, {e.high:.1%}]" if e.low is not None else ""
        return f"{e.value:.1%}{interval} (n = {e.n:,})"

    lead = r.goal_lead.by_proposer.get("agent")
    at = {a.k: a.realised for a in r.reliability.per_k}
    horizon, alone = r.plan_horizon.steps.median, r.plan_horizon.to_last_goal.median
    return (f"Explanations (`hacaudit report`, the agent's goals, 95% intervals): non-trivial goals "
            f"reached {share(lead.reach_nontrivial if lead else None)}; goals already satisfied when "
            f"proposed {share(lead.trivial if lead else None)}; plan goal 2 realised in order and in time "
            f"{share(at.get(2))}, goal 3 {share(at.get(3))}; median plan horizon "
            f"{'—' if horizon is None else f'{horizon:.0f}'} env steps, "
            f"{'—' if alone is None else f'{alone:.0f}'} to the last goal alone (H = {r.meta.H}).")


README = """# Sample logs

Real hacaudit logs and the checkpoints that made them, regenerated by
`python scripts/make_sample_logs.py` (from the repository root). Both trainings use
the built-in configuration of their env and a fixed seed; regenerate after the
defaults change. Start here:

    hacaudit report sample_logs/mountaincar/eval.mcap
    hacaudit report sample_logs/mountaincar/train.mcap
    hacaudit explain sample_logs/mountaincar/checkpoint.pt --state -0.5,0.0
    hacaudit report sample_logs/lunarlander/eval.mcap
    hacaudit view sample_logs/lunarlander/eval.mcap

"""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", choices=["mountaincar", "lunarlander"], help="regenerate one env's samples")
    ap.add_argument("--lunar-steps", type=int, default=None,
                    help="LunarLander training budget (default: the built-in config's)")
    ap.add_argument("--out", type=Path, default=OUT, help="folder to write (default: sample_logs/)")
    ap.add_argument("--readme-only", action="store_true", help="only rewrite sample_logs/README.md from the files")
    args = ap.parse_args(argv)
    if args.lunar_steps is not None and args.lunar_steps <= 0:
        print("error: --lunar-steps must be positive", file=sys.stderr)
        return 2
    made = []
    if args.readme_only:
        args.only = "none"
    if args.only in (None, "mountaincar"):
        made.append(make(MOUNTAIN_CAR, args.out, keep_train_log=True))
    if args.only in (None, "lunarlander"):
        made.append(make(LUNAR_LANDER, args.out, keep_train_log=False, steps=args.lunar_steps))
    for m in made:
        files = sorted((args.out / m["folder"]).iterdir())
        size = sum(f.stat().st_size for f in files) / 1e6
        print(f"{m['env']} seed {m['seed']}: trained {m['steps']:,} of {m['budget']:,} env steps "
              f"(stopped: {m['stop']}); evaluation over {m['episodes']} episodes: mean return "
              f"{m['ret']:.2f}, goal reach {m['reach']:.1%}; {size:.1f} MB in {args.out / m['folder']}")
    lines = [describe(args.out / spec["folder"]) for spec in (MOUNTAIN_CAR, LUNAR_LANDER)
             if (args.out / spec["folder"] / "eval.mcap").is_file()]
    (args.out / "README.md").write_text(README + "\n".join(lines) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
