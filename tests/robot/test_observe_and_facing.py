"""The executor's observe when no view can be captured, and the facing bearing's robustness."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dovsg.config import Config
from dovsg.robot.executor import Executor, Memory, MemoryUpdate
from dovsg.robot.memory_link import PICKED, PLACED, SkillEvent
from dovsg.robot.protocol import Observation, RobotError
from dovsg.robot.skill_go_to import facing_bearing
from tests.robot.test_executor import APPLE_TO_BASKET, _memory, _robot
from tests.word_encoder import WordEncoder


def test_a_failed_capture_skips_the_update_and_its_event_reaches_the_next_one(
    tmp_path: Path,
) -> None:
    robot = _robot()
    real = robot.capture_observations
    fail_at = {2}  # the observation after the pick-up cannot be captured
    captures = {"n": 0}

    def capture(out: Path, obs_id: str | None = None) -> Observation:
        captures["n"] += 1
        if captures["n"] in fail_at:
            raise RobotError("no observation pose was reachable")
        return real(out, obs_id)

    robot.capture_observations = capture  # type: ignore[method-assign]
    batches: list[list[str]] = []

    class Updater:
        def __init__(self) -> None:
            self.pending: list[SkillEvent] = []

        def skill_event(self, event: SkillEvent) -> None:
            self.pending.append(event)

        def __call__(self, memory: Memory, obs: Observation) -> MemoryUpdate:
            batches.append([e.kind for e in self.pending])
            self.pending = []
            return MemoryUpdate(memory, robot.base_pose())

    ex = Executor(robot, _memory(), WordEncoder(), Config(), update=Updater(), work_dir=tmp_path)
    log = ex.run(APPLE_TO_BASKET)
    assert [e.ok for e in log] == [True, True, True, True]
    pick = log[1].attempts[-1].detail["memory_update"]
    assert pick["applied"] is False and pick["refused"].startswith("capture:")
    # the pick-up's event was not lost: the next update gets it before its own
    assert batches == [["arrived"], [PICKED, "arrived"], [PLACED]]


def test_facing_bearing_ignores_a_stray_voxel_in_front_of_a_wide_face() -> None:
    # a 1.5 m wide face 0.45 m ahead (+y) of the base at the origin, one voxel 3 cm proud of
    # it 0.15 m to the left: the face's foot is straight ahead
    xs = np.arange(-0.75, 0.75, 0.01)
    face = np.stack([xs, np.full_like(xs, 0.45)], axis=1)
    stray = np.array([[-0.15, 0.42]])
    pts = np.concatenate([face, face + np.array([0.0, 0.01]), stray])
    nearest = stray[0]
    assert np.isclose(np.hypot(*nearest), np.hypot(pts[:, 0], pts[:, 1]).min())
    bearing = facing_bearing(pts, 0.0, 0.0, 0.02, 5)
    assert abs(np.rad2deg(bearing) - 90.0) < 3.0
    # the single nearest point would have been 19.6 deg off
    assert abs(np.rad2deg(np.arctan2(nearest[1], nearest[0])) - 90.0) > 15.0


def test_facing_bearing_of_a_small_object_is_its_direction() -> None:
    # a 5 cm object 0.5 m away at 30 deg (fewer points than the support: all of them count)
    c = 0.5 * np.array([np.cos(np.pi / 6), np.sin(np.pi / 6)])
    pts = c + np.array([[0, 0], [0.02, 0], [0, 0.02]])
    assert abs(np.rad2deg(facing_bearing(pts, 0.0, 0.0, 0.02, 5)) - 31.0) < 2.5
    # and from the other side, across the +-pi seam
    pts2 = np.array([[-1.0, 0.01], [-1.0, -0.01], [-1.01, 0.0]])
    b = facing_bearing(pts2, 0.0, 0.0, 0.02, 5)
    assert abs(abs(np.rad2deg(b)) - 180.0) < 1.5
