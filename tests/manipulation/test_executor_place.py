"""The executor's Place on the dummy robot: a drop beyond the arm's reach steps the base
closer by what it lacks; without stepping the failure says how far and where."""

from __future__ import annotations

import numpy as np
import pytest

from dovsg.config import Config
from dovsg.graph import build_graph
from dovsg.graph.layouts import box_voxels
from dovsg.mapping.objects import MapObject
from dovsg.planning.plan import PLACE, Subtask
from dovsg.robot.dummy import DummyRobot, Rect
from dovsg.robot.executor import Executor, Memory
from tests.word_encoder import WordEncoder


def _setup(cfg: Config) -> tuple[DummyRobot, Executor]:
    counter = MapObject("counter", "counter", box_voxels((1.0, -0.5, 0.70), (1.6, 0.5, 0.74), 0.01))
    memory = Memory([counter], build_graph({"counter": counter}))
    robot = DummyRobot(
        start=(0.0, 0.0, 0.0),
        obstacles=[Rect("counter", 1.0, -0.5, 1.6, 0.5)],
        objects={"apple": (0.0, 0.0, 0.0)},
    )
    robot.objects["apple"] = (robot.base_pose() @ robot.tcp_pose())[:3, 3]
    assert robot.close_gripper()  # the apple is in the hand
    return robot, Executor(robot, memory, WordEncoder(), cfg)


def test_a_drop_beyond_the_reach_steps_closer_by_the_shortfall_and_lands_on_the_top() -> None:
    robot, ex = _setup(Config())
    entry = ex.run_subtask(Subtask(PLACE, "apple", "counter"))
    assert entry.ok, entry.attempts[-1].reason
    first = entry.attempts[0]
    # the nearest valid centre was ~1 m away: far more than the minimum 0.1 m step
    assert first.detail["stepped_closer_m"] > 0.3
    assert not robot.is_holding()
    x, y, z = robot.objects["apple"]
    cfg = Config().manipulation
    assert 1.0 + cfg.place_edge_margin_m < x < 1.6 and abs(y) < 0.5
    # released just above the top voxel centres (0.735; no held geometry: the TCP itself)
    assert z == pytest.approx(0.735 + cfg.place_release_clearance_m, abs=1e-6)


def test_without_stepping_the_failure_carries_the_shortfall_and_the_drop_point() -> None:
    cfg = Config()
    cfg.executor.reach_step_m = 0.0
    robot, ex = _setup(cfg)
    entry = ex.run_subtask(Subtask(PLACE, "apple", "counter"))
    assert not entry.ok
    last = entry.attempts[-1]
    assert last.reason.startswith("drop pose:") and "reach" in last.reason
    assert last.detail["reach_short_m"] > 0.3
    dx, dy = last.detail["drop_world_xy"]
    assert 1.0 < dx < 1.2 and abs(dy) < 0.5
    assert robot.is_holding()  # nothing was dropped
    assert np.allclose(robot.base_pose()[:2, 3], 0.0)  # and the base did not move
