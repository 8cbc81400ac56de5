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
    from hacaudit import run

    cfg = dataclasses.replace(run.starting_config(spec["env"]), seed=spec["seed"])
    if steps is not None:
        cfg = dataclasses.replace(cfg, max_env_steps=steps)
    folder = out_root / spec["folder"]
    with tempfile.TemporaryDirectory() as tmp:
        outcome = run.train(cfg, Path(tmp), overwrite=True, final_eval=False)
        if outcome.fault or outcome.interrupted:
            raise SystemExit(f"error: training {spec['env']} stopped: {outcome.fault or 'interrupted'}")
        if folder.exists():
            shutil.rmtree(folder)
        folder.mkdir(parents=True)
        shutil.copy(outcome.checkpoint, folder / run.CHECKPOINT)
        if keep_train_log:
            shutil.copy(Path(tmp) / run.TRAIN_LOG, folder / run.TRAIN_LOG)
    result = run.evaluate_checkpoint(folder / run.CHECKPOINT, folder / run.EVAL_LOG,
                                     episodes=spec["eval_episodes"], overwrite=True)
    p = outcome.progress
    return dict(env=spec["env"], folder=spec["folder"], seed=cfg.seed, steps=p.env_steps, budget=cfg.max_env_steps,
                stop=p.stop_reason, ret=result.mean_return, reach=result.mean_reach_rate,
                episodes=result.episodes)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", choices=["mountaincar", "lunarlander"], help="regenerate one env's samples")
    ap.add_argument("--lunar-steps", type=int, default=None,
                    help="LunarLander training budget (default: the built-in config's)")
    ap.add_argument("--out", type=Path, default=OUT, help="folder to write (default: sample_logs/)")
    args = ap.parse_args(argv)
    if args.lunar_steps is not None and args.lunar_steps <= 0:
        print("error: --lunar-steps must be positive", file=sys.stderr)
        return 2
    made = []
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
    return 0


if __name__ == "__main__":
    sys.exit(main())
