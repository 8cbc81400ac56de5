"""One run of a sweep in a process of its own: ``python -m hacaudit.runs.sweep_worker FOLDER MODE RESULT``.

MODE ``train`` trains the folder's config.json from scratch (replacing what is
there); ``resume`` continues the run in the folder from its resume state, to the
budget of config.json (which may raise that of a run that ended on its budget). Both end
with the final evaluation. The outcome is written to the file RESULT as JSON,
``{"status": "done" | "failed", "error": <error class or "">, "message": <why>}``,
so that the sweep reads errors as data. Warnings and a one-line summary go to
stderr and stdout (the sweep keeps them in train.out).

The worker runs in a session of its own (the sweep forwards Ctrl-C to it). Should the sweep
die without a word (SIGKILL), the worker stops as on Ctrl-C: it finishes its log and saves
its resume state, so that rerunning the sweep goes on. It first unblocks SIGINT and SIGTERM,
which a parent may have blocked and every child inherits blocked (a Ray worker blocks
SIGINT): blocked, the sweep's one Ctrl-C would wait for ever and the run train on.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

from hacaudit.errors import HacauditError

CONFIG_FILE = "config.json"
MODES = ("train", "resume")


def run_one(folder: Path, mode: str) -> dict:
    """Train or resume the run in ``folder``; its outcome as a JSON-ready dict."""
    from hacaudit.config import TrainConfig
    from hacaudit.runs import Budget, resume, train

    try:
        cfg = TrainConfig.from_json((folder / CONFIG_FILE).read_text(encoding="utf-8"))
        if mode == "resume":
            outcome = resume(folder, budget=Budget(cfg.max_env_steps, cfg.max_wall_s))
        else:
            outcome = train(cfg, folder, overwrite=True)
    except HacauditError as e:
        return {"status": "failed", "error": type(e).__name__, "message": str(e)}
    if outcome.fault:
        return {"status": "failed", "error": "NonFiniteError", "message": f"training stopped: {outcome.fault}"}
    if outcome.interrupted:
        return {"status": "failed", "error": "", "message": "interrupted"}
    p, r = outcome.progress, outcome.final_eval
    print(f"trained to {p.env_steps:,} env steps, {p.episodes} episodes (stopped: {p.stop_reason}); "
          f"final evaluation: mean return {r.mean_return:.2f} over {r.episodes} episodes")
    return {"status": "done", "error": "", "message": ""}


def _stop_when_orphaned(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(1.0)
    os.kill(os.getpid(), signal.SIGINT)  # the sweep is gone: stop as on Ctrl-C


def main(argv: list[str]) -> int:
    folder, mode, result = Path(argv[0]), argv[1], Path(argv[2])
    if mode not in MODES:
        raise SystemExit(f"mode must be one of {', '.join(MODES)}, not {mode!r}")
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})  # before any thread starts
    threading.Thread(target=_stop_when_orphaned, args=(os.getppid(),), daemon=True).start()
    outcome = run_one(folder, mode)
    if outcome["status"] != "done":
        print(f"{outcome['error'] or 'failed'}: {outcome['message']}", file=sys.stderr)
    result.write_text(json.dumps(outcome), encoding="utf-8")
    return 0 if outcome["status"] == "done" else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
