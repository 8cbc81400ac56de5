"""Send :class:`~hacaudit.viz.columns.Columns` into an ``rr.RecordingStream``.

Everything that varies over time goes through ``send_columns`` (one call per entity
and batch, never a per-step ``log``); only the static parts (the scene's decorations,
such as the hill or the ground, series styles, the run's description) are
``log(..., static=True)`` calls. Every row is on two timelines: ``step`` (the log's
env-step clock) and ``episode``. The scene is the env's plain data
(:mod:`hacaudit.envs.scene`); nothing here knows an env by name.

What is drawn (entity paths in :mod:`hacaudit.viz.layout`), in each plane of the scene:

* ``<plane>/world/<agent>``: the state at each step (before the step's action), colored
  by who acted (agent white, teacher yellow, random grey);
* ``goal``: the goal in force, a rectangle of the reach thresholds' size, red when the
  agent proposed it, yellow when the teacher did, set at each :class:`GoalProposed`;
* ``plan``: at each :class:`Plan`, its goals, progressively darker green;
* ``trajectory``: the whole path of the episode, one line strip set at its first step;
* ``outcomes``: where each goal of the episode so far ended, cyan if reached, magenta
  if missed (one batch per :class:`GoalOutcome`, holding the episode's outcomes so far);
* each body of the scene (LunarLander's lander): its outline at each step, colored by
  who acted.

Plots: reward; reward collected since the goal was set vs the goal's desired minimum;
the distance after the step to the goal in force (max over goal dims of
``|s_i - g_i| / threshold_i``; below 1 every dim is within its threshold); goal-reach
rate and return per episode; per goal dim, the state, the goal and its reach band.
Events (goal reached, missed, subgoal test failed, teacher took over, episode ends,
evaluation results) are a text log.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import numpy as np

from hacaudit.envs.goals import threshold_distance
from hacaudit.envs.scene import Box, Plane, Scene
from hacaudit.events import Actor, RunStarted
from hacaudit.viz import layout as L
from hacaudit.viz.columns import Columns, ragged_indices


def rgba(r: int, g: int, b: int, a: int = 255) -> int:
    """A color as Rerun's packed 0xRRGGBBAA."""
    return (r << 24) | (g << 16) | (b << 8) | a


AGENT_GOAL = rgba(235, 64, 52)
TEACHER_GOAL = rgba(245, 200, 20)
RANDOM_GOAL = rgba(160, 160, 160)
ACTOR_COLORS = np.array([rgba(240, 240, 240), rgba(245, 200, 20), rgba(150, 150, 150)],
                        dtype=np.uint32)  # by Actor value: agent, teacher, random
GOAL_COLORS = np.array([AGENT_GOAL, TEACHER_GOAL, RANDOM_GOAL], dtype=np.uint32)
REACHED = rgba(0, 215, 230)
MISSED = rgba(230, 40, 210)
TRAJECTORY = rgba(110, 160, 255, 200)
GROUND = rgba(160, 125, 85)
GUIDE = rgba(90, 90, 90)
PAD = rgba(245, 200, 20)
#: The colors a scene's decorations name by role.
PALETTE = {"ground": GROUND, "guide": GUIDE, "pad": PAD}


#: Plan goals get PLAN_SHADES shades of green (goals beyond get the darkest), the same
#: in every batch, so a plan's k-th goal has one color throughout a recording.
PLAN_SHADES = 10


def plan_colors(n: int = PLAN_SHADES) -> np.ndarray:
    """Colors of plan goals 1..n: light green, progressively darker."""
    k = np.arange(max(n, 1)) / max(n - 1, 1)
    r = (150 - 130 * k).astype(np.int64)
    g = (255 - 150 * k).astype(np.int64)
    b = (150 - 130 * k).astype(np.int64)
    return ((r << 24) | (g << 16) | (b << 8) | 255).astype(np.uint32)


_WHO = {int(Actor.AGENT): "agent", int(Actor.TEACHER): "teacher", int(Actor.RANDOM): "random"}


