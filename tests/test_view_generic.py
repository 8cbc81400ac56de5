"""The generic view of an env without a built-in picture (hacaudit.viz.scenes.generic_scene):
the first two goal dims of the log's goal space as a plane, with the state, the goal's
threshold box, the plan and the outcomes, and every goal dim as a time series named by the
goal space. The log comes from the public recording API."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from hacaudit.recording.api import goal_space, record_evaluation
from hacaudit.viz.scenes import dim_names, generic_scene, scene_for

pytest.importorskip("rerun", reason="pip install 'hacaudit[rerun]'")
from test_view import Rrd, to_rrd, verify  # noqa: E402


class Point2D(gym.Env):
    """A point in the unit square that moves by the action; ends near (0.9, 0.9) or after 30 steps."""

    observation_space = gym.spaces.Box(0.0, 1.0, (3,), dtype=np.float64)
    action_space = gym.spaces.Box(-0.1, 0.1, (2,), dtype=np.float64)

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.p, self.n = self.np_random.uniform(0.0, 0.3, 2), 0
        return np.r_[self.p, 0.5], {}

    def step(self, action):
        self.p = np.clip(self.p + np.clip(action, -0.1, 0.1), 0.0, 1.0)
        self.n += 1
        done = bool(np.all(self.p > 0.85))
        return np.r_[self.p, 0.5], -1.0, done, self.n >= 30, {}


@pytest.fixture(scope="module")
def point_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("generic") / "point.mcap"
    space = goal_space(Point2D(), goal_dims=(0, 1), thresholds=(0.05, 0.05), H=5, env_id="Point2D",
                       names=("x pos", "y pos"))
    record_evaluation(Point2D(), lambda s: np.minimum(s[:2] + 0.25, 0.95),
                      lambda s, g: np.clip(g.state - s[:2], -0.08, 0.08), episodes=2, space=space, path=path)
    return path, space


def test_the_generic_plane_fills_the_observation_box(point_log):
    _, space = point_log
    names = dim_names(space.goal_dims, space)
    assert names == ("x_pos", "y_pos")
    scene = generic_scene(space, names)
    (plane,) = scene.planes
    assert plane.scale == (1.0, -1.0) and plane.half_cols == (0, 1)
    assert plane.x_range == pytest.approx((-0.05, 1.05)) and plane.y_range == pytest.approx((-1.05, 0.05))
    s, why = scene_for("Point2D", space.goal_dims, space)
    assert s.name == "generic" and "no built-in picture" in why
    unbounded = type(space)(**{**{f: getattr(space, f) for f in space.__dataclass_fields__},
                               "observation_high": np.full(3, np.inf)})
    assert generic_scene(unbounded, names) is None
    assert scene_for("Point2D", space.goal_dims, unbounded)[0].name == "none"
    assert scene_for("Point2D", space.goal_dims)[0].dim_names == ("s0", "s1")  # no goal space: by index


def test_an_outside_agent_is_drawn_in_the_generic_plane(point_log, tmp_path):
    log, _ = point_log
    result = to_rrd(log, tmp_path / "p.rrd")
    assert result.scene == "generic"
    rrd = Rrd(tmp_path / "p.rrd")
    for part in ("state", "goal", "plan", "outcomes"):
        assert rrd.n(f"/goals/world/{part}") > 0, (part, sorted(rrd.entities()))
    assert any("x_pos" in e for e in rrd.entities()) and any("y_pos" in e for e in rrd.entities())
    verify(tmp_path / "p.rrd")
