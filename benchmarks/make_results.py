"""Write docs/results.md (and one learning-curve figure per env) from a sweep's logs.

    hacaudit sweep --env MountainCarContinuous-v0 --algo hac-general-teacher,hac-general,hac \\
        --seeds 5 --steps 100000 --jobs 1 --out runs/mc
    python benchmarks/make_results.py runs/mc                     # -> docs/results.md, docs/results_*.png

The page has a section per env. The envs of the given runs get their section (and
figure) written anew, naming this command; the sections of other envs already on the page
are kept as they are, so each env's results can be brought up to date from its own runs.
Every number comes from the logs (:mod:`hacaudit.audit.results.section`); the same logs give
the same section, byte for byte. Needs matplotlib (pip install "hacaudit[plots]").
Exit code 2, with one line on stderr, for a folder without runs or an unreadable log.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hacaudit.audit.results.curves import learning_curves, plot_curves
from hacaudit.audit.results.runs import find_runs, summarize_run
from hacaudit.audit.results.section import labelled, results_markdown
from hacaudit.errors import HacauditError
from hacaudit.runs.folders import env_slug


def make_results(sweeps: list[Path], out: Path, command: str = "") -> list[Path]:
    """Write the sections of the runs' envs into ``out`` (keeping its other envs' sections)
    and their figures beside it; returns the files written."""
    folders = find_runs(sweeps)
    if not folders:
        raise HacauditError(f"no run folders (with a train.mcap) in {', '.join(map(str, sweeps))}")
    summaries = labelled([summarize_run(f, explain=True) for f in folders])  # rows and curves alike
    out.parent.mkdir(parents=True, exist_ok=True)
    written, figures = [], {}
    for env in learning_curves(summaries):
        name = f"results_{env_slug(env.env_id)}.png"
        written.append(plot_curves([env], out.parent / name, title=f"Learning curves: {env.env_id}"))
        figures[env.env_id] = name
    keep = out.read_text(encoding="utf-8") if out.exists() else ""
    out.write_text(results_markdown(summaries, figures, command, keep=keep), encoding="utf-8")
    return [out, *written]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("sweeps", nargs="+", type=Path, help="a sweep's --out folder(s), or run folders")
    ap.add_argument("--out", type=Path, default=Path("docs/results.md"), help="the Markdown file to write")
    args = ap.parse_args(argv)
    command = "python benchmarks/make_results.py " + " ".join(str(p) for p in args.sweeps)
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        print('error: needs matplotlib: pip install "hacaudit[plots]"', file=sys.stderr)
        return 2
    try:
        for path in make_results(args.sweeps, args.out, command):
            print(f"wrote {path}")
    except HacauditError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
