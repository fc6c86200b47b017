"""Manipulation: heuristic grasps, their ranking, a slot for learned grasp generators, and
the place pose."""

from dovsg.manipulation.finger_check import feasible_grasps, fit_fingers
from dovsg.manipulation.grasp import (
    GraspCandidate,
    GraspError,
    GraspGenerator,
    alternative_grasps,
    grasp_cost,
    heuristic_grasps,
    rank_grasps,
)
from dovsg.manipulation.place import place_pose, place_position
from dovsg.manipulation.surface import (
    HeldObject,
    PlaceCandidate,
    held_from_grasp,
    out_of_reach_by,
    place_candidates,
    surface_centres,
    upright_rotation,
)

__all__ = [
    "GraspCandidate",
    "GraspError",
    "GraspGenerator",
    "HeldObject",
    "PlaceCandidate",
    "alternative_grasps",
    "feasible_grasps",
    "fit_fingers",
    "grasp_cost",
    "held_from_grasp",
    "heuristic_grasps",
    "out_of_reach_by",
    "place_candidates",
    "place_pose",
    "place_position",
    "rank_grasps",
    "surface_centres",
    "upright_rotation",
]
