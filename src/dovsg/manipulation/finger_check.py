"""Will the open fingers get past the object on the way down? (ours, beyond the release)

The heuristic sizes a grasp by the footprint's PCA extent, which is the object's width across
the fingers only for box-like shapes and only when the grasp is centred on it, and it puts the
TCP up to 5 cm into the object, which the release's gripper allows but the simulated xArm's
does not: its palm and inner knuckles sit just behind the TCP between the fingers, so a cup's
rim or the near half of a bottle taken from the side hits them. Two checks, in the TCP frame of
the candidate (z = approach, y = finger travel):

1. palm: the grasp backs off along the approach until no target point under the palm
   (``palm_half_m``) is closer to it than ``palm_gap_m`` behind the TCP;
2. fingers: the fingers sweep a narrow slab; the target points within half a pad width (plus a
   clearance) of the finger plane, between the palm gap and the fingertips' depth, must fit
   inside the opening less a clearance per finger; the grasp is re-centred on them, so both
   fingers clear the object by the same margin.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dovsg.config import ManipulationConfig
from dovsg.manipulation.grasp import (
    GraspCandidate,
    GraspError,
    alternative_grasps,
    heuristic_grasps,
)


def fit_fingers(
    points: NDArray[np.float64], cand: GraspCandidate, opening_m: float, cfg: ManipulationConfig
) -> tuple[GraspCandidate | None, str]:
    """The candidate backed off until the palm clears the object, re-centred between the
    fingers, with its swept width; or None and why."""
    rot, pos = cand.tcp_to_base[:3, :3], cand.tcp_to_base[:3, 3]
    q = (np.asarray(points, dtype=np.float64).reshape(-1, 3) - pos) @ rot
    # the palm and the inner knuckles sit just behind the TCP between the fingers: back the
    # grasp off along the approach until the object's nearest point there is palm_gap away
    px, py = cfg.palm_half_m
    under_palm = (np.abs(q[:, 0]) <= px + cfg.finger_clearance_m) & (
        np.abs(q[:, 1]) <= py + cfg.finger_clearance_m
    )
    back = 0.0
    if under_palm.any():
        back = max(0.0, -cfg.palm_gap_m - float(q[under_palm, 2].min()))
    q = q + np.array([0.0, 0.0, back])
    slab = (
        (np.abs(q[:, 0]) <= cfg.finger_pad_half_m + cfg.finger_clearance_m)
        & (q[:, 2] <= cfg.fingertip_below_tcp_m)
        & (q[:, 2] >= -cfg.palm_gap_m - 1e-9)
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
    pose[:3, 3] = pos + rot[:, 1] * (lo + hi) / 2 - rot[:, 2] * back
    return GraspCandidate(pose, cand.kind, width, cand.score, cand.tier), ""


def feasible_grasps(
    points: NDArray[np.float64],
    opening_m: float,
    cfg: ManipulationConfig | None = None,
    alternatives: bool = True,
) -> list[GraspCandidate]:
    """The heuristic grasps (and, with ``alternatives``, :func:`alternative_grasps`) whose
    fingers clear the object, re-centred; raises :class:`GraspError` naming every reason when
    none does."""
    cfg = cfg or ManipulationConfig()
    out, reasons = [], []
    cands = heuristic_grasps(points, cfg)
    if alternatives:
        cands += alternative_grasps(points, cfg)
    for cand in cands:
        fitted, why = fit_fingers(points, cand, opening_m, cfg)
        if fitted is None:
            reasons.append(why)
        else:
            out.append(fitted)
    if not out:
        raise GraspError("; ".join(dict.fromkeys(reasons)))
    return out


__all__ = ["feasible_grasps", "fit_fingers"]
