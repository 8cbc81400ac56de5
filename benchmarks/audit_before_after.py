"""The audit's figures on the sample logs, as ``hacaudit.report/1`` gave them and as they are now.

    python benchmarks/audit_before_after.py [LOG ...] > table.md

Default logs: ``sample_logs/*/eval.mcap`` and ``sample_logs/mountaincar/train.mcap``.
Prints one Markdown table per log (figure, old figure, new figure with its 95 %
interval, n): the before/after table of docs/auditing.md. The old figures are
recomputed here from the same single pass over the log: the old reliability
estimator (:class:`~hacaudit.audit.engine.figures.legacy.OldReliability`), the pooled
per-episode reach rate (the old headline) and Appendix E's "stabilised" share. Rerun
it after the sample logs are regenerated; nothing in it is typed in by hand.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

try:
    import hacaudit  # noqa: F401
except ImportError:  # run from a checkout that is not pip-installed
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hacaudit.audit.engine.aggregate import PROBE_TOPIC, READ_TOPICS, Auditor
from hacaudit.audit.engine.figures.legacy import OldReliability
from hacaudit.audit.engine.tables import DASH, est_mean, est_share, pct
from hacaudit.recording import LogReader

ROOT = Path(__file__).resolve().parents[1]
KS = (1, 2, 3, 4, 5)


def audit(path: Path):
    reader = LogReader(path)
    a = Auditor(reader.metadata, path=str(path), schema_version=reader.schema_version,
                kind=reader.kind)
    old = OldReliability()
    a.figures.append(old)
    a.consume(reader.messages(READ_TOPICS + (PROBE_TOPIC,)))
    return a.finish(truncated=reader.truncated), old.result(None)


def rows(path: Path) -> list[list[str]]:
    r, old = audit(path)
    pooled, agent = r.reach.per_episode_pooled, r.reach.per_episode
    lead = r.goal_lead.by_proposer.get("agent")
    out = [["headline reach rate, mean per episode",
            f"{pct(pooled.mean)} (all goals pooled)", f"{pct(agent.mean)} (agent's own goals)",
            f"{agent.n:,} episodes"]]
    if r.reach.per_episode_teacher.n:
        t = r.reach.per_episode_teacher
        out.append(["  teacher's goals, mean per episode", "(pooled in)", pct(t.mean), f"{t.n:,} episodes"])
    if lead is not None:
        out += [["agent goals reached (pooled)", pct(r.reach.goals.share), est_share(lead.reach_all), ""],
                ["agent goals not satisfied at proposal, reached", "not reported",
                 est_share(lead.reach_nontrivial), ""],
                ["agent goals satisfied at proposal", "not reported", est_share(lead.trivial), ""]]
    for k in KS:
        o = next((x for x in old if x.k == k), None)
        n = next((x for x in r.reliability.per_k if x.k == k), None)
        if o is None and n is None:
            continue
        out.append([f"plan reliability, goal {k} (new: in order, in time, reward met)",
                    f"{pct(o.share)} (n={o.evaluated:,})" if o else DASH,
                    est_share(n.realised) if n else DASH, ""])
        if n is not None:
            out.append([f"  goal {k}, state only", "", est_share(n.state_only), ""])
    h = r.plan_horizon
    out.append(["plan horizon, env steps, median [q1, q3]", "not reported",
                f"{h.steps.median} [{h.steps.q1}, {h.steps.q3}]", f"{h.plans:,} plans"])
    out.append(["plan horizon, mean env steps", "not reported", est_mean(h.mean_steps, 1), ""])
    g = h.to_last_goal
    out.append(["  to the last goal alone, median [q1, q3]", "not reported",
                f"{g.median} [{g.q1}, {g.q3}]", ""])
    out.append(["  plans ending at a stable goal: the episode ended there", "not reported",
                est_share(h.end_came_true), ""])
    rt = r.reward_tightness
    out.append(["reward fell short, of goals whose state was reached", "not reported",
                est_share(rt.binding), ""])
    pl = r.plan_length
    ends = ", ".join(f"{k} {v:,}" for k, v in pl.ends.items()) or DASH
    out.append(["plans stopped by Appendix E", pct(pl.stabilised / pl.plans) if pl.plans else DASH,
                f"how plans ended: {ends}", f"{pl.plans:,} plans"])
    return out


def table(path: Path) -> str:
    lines = [f"**{path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}**", "",
             "| figure | report/1 (old) | report/3 (now, 95% interval) | n |",
             "|---|---|---|---|"]
    lines += ["| " + " | ".join(c.replace("|", "/") for c in row) + " |" for row in rows(path)]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("logs", nargs="*", type=Path)
    args = ap.parse_args(argv)
    logs = args.logs or sorted(ROOT.glob("sample_logs/*/eval.mcap")) + [
        ROOT / "sample_logs" / "mountaincar" / "train.mcap"]
    for p in logs:
        print(table(p))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
