"""Manipulation: heuristic grasps, their ranking, a slot for learned grasp generators, and
the place pose."""

from dovsg.manipulation.finger_check import feasible_grasps, fit_fingers
from dovsg.manipulation.grasp import (
    GraspCandidate,
    GraspError,
    GraspGenerator,
    grasp_cost,
    heuristic_grasps,
    rank_grasps,
)
from dovsg.manipulation.place import place_pose, place_position

__all__ = [
    "GraspCandidate",
    "GraspError",
    "GraspGenerator",
    "feasible_grasps",
    "fit_fingers",
    "grasp_cost",
    "heuristic_grasps",
    "place_pose",
    "place_position",
    "rank_grasps",
]
