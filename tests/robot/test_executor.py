from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dovsg.config import Config
from dovsg.graph import build_graph
from dovsg.graph.layouts import box_voxels
from dovsg.mapping.objects import MapObject
from dovsg.planning.plan import GO_TO, PICK_UP, PLACE, Subtask
from dovsg.robot.base_motion import matrix_to_pose, pose_to_matrix
from dovsg.robot.dummy import DummyRobot, Rect
from dovsg.robot.executor import Executor, Memory, MemoryUpdate
from dovsg.robot.memory_link import PICKED, PLACED, SkillEvent
from dovsg.robot.protocol import Observation
from tests.word_encoder import WordEncoder

# the plan of "put the apple in the basket"
APPLE_TO_BASKET = [
    Subtask(GO_TO, "apple"),
    Subtask(PICK_UP, "apple"),
    Subtask(GO_TO, "basket"),
    Subtask(PLACE, "apple", "basket"),
]


def room_walls(v: float = 0.02) -> dict[str, MapObject]:
    """The four walls of the 5 m x 4.5 m test room, as map objects."""
    return {
        "w0": MapObject("w0", "wall", box_voxels((-2.0, -2.0, 0.0), (3.0, -1.9, 1.4), v)),
        "w1": MapObject("w1", "wall", box_voxels((-2.0, 2.4, 0.0), (3.0, 2.5, 1.4), v)),
        "w2": MapObject("w2", "wall", box_voxels((-2.0, -2.0, 0.0), (-1.9, 2.5, 1.4), v)),
        "w3": MapObject("w3", "wall", box_voxels((2.9, -2.0, 0.0), (3.0, 2.5, 1.4), v)),
    }


def _memory() -> Memory:
    v = 0.02
    objs = {
        **room_walls(v),
        "table": MapObject("table", "table", box_voxels((0.6, -0.4, 0.70), (1.2, 0.4, 0.74), 0.01)),
        "apple": MapObject(
            "apple", "apple", box_voxels((0.6, -0.03, 0.74), (0.66, 0.03, 0.80), 0.01)
        ),
        "basket": MapObject(
            "basket", "basket", box_voxels((-0.9, 1.2, 0.0), (-0.6, 1.5, 0.2), 0.01)
        ),
    }
    return Memory(list(objs.values()), build_graph(objs))


def _robot() -> DummyRobot:
    return DummyRobot(
        start=(-0.8, -0.8, 0.0),
        obstacles=[Rect("table", 0.6, -0.4, 1.2, 0.4), Rect("basket", -0.9, 1.2, -0.6, 1.5)],
        objects={"apple": (0.63, 0.0, 0.77)},
    )


def test_go_to_pick_up_go_to_place_on_the_dummy_robot(tmp_path: Path) -> None:
    robot = _robot()
    calls: list[str] = []
    events: list[SkillEvent] = []

    class Updater:
        def skill_event(self, event: SkillEvent) -> None:
            events.append(event)

        def __call__(self, memory: Memory, obs: Observation) -> MemoryUpdate:
            calls.append(obs.observation_id)
            return MemoryUpdate(memory, robot.base_pose())  # a perfect relocalisation

    ex = Executor(robot, _memory(), WordEncoder(), Config(), update=Updater(), work_dir=tmp_path)
    log = ex.run(APPLE_TO_BASKET)
    doc = json.loads(json.dumps(ex.episode(), default=str))
    assert [e.ok for e in log] == [True, True, True, True], doc
    assert doc["ok"] and doc["observations"] == 4 and len(calls) == 4
    # the updater is told what was picked and where the gripper took it
    assert [e.kind for e in events] == ["arrived", PICKED, "arrived", PLACED]
    assert events[1].object_id == "apple" and events[3].object_id == "apple"
    moved = events[3].transform
    assert moved is not None and moved.shape == (4, 4)
    assert log[1].attempts[-1].detail["grasp"] == "top"
    assert not robot.is_holding()
    # the apple was released over the basket: within its footprint, above its rim
    pos = robot.objects["apple"]
    assert -0.9 <= pos[0] <= -0.6 and 1.2 <= pos[1] <= 1.5 and pos[2] > 0.2
    assert "close_gripper" in robot.log and "open_gripper" in robot.log


def test_not_found_stops_the_episode_and_place_needs_a_held_object(tmp_path: Path) -> None:
    ex = Executor(_robot(), _memory(), WordEncoder(), Config())
    log = ex.run([Subtask(PICK_UP, "giraffe"), Subtask(GO_TO, "apple")])
    assert len(log) == 1 and not log[0].ok
    assert log[0].attempts[0].reason.startswith("not found")
    ex2 = Executor(_robot(), _memory(), WordEncoder(), Config())
    place = ex2.run_subtask(Subtask(PLACE, "apple", "basket"))
    assert not place.ok and "nothing in the gripper" in place.attempts[0].reason
    assert len(place.attempts) == Config().executor.max_attempts


