"""Will the open fingers get past the object on the way down? (ours, beyond the release)

The heuristic sizes a grasp by the footprint's PCA extent, which is the object's width across
the fingers only for box-like shapes and only when the grasp is centred on it. The fingers,
however, sweep a narrow slab along the approach: every target point within half a pad width
(plus a clearance) of the finger plane and above the fingertips' final depth is passed by the
fingers. Those points' extent along the finger travel is the width that must fit inside the
opening; the grasp is re-centred on them, so the two fingers clear the object by the same margin.
Works in the TCP frame of the candidate (z = approach, y = finger travel).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dovsg.config import ManipulationConfig
from dovsg.manipulation.grasp import GraspCandidate, GraspError, heuristic_grasps


def fit_fingers(
    points: NDArray[np.float64], cand: GraspCandidate, opening_m: float, cfg: ManipulationConfig
) -> tuple[GraspCandidate | None, str]:
    """The candidate re-centred between the fingers with its swept width, or None and why."""
    rot, pos = cand.tcp_to_base[:3, :3], cand.tcp_to_base[:3, 3]
    q = (np.asarray(points, dtype=np.float64).reshape(-1, 3) - pos) @ rot
    slab = (np.abs(q[:, 0]) <= cfg.finger_pad_half_m + cfg.finger_clearance_m) & (
        q[:, 2] <= cfg.fingertip_below_tcp_m
    )
    if slab.sum() < 3:
        return None, f"{cand.kind}: nothing between the fingers"
    lo, hi = float(q[slab, 1].min()), float(q[slab, 1].max())
    width = hi - lo
    room = opening_m - 2 * cfg.finger_clearance_m
    if width >= room:
        return None, (
            f"{cand.kind}: {width:.3f} m wider than the gripper "
            f"({opening_m:.3f} m less {cfg.finger_clearance_m:.3f} m clearance per finger)"
        )
    pose = cand.tcp_to_base.copy()
    pose[:3, 3] = pos + rot[:, 1] * (lo + hi) / 2
    return GraspCandidate(pose, cand.kind, width, cand.score), ""


def feasible_grasps(
    points: NDArray[np.float64], opening_m: float, cfg: ManipulationConfig | None = None
) -> list[GraspCandidate]:
    """The heuristic grasps whose fingers clear the object, re-centred; raises
    :class:`GraspError` naming every reason when none does."""
    cfg = cfg or ManipulationConfig()
    out, reasons = [], []
    for cand in heuristic_grasps(points, cfg):
        fitted, why = fit_fingers(points, cand, opening_m, cfg)
        if fitted is None:
            reasons.append(why)
        else:
            out.append(fitted)
    if not out:
        raise GraspError("; ".join(dict.fromkeys(reasons)))
    return out


__all__ = ["feasible_grasps", "fit_fingers"]
