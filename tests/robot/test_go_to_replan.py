"""Go to re-plans: around what the base bumped into, and after the memory moved the target."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dovsg.config import Config
from dovsg.graph import build_graph
from dovsg.graph.layouts import box_voxels
from dovsg.mapping.objects import MapObject
from dovsg.planning.grounding import NotFound
from dovsg.planning.plan import GO_TO, Subtask
from dovsg.robot.base_motion import matrix_to_pose
from dovsg.robot.dummy import DummyRobot, Rect
from dovsg.robot.executor import Executor, Memory, MemoryUpdate
from dovsg.robot.protocol import Observation
from tests.robot.test_executor import room_walls
from tests.word_encoder import WordEncoder


def _objects(apple_xy: tuple[float, float] = (0.63, 0.0)) -> dict[str, MapObject]:
    v = 0.02
    ax, ay = apple_xy
    return {
        **room_walls(v),
        "table": MapObject("table", "table", box_voxels((0.6, -0.4, 0.70), (1.2, 0.4, 0.74), 0.01)),
        "apple": MapObject(
            "apple",
            "apple",
            box_voxels((ax - 0.03, ay - 0.03, 0.74), (ax + 0.03, ay + 0.03, 0.80), 0.01),
        ),
    }


def _memory(apple_xy: tuple[float, float] = (0.63, 0.0)) -> Memory:
    objs = _objects(apple_xy)
    return Memory(list(objs.values()), build_graph(objs))


def test_a_stop_re_plans_around_the_contact(tmp_path: Path) -> None:
    # a drawer the memory does not hold, across the straight way to the apple
    drawer = Rect("drawer", -0.45, -0.75, -0.25, -0.15)
    robot = DummyRobot(
        start=(-1.2, -0.45, 0.0),
        obstacles=[Rect("table", 0.6, -0.4, 1.2, 0.4), drawer],
    )
    ex = Executor(robot, _memory(), WordEncoder(), Config())
    entry = ex.run_subtask(Subtask(GO_TO, "apple"))
    first = entry.attempts[0]
    assert not first.ok and "drawer" in first.reason and first.detail["bump_xy"]
    assert entry.ok, [a.reason for a in entry.attempts]
    # the contact is on the drawer and the later plans kept clear of it
    bx, by = first.detail["bump_xy"]
    assert drawer.distance(np.array([[bx, by]]))[0] < 1e-6
    assert first.detail["backed_off_m"] > 0
    x, y, _ = matrix_to_pose(robot.base_pose())
    assert np.hypot(x - 0.63, y) < 0.6


def test_an_arrival_re_plans_when_the_update_moved_the_target(tmp_path: Path) -> None:
    robot = DummyRobot(start=(-1.2, -0.45, 0.0), obstacles=[Rect("table", 0.6, -0.4, 1.2, 0.4)])
    moved = _memory((1.17, 0.3))  # the first look shows the apple at the table's far corner
    seen: list[str] = []

    def update(memory: Memory, obs: Observation) -> MemoryUpdate:
        return MemoryUpdate(moved, robot.base_pose())

    def monitor(moment: str, sub: Subtask, target: object) -> None:
        seen.append(moment)

    ex = Executor(
        robot, _memory(), WordEncoder(), Config(), update=update, work_dir=tmp_path, monitor=monitor
    )
    entry = ex.run_subtask(Subtask(GO_TO, "apple"))
    reasons = [a.reason for a in entry.attempts]
    assert entry.ok and len(entry.attempts) == 2, reasons
    assert reasons[0].startswith("after the memory update: apple")
    assert seen == ["arrived"]  # judged once, at the arrival that counts
    x, y, _ = matrix_to_pose(robot.base_pose())
    assert np.hypot(x - 1.17, y - 0.3) <= Config().navigation.fallback_goal_distance_m + 0.03


def test_pick_up_acts_on_the_object_the_go_to_reached(tmp_path: Path) -> None:
    objs = _objects()
    # a second apple on the table's far side; the grounding prefers the first ("apple")
    objs["a2"] = MapObject("a2", "apple", box_voxels((1.1, 0.3, 0.74), (1.16, 0.36, 0.8), 0.01))
    mem = Memory(list(objs.values()), build_graph(objs))
    robot = DummyRobot(start=(-1.2, -0.45, 0.0), obstacles=[Rect("table", 0.6, -0.4, 1.2, 0.4)])
    ex = Executor(robot, mem, WordEncoder(), Config())
    first = ex._ground("apple", frozenset())
    assert not isinstance(first, NotFound)
    other = "a2" if first.id != "a2" else "apple"
    ex.visited["apple"] = other  # the Go to fell back to the other apple
    got = ex._visited_or_ground("apple", frozenset())
    assert not isinstance(got, NotFound) and got.id == other
    # once it is gone from the memory (picked, or removed by an update) grounding decides
    ex.memory = Memory([o for o in mem.objects if o.id != other], mem.graph)
    again = ex._visited_or_ground("apple", frozenset())
    assert not isinstance(again, NotFound) and again.id != other


def test_an_arrival_turns_to_face_the_nearest_point() -> None:
    robot = DummyRobot(start=(-1.2, -0.45, 0.0), obstacles=[Rect("table", 0.6, -0.4, 1.2, 0.4)])
    ex = Executor(robot, _memory(), WordEncoder(), Config())
    entry = ex.run_subtask(Subtask(GO_TO, "apple"))
    assert entry.ok
    x, y, yaw = matrix_to_pose(robot.base_pose())
    pts = np.asarray(_objects()["apple"].voxels.centres())[:, :2]
    k = int(np.argmin(np.hypot(pts[:, 0] - x, pts[:, 1] - y)))
    err = np.rad2deg(np.arctan2(pts[k, 1] - y, pts[k, 0] - x) - yaw)
    assert abs((err + 180) % 360 - 180) <= Config().executor.reface_deg + 0.5
