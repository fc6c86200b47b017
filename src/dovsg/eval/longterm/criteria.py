"""Success criteria of the long-term benchmark, judged on the simulator's truth.

Navigation, pick and place use issue 11's criteria (as ``dovsg.eval.skills`` does): the true
base within 0.6 m of the target's box, facing it within 15 degrees; picked = the gripper holds
the right object lifted at least ``lift_m`` - 2 cm; placed = released and, after settling, the
object's ground-truth parent is the destination ("on" or "inside"). A task succeeds when its
``success`` condition of ``trial.json`` holds at its end; a trial (long-term) when both do.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dovsg.navigation.bench import SUCCESS_DISTANCE_M, SUCCESS_YAW_DEG
from dovsg.robot.base_motion import matrix_to_pose, wrap


def arrived(robot: Any, world: Any, inst: Any) -> bool:
    lo, hi = world.aabb(inst)
    x, y, yaw = matrix_to_pose(robot.true_base_pose())
    near = np.clip([x, y], lo[:2], hi[:2])
    dist = float(np.hypot(near[0] - x, near[1] - y))
    if dist < 1e-6:
        return False  # inside the box: not a valid arrival
    err = abs(np.rad2deg(wrap(float(np.arctan2(near[1] - y, near[0] - x)) - yaw)))
    return dist <= SUCCESS_DISTANCE_M and err <= SUCCESS_YAW_DEG


def picked(robot: Any, world: Any, inst: Any, z0: float, lift_m: float) -> bool:
    held = robot.held_object
    held = held() if callable(held) else held  # a property on SimRobot (a method before)
    if not robot.is_holding() or held != inst.key:
        return False
    lo, _ = world.aabb(inst)
    return bool(lo[2] >= z0 + lift_m - 0.02)


def parent_of(graph: dict[str, Any], gt_id: str) -> tuple[str, str] | None:
    for e in graph["edges"]:
        if e["child"] == gt_id:
            return str(e["parent"]), str(e["relation"])
    return None


def condition_holds(graph: dict[str, Any], cond: dict[str, Any]) -> bool:
    """``{"object", "parent", "relation": [...]}`` of ``trial.json``'s ``success`` list."""
    got = parent_of(graph, cond["object"])
    return got is not None and got[0] == cond["parent"] and got[1] in cond["relation"]


__all__ = ["arrived", "condition_holds", "parent_of", "picked"]
