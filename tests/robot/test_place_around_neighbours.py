"""Place when the arm's motion to the drop pose is refused: from above, raised, another centre."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dovsg.config import Config
from dovsg.robot.dummy import DummyRobot
from dovsg.robot.executor import Executor
from dovsg.robot.protocol import Collision, MotionResult
from dovsg.robot.skill_place import _any_out_of_reach
from dovsg.types import Pose
from tests.robot.test_executor import APPLE_TO_BASKET, _memory, _robot
from tests.word_encoder import WordEncoder


def _refusing(
    floor_z: float, swing_z: float | None = None, hits: str = "basket"
) -> tuple[DummyRobot, list[float]]:
    """The test room's robot; while it holds something, an arm pose whose TCP is below
    ``floor_z`` (the held object hangs into the basket's rim: more of it is below the gripper
    than its points showed) is refused with a collision at the basket, and so is a direct
    swing (not a straight line) to a TCP below ``swing_z`` (the sweep from home clips the
    rim). Returns the robot and the TCP heights of the poses asked for while placing."""
    robot = _robot()
    asked: list[float] = []
    pose_move = robot.move_arm_pose  # the dummy's line ends where its pose move does
    hit = Collision(hits, hits, (0.0, 0.0, 0.2), "held object")

    def placing() -> bool:
        at_basket = float(np.hypot(*(robot.base_pose()[:2, 3] - (-0.75, 1.35)))) < 1.0
        return robot.is_holding() and at_basket

    def refused(target: Pose, line: bool) -> bool:
        z = float(target[2, 3])
        return placing() and (z < floor_z or (not line and swing_z is not None and z < swing_z))

    def move_pose(target: Pose) -> MotionResult:
        if placing():
            asked.append(round(float(target[2, 3]), 3))
        if refused(target, False):
            return MotionResult(False, f"arm motion refused: {hit.describe()}", hit)
        return pose_move(target)

    def move_line(target: Pose) -> MotionResult:
        if refused(target, True):
            return MotionResult(False, f"arm motion refused: {hit.describe()}", hit)
        return pose_move(target)

    robot.move_arm_pose = move_pose  # type: ignore[method-assign,assignment]
    robot.move_arm_line = move_line  # type: ignore[method-assign,assignment]
    return robot, asked


def _place(robot: DummyRobot, tmp_path: Path) -> dict[str, object]:
    ex = Executor(robot, _memory(), WordEncoder(), Config(), work_dir=tmp_path)
    log = ex.run(APPLE_TO_BASKET)
    assert [e.ok for e in log[:3]] == [True, True, True]
    last = log[3].attempts[-1]
    return {"ok": last.ok, "reason": last.reason, **last.detail}


def test_a_drop_pose_the_held_object_cannot_take_is_approached_higher(tmp_path: Path) -> None:
    plain = _place(_robot(), tmp_path / "plain")
    assert plain["ok"] and "raised_m" not in plain
    # the plain run's drop pose (TCP height) is the one the refusing robot will refuse
    robot, asked = _refusing(floor_z=10.0)
    _place(robot, tmp_path / "probe")
    pre_z = asked[0]
    step = Config().executor.approach_above_m / 3
    robot, asked = _refusing(floor_z=pre_z + 0.6 * step)
    out = _place(robot, tmp_path / "raised")
    assert out["ok"], out
    assert out["raised_m"] == round(step, 3) and out["tried"] == 1
    # the pose itself, then from above (refused going down), then one third higher
    assert asked[:3] == [pre_z, round(pre_z + 3 * step, 3), round(pre_z + step, 3)]


def test_a_swing_that_clips_a_rim_goes_via_above_and_lowers_to_the_release(
    tmp_path: Path,
) -> None:
    probe, asked = _refusing(floor_z=10.0)
    _place(probe, tmp_path / "probe")
    pre_z = asked[0]
    robot, asked = _refusing(floor_z=-1.0, swing_z=pre_z + 0.01)
    out = _place(robot, tmp_path / "via")
    assert out["ok"] and "raised_m" not in out, out
    plain = _place(_robot(), tmp_path / "plain")
    assert out["lowered_m"] == plain["lowered_m"]  # down to the same release height
    assert asked[1] > pre_z  # the second try was the pose above


def test_a_drop_pose_refused_at_every_height_fails_with_the_reasons(tmp_path: Path) -> None:
    robot, _ = _refusing(floor_z=10.0)
    out = _place(robot, tmp_path)
    assert not out["ok"]
    reason = str(out["reason"])
    assert reason.startswith("drop pose: ") and "held object hits basket" in reason
    assert "stepped_closer_m" not in out  # a collision is not helped by stepping closer


def test_a_step_closer_when_some_centre_failed_on_reach_alone() -> None:
    both = (
        "drop pose: surface drop pose at (0.75, 0.01): target beyond the arm's reach "
        "(0.72 m > 0.7 m); formula drop pose at (0.46, -0.19): arm motion refused: "
        "held object hits bowl (body:25) at (2.08, 0.53, 0.61)"
    )
    assert _any_out_of_reach(both)
    assert not _any_out_of_reach(
        "drop pose: surface drop pose at (0.5, 0.0): arm motion refused: held object hits "
        "tv stand (body:6) at (1.33, 1.42, 0.50)"
    )


def test_a_drop_pose_that_hits_a_neighbour_is_not_raised_over_it(tmp_path: Path) -> None:
    """Raised above a bowl beside the drop centre, the object would land on the bowl."""
    probe, asked = _refusing(floor_z=10.0)
    _place(probe, tmp_path / "probe")
    pre_z = asked[0]
    step = Config().executor.approach_above_m / 3
    robot, asked = _refusing(floor_z=pre_z + 0.6 * step, hits="bowl")
    out = _place(robot, tmp_path / "bowl")
    assert not out["ok"] and "held object hits bowl" in str(out["reason"])
    assert round(pre_z + step, 3) not in asked  # never tried higher
