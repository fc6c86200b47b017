"""Grasping from live perception: the target's points from the views the robot takes now.

At a Pick up the memory's points of the object may be stale (it moved since the scan, or the
base estimate drifted). OK-Robot-style, the robot looks again: it captures its observation
views, runs the perception back end on them, keeps the masks whose label matches the grounded
object's (text similarity >= ``grounding.min_score``) and that lie near where the memory puts
it, and lifts their depth into the **base frame** through each view's ``camera_to_base``
(exact arm kinematics), so the grasp does not depend on the odometry at all. Only the choice
of which matching mask is the target uses the base estimate (within
``executor.live_match_radius_m`` of the grounded centroid).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import Config
from dovsg.geometry.camera import backproject
from dovsg.mapping.lifting import largest_dbscan_cluster
from dovsg.perception.base import TextEncoder
from dovsg.planning.grounding import Grounded
from dovsg.robot.protocol import Observation, Robot, RobotError


def erode(mask: NDArray[np.bool_], px: int) -> NDArray[np.bool_]:
    """Binary erosion by ``px`` pixels (4-neighbour), so mask edges (mixed depth) drop out."""
    out = mask.copy()
    for _ in range(px):
        inner = out.copy()
        inner[1:, :] &= out[:-1, :]
        inner[:-1, :] &= out[1:, :]
        inner[:, 1:] &= out[:, :-1]
        inner[:, :-1] &= out[:, 1:]
        out = inner
    return out


class LivePerception:
    """``target_points(target) -> (points in the base frame or None, info)``."""

    def __init__(
        self,
        robot: Robot,
        cfg: Config,
        encoder: TextEncoder,
        work_dir: Path,
        perception: str = "oracle",
    ) -> None:
        self.robot, self.cfg, self.encoder = robot, cfg, encoder
        self.work_dir, self.perception = Path(work_dir), perception
        self.captures = 0

    def _detect(self, obs: Observation) -> list[tuple[Any, Any]]:
        from dovsg.io import open_dataset
        from dovsg.mapping.run import build_perception

        perceive = build_perception(self.perception, open_dataset(obs.folder), self.cfg)
        return [(frame, det) for frame in obs.frames for det in perceive(frame)]

    def target_points(self, target: Grounded) -> tuple[NDArray[np.float64] | None, dict[str, Any]]:
        ec = self.cfg.executor
        self.captures += 1
        name = f"live_{self.captures:03d}"
        try:
            obs = self.robot.capture_observations(self.work_dir / name, name)
        except RobotError as exc:  # no view pose reachable: the caller falls back to memory
            return None, {"observation": name, "reason": f"capture: {exc}"[:300]}
        pairs = self._detect(obs)
        info: dict[str, Any] = {"observation": name, "views": len(obs.frames)}
        if not pairs:
            return None, {**info, "reason": "nothing detected"}
        labels = sorted({d.label for _, d in pairs})
        feats = self.encoder.encode_text([target.label, *labels])
        sim = dict(zip(labels, (feats[1:] @ feats[0]).tolist(), strict=True))
        base = self.robot.base_pose()
        world_to_base = np.linalg.inv(base)
        goal_base = world_to_base[:3, :3] @ target.target_point + world_to_base[:3, 3]
        chunks, used = [], []
        for frame, det in pairs:
            if sim[det.label] < self.cfg.grounding.min_score:
                continue
            mask = erode(det.mask, ec.live_mask_erode_px)
            pts, _ = backproject(frame.depth, frame.intrinsics, mask, frame.camera_to_base)
            if len(pts) < 3:
                continue
            d = float(np.linalg.norm(np.median(pts, axis=0) - goal_base))
            if d <= ec.live_match_radius_m:
                chunks.append(pts)
                used.append({"view": frame.frame_id, "label": det.label, "offset_m": round(d, 3)})
        info["masks"] = used
        if not chunks:
            return None, {**info, "reason": f"no {target.label!r} mask near the memory's target"}
        pts = np.concatenate(chunks)
        # one sample per 5 mm cell: views overlap, the heuristic needs shape, not density
        _, first = np.unique(np.floor(pts / 0.005).astype(np.int64), axis=0, return_index=True)
        pts = pts[np.sort(first)]
        keep = largest_dbscan_cluster(pts, ec.live_cluster_eps_m, 5)
        if keep.sum() >= 3:  # stray depth (noise, a neighbour's edge) is not the object
            pts = pts[keep]
        info["points"] = len(pts)
        return pts, info


__all__ = ["LivePerception", "erode"]