class Sender:
    """Sends the recording of one log (or one live run) into ``rec``.

    :param rec: the ``rr.RecordingStream``; its sink (file, viewer) is the caller's choice.
    :param scene: the env's pictures (:func:`hacaudit.viz.scenes.scene_for`).
    :param goal_dims: the log's goal dims; ``thresholds`` their reach thresholds.

    :attr:`rows` counts the rows sent per entity path.
    """

    def __init__(self, rec: Any, scene: Scene, goal_dims: tuple[int, ...],
                 thresholds: np.ndarray) -> None:
        import rerun as rr

        self.rr = rr
        self.rec = rec
        self.scene = scene
        self.goal_dims = list(goal_dims)
        self.thr = np.asarray(thresholds, dtype=np.float64)
        self.rows: dict[str, int] = defaultdict(int)

    # ------------------------------------------------------------------ helpers
    def _send(self, entity: str, steps: np.ndarray, episodes: np.ndarray | None,
              columns: Any) -> None:
        if len(steps) == 0:
            return
        rr = self.rr
        index = [rr.TimeColumn("step", sequence=steps)]
        if episodes is not None:
            index.append(rr.TimeColumn("episode", sequence=episodes))
        self.rec.send_columns(entity, indexes=index, columns=columns)
        self.rows[entity] += len(steps)

    def _static(self, entity: str, archetype: Any) -> None:
        self.rec.log(entity, archetype, static=True)

    # ------------------------------------------------------------------ static parts
    def send_static(self, meta: RunStarted, source: str | None = None) -> None:
        """Everything that does not change: pictures' backgrounds, styles, the run's text."""
        rr = self.rr
        ui = rr.Radius.ui_points
        for p in self.scene.planes:
            self._static(p.world, rr.Transform3D(scale=[p.scale[0], p.scale[1], 1.0]))
            half = p.half_size(self.thr)
            w = p.world
            # draw order: trajectory < plan < outcomes < goal < state
            self._static(f"{w}/{L.TRAJECTORY}", rr.LineStrips2D.from_fields(
                colors=[TRAJECTORY], radii=ui(1.0), draw_order=10.0))
            self._static(f"{w}/{L.PLAN}", rr.Boxes2D.from_fields(radii=ui(1.2), draw_order=20.0))
            self._static(f"{w}/{L.OUTCOMES}", rr.Points2D.from_fields(radii=ui(4.0), draw_order=25.0))
            self._static(f"{w}/{L.GOAL}", rr.Boxes2D.from_fields(
                half_sizes=[half], radii=ui(2.0), draw_order=30.0))
            if p.labels:
                self._static(f"{w}/{L.GOAL_LABEL}", rr.Points2D.from_fields(
                    radii=ui(0.5), draw_order=31.0, show_labels=True))
            self._static(f"{w}/{p.agent}", rr.Points2D.from_fields(radii=ui(7.0), draw_order=40.0))
        self._decorations()
        self._series_styles()
        self._static(L.RUN_INFO, rr.TextDocument(_run_text(meta, source), media_type="text/markdown"))

    def _decorations(self) -> None:
        """The scene's fixed parts, then the static styles of its bodies' outlines."""
        rr = self.rr
        ui = rr.Radius.ui_points
        for d in self.scene.decorations:
            if isinstance(d, Box):
                self._static(d.path, rr.Boxes2D(mins=[list(d.min)], sizes=[list(d.size)],
                                                colors=[PALETTE[d.color]], radii=ui(d.radius)))
                continue
            self._static(d.path, rr.LineStrips2D(
                list(d.strips), colors=[PALETTE[c] for c in d.colors], radii=ui(d.radius),
                draw_order=d.draw_order, labels=None if d.label is None else [d.label],
                show_labels=None if d.label is None else False))
        for body in self.scene.bodies:
            for name, _ in body.parts:
                self._static(f"{body.path}/{name}", rr.LineStrips2D.from_fields(
                    radii=ui(body.radius), draw_order=body.draw_order))

    def _series_styles(self) -> None:
        rr = self.rr
        lines = rr.SeriesLines
        self._static(L.REWARD, lines(colors=[rgba(200, 200, 200)], names=["reward"], widths=[1.5]))
        self._static(L.COLLECTED, lines(colors=[rgba(90, 200, 90)], names=["collected"],
                                        widths=[2.0]))
        self._static(L.DESIRED, lines(colors=[AGENT_GOAL], names=["desired minimum"],
                                      widths=[1.5]))
        self._static(L.DISTANCE, lines(colors=[rgba(110, 160, 255)], names=["distance"],
                                       widths=[2.0]))
        self._static(L.REACH_LINE, lines(colors=[GUIDE], names=["reached below"], widths=[1.0]))
        self._static(L.REACH_RATE, rr.SeriesPoints(colors=[REACHED], names=["reach rate"],
                                                   markers=["circle"], marker_sizes=[3.0]))
        self._static(L.RETURN, rr.SeriesPoints(colors=[rgba(200, 200, 200)], names=["return"],
                                               markers=["circle"], marker_sizes=[3.0]))
        for name in self.scene.dim_names:
            self._static(L.dim_path(name, "state"), lines(
                colors=[rgba(240, 240, 240)], names=[f"{name}"], widths=[2.0]))
            self._static(L.dim_path(name, "goal"), lines(
                colors=[AGENT_GOAL], names=[f"goal {name}"], widths=[1.5]))
            for side in ("low", "high"):
                self._static(L.dim_path(name, side), lines(
                    colors=[rgba(235, 64, 52, 110)], names=[f"goal {name} {side}"], widths=[1.0]))

    # ------------------------------------------------------------------ time-varying parts
    def send(self, c: Columns) -> None:
        """Send one batch of columns (whole episodes, or what a cut log has)."""
        gd = self.goal_dims
        sg = c.state[:, gd] if c.n_steps else np.zeros((0, len(gd)))
        ng = c.next_state[:, gd] if c.n_steps else np.zeros((0, len(gd)))
        for p in self.scene.planes:
            self._plane(p, c, sg, ng)
        if self.scene.bodies and c.n_steps:
            self._bodies(c)
        self._plots(c, ng)
        self._dims(c, sg)
        self._events(c)

    def _plane(self, p: Plane, c: Columns, sg: np.ndarray, ng: np.ndarray) -> None:
        rr = self.rr
        w = p.world
        if c.n_steps:
            pts = p.xy(sg)
            self._send(f"{w}/{p.agent}", c.step, c.episode, rr.Points2D.columns(
                positions=pts, colors=ACTOR_COLORS[np.clip(c.actor, 0, 2)]))
            # the whole episode's path, set at its first step
            first = np.flatnonzero(np.r_[True, c.episode[1:] != c.episode[:-1]])
            ends = np.r_[first[1:], c.n_steps]
            last = p.xy(ng[ends - 1])
            strips = [np.vstack([pts[a:b], last[i:i + 1]]) for i, (a, b) in
                      enumerate(zip(first, ends))]
            self._send(f"{w}/{L.TRAJECTORY}", c.step[first], c.episode[first],
                       rr.LineStrips2D.columns(strips=strips))
        if len(c.goal_step):
            centers = p.xy(c.goal_goal)
            colors = GOAL_COLORS[np.clip(c.goal_proposer, 0, 2)]
            self._send(f"{w}/{L.GOAL}", c.goal_step, c.goal_episode, rr.Boxes2D.columns(
                centers=centers, colors=colors))
        if len(c.goal_step) and p.labels:
            # a box's own label does not show under a flipped transform: a point carries it,
            # at the middle of the rectangle's lower edge
            # a NaN minimum reward: a state-only goal (the HAC baseline), no reward to show
            labels = [f"{_WHO.get(int(w_), '?')} goal {i}{' (test)' if t else ''}"
                      + (f": reward ≥ {r:.2f}" if r == r else "")
                      for w_, i, t, r in zip(c.goal_proposer.tolist(), c.goal_idx.tolist(),
                                             c.goal_test.tolist(), c.goal_min_reward.tolist())]
            at = centers - np.array([0.0, p.half_size(self.thr)[1]])
            self._send(f"{w}/{L.GOAL_LABEL}", c.goal_step, c.goal_episode, rr.Points2D.columns(
                positions=at, colors=colors, labels=labels))
        if len(c.plan_step):
            rank = np.arange(len(c.plan_rewards)) - np.repeat(
                np.cumsum(c.plan_len) - c.plan_len, c.plan_len)
            colors = plan_colors()[np.minimum(rank, PLAN_SHADES - 1)]
            # half_sizes is the boxes' primary component: one per box (a single static
            # value would make every batch one box)
            half = np.broadcast_to(p.half_size(self.thr), (len(c.plan_rewards), 2))
            self._send(f"{w}/{L.PLAN}", c.plan_step, c.plan_episode, rr.Boxes2D.columns(
                centers=p.xy(c.plan_goals), half_sizes=half, colors=colors).partition(c.plan_len))
        if len(c.out_step):
            # each row: the outcomes of its episode so far
            new_ep = np.r_[True, c.out_episode[1:] != c.out_episode[:-1]]
            ep_start = np.maximum.accumulate(np.where(new_ep, np.arange(len(new_ep)), 0))
            lengths = np.arange(len(new_ep)) - ep_start + 1
            rows = ragged_indices(ep_start, lengths)
            pos = p.xy(c.out_state)[rows]
            colors = np.where(c.out_reached[rows], REACHED, MISSED).astype(np.uint32)
            self._send(f"{w}/{L.OUTCOMES}", c.out_step, c.out_episode, rr.Points2D.columns(
                positions=pos, colors=colors).partition(lengths))

    def _bodies(self, c: Columns) -> None:
        rr = self.rr
        colors = ACTOR_COLORS[np.clip(c.actor, 0, 2)]
        for body in self.scene.bodies:
            for name, pts in body.outlines(c.state).items():
                n_lines = pts.shape[1]
                cols = (rr.LineStrips2D.columns(strips=pts[:, 0], colors=colors) if n_lines == 1
                        else rr.LineStrips2D.columns(
                            strips=pts.reshape(-1, *pts.shape[2:]), colors=np.repeat(colors, n_lines)
                        ).partition(np.full(c.n_steps, n_lines)))
                self._send(f"{body.path}/{name}", c.step, c.episode, cols)

    def _plots(self, c: Columns, ng: np.ndarray) -> None:
        rr = self.rr
        sc = rr.Scalars.columns
        if c.n_steps:
            self._send(L.REWARD, c.step, c.episode, sc(scalars=c.reward))
            new = np.r_[True, (c.episode[1:] != c.episode[:-1])
                        | (c.goal_index[1:] != c.goal_index[:-1])]
            window = np.cumsum(new) - 1
            cs = np.cumsum(c.reward)
            starts = np.flatnonzero(new)
            collected = cs - (cs[starts] - c.reward[starts])[window]
            self._send(L.COLLECTED, c.step, c.episode, sc(scalars=collected))
            self._send(L.DESIRED, c.step, c.episode, sc(scalars=c.goal_reward))
            dist = threshold_distance(ng, c.goal_state, self.thr)
            self._send(L.DISTANCE, c.step, c.episode, sc(scalars=dist))
            ends = np.array([0, c.n_steps - 1])
            self._send(L.REACH_LINE, c.step[ends], c.episode[ends], sc(scalars=np.ones(2)))
        if len(c.ep_step):
            rate = np.where(c.ep_goals > 0, c.ep_reached / np.maximum(c.ep_goals, 1), np.nan)
            keep = c.ep_goals > 0
            self._send(L.REACH_RATE, c.ep_step[keep], c.ep_episode[keep], sc(scalars=rate[keep]))
            self._send(L.RETURN, c.ep_step, c.ep_episode, sc(scalars=c.ep_return))

    def _dims(self, c: Columns, sg: np.ndarray) -> None:
        if not c.n_steps:
            return
        sc = self.rr.Scalars.columns
        for j, name in enumerate(self.scene.dim_names):
            goal = c.goal_state[:, j]
            self._send(L.dim_path(name, "state"), c.step, c.episode, sc(scalars=sg[:, j]))
            self._send(L.dim_path(name, "goal"), c.step, c.episode, sc(scalars=goal))
            self._send(L.dim_path(name, "low"), c.step, c.episode, sc(scalars=goal - self.thr[j]))
            self._send(L.dim_path(name, "high"), c.step, c.episode, sc(scalars=goal + self.thr[j]))

    def _events(self, c: Columns) -> None:
        rr = self.rr
        steps: list[np.ndarray] = []
        eps: list[np.ndarray] = []
        text: list[str] = []
        level: list[str] = []
        color: list[np.ndarray] = []

        def add(s: np.ndarray, e: np.ndarray, t: list[str], lv: list[str], col: np.ndarray) -> None:
            steps.append(s)
            eps.append(e)
            text.extend(t)
            level.extend(lv)
            color.append(np.asarray(col, dtype=np.uint32))

        if len(c.out_step):
            off = threshold_distance(c.out_state, c.out_goal, self.thr)
            msgs = []
            for e, i, who, ok, met, col, want, n, d in zip(
                    c.out_episode.tolist(), c.out_idx.tolist(), c.out_proposer.tolist(),
                    c.out_reached.tolist(), c.out_reward_met.tolist(), c.out_collected.tolist(),
                    c.out_min_reward.tolist(), c.out_steps_used.tolist(), off.tolist()):
                head = f"episode {e} goal {i} ({_WHO.get(who, '?')})"
                if ok:
                    msgs.append(f"{head} reached in {n} steps"
                                + (f": reward {col:.2f} ≥ {want:.2f}" if want == want else ""))
                else:
                    why = []
                    if d >= 1.0:
                        why.append(f"state {d:.1f} thresholds off")
                    if not met:
                        why.append(f"reward {col:.2f} < {want:.2f}")
                    msgs.append(f"{head} missed after {n} steps: {', '.join(why) or 'missed'}")
            add(c.out_step, c.out_episode, msgs,
                np.where(c.out_reached, "INFO", "WARN").tolist(),
                np.where(c.out_reached, REACHED, MISSED))
        if len(c.pen_step):
            add(c.pen_step, c.pen_episode,
                [f"episode {e} goal {i}: subgoal test failed (penalty {p:g})"
                 for e, i, p in zip(c.pen_episode.tolist(), c.pen_idx.tolist(),
                                    c.pen_penalty.tolist())],
                ["ERROR"] * len(c.pen_step), np.full(len(c.pen_step), rgba(255, 80, 80)))
        teacher = c.goal_proposer == int(Actor.TEACHER)
        if teacher.any():
            add(c.goal_step[teacher], c.goal_episode[teacher],
                [f"episode {e} goal {i}: teacher took over"
                 for e, i in zip(c.goal_episode[teacher].tolist(), c.goal_idx[teacher].tolist())],
                ["INFO"] * int(teacher.sum()), np.full(int(teacher.sum()), TEACHER_GOAL))
        if len(c.ep_step):
            add(c.ep_step, c.ep_episode,
                [f"episode {e} ended after {n} steps: return {r:.2f}, {k}/{g} goals reached"
                 for e, n, r, k, g in zip(c.ep_episode.tolist(), c.ep_length.tolist(),
                                          c.ep_return.tolist(), c.ep_reached.tolist(),
                                          c.ep_goals.tolist())],
                ["INFO"] * len(c.ep_step), np.full(len(c.ep_step), rgba(200, 200, 200)))
        if steps:
            s = np.concatenate(steps)
            order = np.argsort(s, kind="stable")
            e = np.concatenate(eps)[order]
            self._send(L.EVENTS, s[order], e, rr.TextLog.columns(
                text=[text[k] for k in order.tolist()], level=[level[k] for k in order.tolist()],
                color=np.concatenate(color)[order]))
        if c.evals:
            es = np.array([ev[0] for ev in c.evals], dtype=np.int64)
            self._send(L.EVENTS, es, None, rr.TextLog.columns(
                text=[f"evaluation: mean return {r:.2f} over {n} episodes, goal reach {q:.1%}"
                      f"{', solved' if ok else ''}" for _, r, q, n, ok in c.evals],
                level=["INFO"] * len(es)))


def _run_text(meta: RunStarted, source: str | None) -> str:
    thr = ", ".join(f"s[{d}] ± {t:g}" for d, t in zip(meta.goal_dims, meta.thresholds.tolist()))
    lines = [
        f"# {meta.kind} run of {meta.env_id}",
        "",
        f"- log: `{source}`" if source else "- live run",
        f"- seed: {meta.seed}",
        f"- goal dims and reach thresholds: {thr}",
        f"- schema: {meta.schema_version}",
        "",
        "Colors: current goal red (agent) or yellow (teacher); plan light to dark green; "
        "trajectory of the episode blue; goals reached cyan, missed magenta; the state "
        "white (agent acting) or yellow (teacher acting).",
    ]
    if meta.versions:
        lines += ["", "Versions: " + ", ".join(f"{k} {v}" for k, v in sorted(meta.versions.items()))]
    return "\n".join(lines)
