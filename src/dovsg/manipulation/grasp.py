"""Grasp poses from an object's points (the release's heuristic) and their ranking.

All poses are TCP poses in the robot **base** frame (the Robot protocol's arm frame): the
gripper's z axis is the approach direction, its y axis the finger travel.

Heuristic: from the target's points, H = vertical extent and W = the narrow horizontal
extent (the minor axis of the footprint, by PCA of x, y). A tall object (H > 2 W,
``side_grasp_aspect``) is grasped from the side at mid-height, approaching horizontally from
the robot, fingers closing horizontally; anything else top-down at the footprint centre,
the TCP lowered min(0.05, H / 3) below the top, fingers closing across the narrow side; the
TCP stays ``fingertip_below_tcp_m`` above the object's bottom (our TCP is the pad centre, and
the fingertips reach below it), so low objects are taken higher rather than the fingers
hitting the table.

Ranking (release): cost = 0.7 x rotation + 0.3 x translation from the gripper's start pose,
rotation the geodesic angle in radians / pi (in [0, 1]) and translation in metres, so the
arm prefers grasps it can reach without turning its wrist around.

A learned generator (AnyGrasp-like) plugs in through :class:`GraspGenerator`; its
candidates are ranked the same way.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from dovsg.config import ManipulationConfig
from dovsg.errors import DovsgError
from dovsg.types import Pose


class GraspError(DovsgError):
    """No grasp can be computed (too few points, degenerate input)."""


@dataclass(frozen=True)
class GraspCandidate:
    tcp_to_base: Pose  # 4x4
    kind: str  # "top" | "side" | a generator's own label
    width_m: float  # the object's extent across the fingers
    score: float = 1.0  # a generator's confidence; the heuristic gives 1
    tier: int = 0  # 0: the rule's grasp; 1: an alternative, tried only after every tier 0


class GraspGenerator(Protocol):
    """A learned grasp proposer: points (N, 3) and colours (N, 3) in the base frame ->
    candidates. Implementations live behind lazy imports; none is required."""

    def propose(
        self, points: NDArray[np.float64], colours: NDArray[np.float64] | None
    ) -> list[GraspCandidate]: ...


def _frame(approach: NDArray[np.float64], fingers: NDArray[np.float64]) -> NDArray[np.float64]:
    z = approach / np.linalg.norm(approach)
    y = fingers - z * float(fingers @ z)
    y /= np.linalg.norm(y)
    return np.stack([np.cross(y, z), y, z], axis=1)


def _pose(rot: NDArray[np.float64], pos: NDArray[np.float64]) -> Pose:
    m = np.eye(4)
    m[:3, :3] = rot
    m[:3, 3] = pos
    return m


def footprint(
    points: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """PCA of the points' x, y: (centre of the oriented box (2,), minor axis (2,), extents
    (major, minor))."""
    xy = points[:, :2]
    mean = xy.mean(axis=0)
    cov = np.cov((xy - mean).T) if len(xy) > 1 else np.eye(2)
    _, vecs = np.linalg.eigh(cov)
    major, minor = vecs[:, 1], vecs[:, 0]
    a, b = (xy - mean) @ major, (xy - mean) @ minor
    centre = mean + major * (a.max() + a.min()) / 2 + minor * (b.max() + b.min()) / 2
    return centre, minor, np.array([a.max() - a.min(), b.max() - b.min()])


def _target_shape(
    points: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], float, float, float, float]:
    """The points' footprint centre and minor axis, bottom and top z, height and
    (narrow-side) width, after checking them: what every grasp rule reads."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(pts) < 3 or not np.isfinite(pts).all():
        raise GraspError(f"need >= 3 finite target points for a grasp, got {len(pts)}")
    centre, minor, ext = footprint(pts)
    z_lo, z_hi = float(pts[:, 2].min()), float(pts[:, 2].max())
    return centre, minor, z_lo, z_hi, z_hi - z_lo, float(ext[1])