def test_relocalised_pose_replaces_the_odometry(tmp_path: Path) -> None:
    robot = _robot()
    fixed: list[np.ndarray] = []

    def update(memory: Memory, obs: Observation) -> MemoryUpdate:
        # the relocalisation finds the base 3 cm off where the odometry has it
        x, y, yaw = matrix_to_pose(robot.base_pose())
        fixed.append(pose_to_matrix(x + 0.03, y, yaw))
        return MemoryUpdate(memory, fixed[-1])

    ex = Executor(robot, _memory(), WordEncoder(), Config(), update=update, work_dir=tmp_path)
    entry = ex.run_subtask(Subtask(GO_TO, "apple"))
    # the base stands where the relocalisation put it (it may turn in place to face the apple)
    assert entry.ok and len(fixed) == 1
    assert np.allclose(robot.base_pose()[:2, 3], fixed[0][:2, 3])

    # relocalised back at the start: the arrival does not count, the next try drives again
    start = pose_to_matrix(-0.8, -0.8, 0.0)
    robot2 = _robot()
    ex2 = Executor(
        robot2,
        _memory(),
        WordEncoder(),
        Config(),
        update=lambda memory, obs: MemoryUpdate(memory, start),
        work_dir=tmp_path / "2",
    )
    entry2 = ex2.run_subtask(Subtask(GO_TO, "apple"))
    assert not entry2.ok and len(entry2.attempts) == Config().executor.max_attempts
    assert all(a.reason.startswith("after the memory update") for a in entry2.attempts)
    assert np.allclose(robot2.base_pose(), start)


def test_go_to_an_unreachable_match_fails_and_tries_the_next(tmp_path: Path) -> None:
    mem = _memory()
    # a second apple walled in (a closed box around it): no goal within reach
    v = 0.01
    boxed = box_voxels((1.85, 1.45, 0.0), (2.8, 2.35, 1.0), v, surface=True)
    mem.objects.append(MapObject("box", "box", boxed))
    mem.objects.append(
        MapObject("a0", "apple", box_voxels((2.47, 1.92, 0.5), (2.53, 1.98, 0.56), v))
    )
    ex = Executor(_robot(), mem, WordEncoder(), Config())
    entry = ex.run_subtask(Subtask(GO_TO, "apple"))
    ids = [a.target_id for a in entry.attempts]
    assert entry.ok and ids == ["a0", "apple"]
    assert all("no path" in a.reason for a in entry.attempts[:-1])


def test_pick_up_refuses_objects_wider_than_the_gripper() -> None:
    mem = _memory()
    wide = box_voxels((0.6, -0.3, 0.74), (0.72, -0.18, 0.78), 0.01)  # 12 cm across
    mem.objects.append(MapObject("a0", "apple", wide))
    ex = Executor(_robot(), mem, WordEncoder(), Config())
    assert ex.run_subtask(Subtask(GO_TO, "apple")).ok
    entry = ex.run_subtask(Subtask(PICK_UP, "apple"))
    assert not entry.ok and "wider than the gripper" in entry.attempts[0].reason


def test_pick_up_out_of_reach_steps_the_base_closer_once() -> None:
    probe = _robot()
    mount, reach = probe.description.arm_mount[:3, 3], probe.description.reach_m
    apple = np.array([0.63, 0.0, 0.80])
    # the largest start x along the apple's line where its top is just beyond the reach
    x0 = next(
        x
        for x in np.arange(0.6, -1.5, -0.01)
        if np.linalg.norm(apple - mount - np.array([x, 0.0, 0.0])) > reach + 0.03
    )
    robot = DummyRobot(
        start=(float(x0), 0.0, 0.0),
        obstacles=[Rect("table", 0.6, -0.4, 1.2, 0.4)],
        objects={"apple": (0.63, 0.0, 0.77)},
    )
    ex = Executor(robot, _memory(), WordEncoder(), Config())
    entry = ex.run_subtask(Subtask(PICK_UP, "apple"))
    assert entry.ok, entry.attempts[-1].reason
    assert entry.attempts[0].detail["stepped_closer_m"] == pytest.approx(0.1, abs=0.02)
    assert robot.is_holding()
    cfg = Config()
    cfg.executor.reach_step_m = 0.0  # no stepping: the same pick fails on reach
    robot2 = DummyRobot(start=(float(x0), 0.0, 0.0), objects={"apple": (0.63, 0.0, 0.77)})
    miss = Executor(robot2, _memory(), WordEncoder(), cfg).run_subtask(Subtask(PICK_UP, "apple"))
    assert not miss.ok and "reach" in miss.attempts[0].reason
