"""The entity paths of a recording and its blueprint, declared once as data.

:func:`layout` gives the view tree of a scene as plain :class:`View` / :class:`Split`
values (no rerun objects, so it is testable and printable); :func:`to_blueprint`
turns that tree into a ``rerun.blueprint.Blueprint``. The same tree serves
``hacaudit view`` and the live ``hacaudit eval --rerun``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Union

from hacaudit.envs.scene import Scene

# --------------------------------------------------------------------------- entity paths
REWARD = "/plots/reward"
GOAL_REWARD = "/plots/goal_reward"  #: .../collected and .../desired
COLLECTED = f"{GOAL_REWARD}/collected"
DESIRED = f"{GOAL_REWARD}/desired"
DISTANCE_ROOT = "/plots/goal_distance"
DISTANCE = f"{DISTANCE_ROOT}/distance"
REACH_LINE = f"{DISTANCE_ROOT}/reached_below"
REACH_RATE = "/plots/reach_rate"
RETURN = "/plots/return"
DIMS = "/dims"  #: /dims/<name>/{state,goal,low,high}
EVENTS = "/events"
RUN_INFO = "/run"

#: Entities under each plane's ``world`` (see :class:`hacaudit.envs.scene.Plane`).
GOAL = "goal"
GOAL_LABEL = "goal/label"  #: who proposed the goal and its desired minimum reward
PLAN = "plan"
TRAJECTORY = "trajectory"
OUTCOMES = "outcomes"


def dim_path(name: str, series: str) -> str:
    """``/dims/<name>/<series>``, series one of state, goal, low, high."""
    return f"{DIMS}/{name}/{series}"


# --------------------------------------------------------------------------- layout data
@dataclass(frozen=True)
class View:
    """A view: ``kind`` is "2d", "series", "text_log" or "text"."""

    kind: str
    name: str
    origin: str
    x_range: tuple[float, float] | None = None  #: 2d: visible bounds
    y_range: tuple[float, float] | None = None  #: 2d: visible bounds; series: value range
    follow: bool = False  #: series: show the steps around the time cursor, not all of them


@dataclass(frozen=True)
class Split:
    """Views side by side ("h"), stacked ("v"), in a grid ("grid") or in tabs ("tabs")."""

    kind: str
    parts: tuple[Node, ...]
    shares: tuple[float, ...] | None = None
    name: str | None = None


Node = Union[View, Split]

PLOTS = (
    View("series", "reward per step", REWARD, follow=True),
    View("series", "reward collected for the goal (green) vs its desired minimum (red)",
         GOAL_REWARD, follow=True),
    View("series", "distance to the goal after the step, in thresholds (< 1: within)",
         DISTANCE_ROOT, y_range=(0.0, 5.0), follow=True),
    Split("tabs", (View("series", "goal-reach rate per episode", REACH_RATE),
                   View("series", "return per episode", RETURN))),
)

#: Steps shown before and after the time cursor in the per-step plots.
FOLLOW_STEPS = (200, 300)


def dims_view(scene: Scene) -> Split:
    """One time series per goal dim: the state, the goal in force and its reach band."""
    return Split("grid", tuple(View("series", f"{n}: state, goal and reach band", f"{DIMS}/{n}",
                                    follow=True)
                               for n in scene.dim_names), name="goal dims")


def layout(scene: Scene) -> Split:
    """The view tree of a recording of ``scene``."""
    events = View("text_log", "events", EVENTS)
    info = View("text", "run", RUN_INFO)
    if scene.planes:
        pictures: Node = Split("v", tuple(
            View("2d", p.title, p.path, p.x_range, p.y_range) for p in scene.planes))
        bottom = Split("tabs", (events, dims_view(scene), info), name="events")
    else:
        pictures = dims_view(scene)
        bottom = Split("tabs", (events, info), name="events")
    top = Split("h", (pictures, Split("v", PLOTS)), (0.55, 0.45))
    return Split("v", (top, bottom), (0.76, 0.24))


def views(node: Node) -> list[View]:
    """Every view of a tree, depth first."""
    if isinstance(node, View):
        return [node]
    return [v for part in node.parts for v in views(part)]


# --------------------------------------------------------------------------- to rerun
def to_blueprint(node: Node, follow_steps: tuple[int, int] = FOLLOW_STEPS,
                 span: tuple[int, int] | None = None) -> Any:
    """The ``rerun.blueprint.Blueprint`` of a view tree: views as declared, the time
    panel on the ``step`` timeline and paused, the side panels collapsed.

    ``follow_steps``: the per-step plots show this many steps before and after the cursor;
    ``span``: the first and last step of the recording, shown whole by the other plots.
    """
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        _build(node, rrb, follow_steps, span),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline="step", play_state="paused"),
        auto_views=False,
    )


def _build(node: Node, rrb: Any, follow: tuple[int, int], span: tuple[int, int] | None) -> Any:
    if isinstance(node, View):
        if node.kind == "2d":
            bounds = None
            if node.x_range is not None and node.y_range is not None:
                bounds = rrb.VisualBounds2D(x_range=list(node.x_range),
                                            y_range=list(node.y_range))
            return rrb.Spatial2DView(origin=node.origin, name=node.name, visual_bounds=bounds)
        if node.kind == "series":
            axis = None
            if node.follow:
                axis = rrb.TimeAxis(view_range=rrb.TimeRange(
                    start=rrb.TimeRangeBoundary.cursor_relative(seq=-follow[0]),
                    end=rrb.TimeRangeBoundary.cursor_relative(seq=follow[1])))
            elif span is not None:
                axis = rrb.TimeAxis(view_range=rrb.TimeRange(
                    start=rrb.TimeRangeBoundary.absolute(seq=span[0]),
                    end=rrb.TimeRangeBoundary.absolute(seq=span[1])))
            y_axis = None if node.y_range is None else rrb.ScalarAxis(range=list(node.y_range))
            return rrb.TimeSeriesView(origin=node.origin, name=node.name, axis_x=axis,
                                      axis_y=y_axis, plot_legend=rrb.PlotLegend(visible=False))
        if node.kind == "text_log":
            from rerun.blueprint.encodings import TextLogColumn

            return rrb.TextLogView(origin=node.origin, name=node.name, columns=rrb.TextLogColumns(
                text_log_columns=[TextLogColumn("entitypath", visible=False),
                                  TextLogColumn("loglevel"), TextLogColumn("body")]))
        if node.kind == "text":
            return rrb.TextDocumentView(origin=node.origin, name=node.name)
        raise ValueError(f"unknown view kind {node.kind!r}")
    parts = [_build(p, rrb, follow, span) for p in node.parts]
    shares = list(node.shares) if node.shares else None
    if node.kind == "h":
        return rrb.Horizontal(*parts, column_shares=shares, name=node.name)
    if node.kind == "v":
        return rrb.Vertical(*parts, row_shares=shares, name=node.name)
    if node.kind == "grid":
        return rrb.Grid(*parts, name=node.name)
    if node.kind == "tabs":
        return rrb.Tabs(*parts, name=node.name)
    raise ValueError(f"unknown split kind {node.kind!r}")