def heuristic_grasps(
    points: NDArray[np.float64], cfg: ManipulationConfig | None = None
) -> list[GraspCandidate]:
    """The heuristic grasp and its finger-swapped twin (the same grasp turned 180 degrees
    about the approach axis; which one the wrist prefers is decided by :func:`rank_grasps`)."""
    cfg = cfg or ManipulationConfig()
    centre, minor, z_lo, z_hi, height, width = _target_shape(points)
    out: list[GraspCandidate] = []
    if height > cfg.side_grasp_aspect * width:
        horiz = np.array([centre[0], centre[1], 0.0])
        if np.linalg.norm(horiz) < 1e-6:
            raise GraspError("side grasp of an object at the base origin has no approach")
        approach = horiz / np.linalg.norm(horiz)
        fingers = np.cross([0.0, 0.0, 1.0], approach)
        pos = np.array([centre[0], centre[1], (z_lo + z_hi) / 2])
        for sign in (1.0, -1.0):
            out.append(GraspCandidate(_pose(_frame(approach, sign * fingers), pos), "side", width))
    else:
        # the rule's lowering, but never so low that the fingertips touch the support
        z = max(z_hi - min(cfg.top_grasp_lowering_m, height / 3), z_lo + cfg.fingertip_below_tcp_m)
        pos = np.array([centre[0], centre[1], z])
        fingers = np.array([minor[0], minor[1], 0.0])
        for sign in (1.0, -1.0):
            rot = _frame(np.array([0.0, 0.0, -1.0]), sign * fingers)
            out.append(GraspCandidate(_pose(rot, pos), "top", width))
    return out


def alternative_grasps(
    points: NDArray[np.float64], cfg: ManipulationConfig | None = None
) -> list[GraspCandidate]:
    """Grasps beyond the rule, tried only when its own fail (ours): the rule picks one grasp
    kind and one approach, which fails on a flat-faced object turned broadside to the robot (a
    picture frame 16 cm wide across the fingers), on an arm that cannot reach that approach, or
    on a neighbour in the way. The alternatives (tier 1):

    * side grasps approaching along the footprint's major axis from both ends, so that the
      fingers close across its narrow side, at mid-height;
    * the kind the rule did not choose: top-down (the rule's lowering, fingers across the
      narrow side) for a tall object, or the side grasp from the robot for an object tall
      enough for the finger pads to clear its support.
    """
    cfg = cfg or ManipulationConfig()
    centre, minor, z_lo, z_hi, height, width = _target_shape(points)
    side_rule = height > cfg.side_grasp_aspect * width
    mid = np.array([centre[0], centre[1], (z_lo + z_hi) / 2])
    out: list[GraspCandidate] = []
    # the pads (their half width + a clearance) stay above the support when taken from the side
    side_ok = height / 2 >= cfg.finger_pad_half_m + 2 * cfg.finger_clearance_m
    if side_ok:
        major = np.array([-minor[1], minor[0], 0.0])
        fingers = np.array([minor[0], minor[1], 0.0])
        for approach in (major, -major):
            out.append(GraspCandidate(_pose(_frame(approach, fingers), mid), "side", width, 1.0, 1))
    if side_rule:
        z = max(z_hi - min(cfg.top_grasp_lowering_m, height / 3), z_lo + cfg.fingertip_below_tcp_m)
        fingers = np.array([minor[0], minor[1], 0.0])
        for sign in (1.0, -1.0):
            rot = _frame(np.array([0.0, 0.0, -1.0]), sign * fingers)
            out.append(
                GraspCandidate(
                    _pose(rot, np.array([centre[0], centre[1], z])), "top", width, 1.0, 1
                )
            )
    elif side_ok and np.hypot(centre[0], centre[1]) > 1e-6:
        approach = np.array([centre[0], centre[1], 0.0]) / np.hypot(centre[0], centre[1])
        fingers = np.cross([0.0, 0.0, 1.0], approach)
        for sign in (1.0, -1.0):
            out.append(
                GraspCandidate(_pose(_frame(approach, sign * fingers), mid), "side", width, 1.0, 1)
            )
    return out


def rotation_angle(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    """Geodesic angle (radians) between two rotation matrices."""
    c = (np.trace(a.T @ b) - 1.0) / 2.0
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def grasp_cost(cand: GraspCandidate, start: Pose, cfg: ManipulationConfig | None = None) -> float:
    cfg = cfg or ManipulationConfig()
    rot = rotation_angle(start[:3, :3], cand.tcp_to_base[:3, :3]) / np.pi
    trans = float(np.linalg.norm(start[:3, 3] - cand.tcp_to_base[:3, 3]))
    return cfg.rotation_weight * rot + cfg.translation_weight * trans


def rank_grasps(
    candidates: list[GraspCandidate], start: Pose, cfg: ManipulationConfig | None = None
) -> list[GraspCandidate]:
    """Candidates, cheapest first within each tier (the rule's grasps before the
    alternatives; stable for equal costs)."""
    if not candidates:
        raise GraspError("no grasp candidates to rank")
    costs = [grasp_cost(c, np.asarray(start, dtype=np.float64), cfg) for c in candidates]
    tiers = [c.tier for c in candidates]
    return [candidates[i] for i in np.lexsort((costs, tiers))]
