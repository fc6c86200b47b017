"""Objects a scan sees only beyond the hand-held 2 m depth cap are still mapped."""

from __future__ import annotations

import numpy as np

from dovsg.config import Config
from dovsg.eval.mapping_quality import ground_truth_instances
from dovsg.fixtures import LABELS, SOLIDS, default_intrinsics, render
from dovsg.geometry.transforms import look_at
from dovsg.mapping.mapper import Mapper, lift_depth_max
from dovsg.perception.base import Detection
from dovsg.types import RGBDFrame

BOX = next(s for s in SOLIDS if s.name == "box")


def _corner_frames() -> tuple[list[RGBDFrame], list[np.ndarray]]:
    """Four views of the fixture's box from near the room's corners, 2.2-2.4 m away."""
    intr = default_intrinsics(96, 72)
    target = (np.array(BOX.lo) + np.array(BOX.hi)) / 2
    frames, masks = [], []
    for k, (x, y) in enumerate([(3.8, 2.8), (0.3, 2.8), (3.8, 0.2), (3.7, 2.7)]):
        pose = look_at(np.array([x, y, 1.4]), target)
        rgb, depth, inst = render(pose, intr)
        frames.append(RGBDFrame(rgb, depth, intr, pose, frame_id=f"{k:06d}", index=k))
        masks.append(inst)
    return frames, masks


def _detections(inst: np.ndarray) -> list[Detection]:
    out = []
    for iid in np.unique(inst).tolist():
        mask = inst == iid
        f = np.zeros(8, np.float32)
        f[iid % 8] = 1.0
        ys, xs = np.nonzero(mask)
        box = np.array([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1], np.float32)
        out.append(Detection(mask, box, LABELS[iid], 0.9, f, f))
    return out


def _box_distances(frames: list[RGBDFrame], masks: list[np.ndarray]) -> list[float]:
    return [
        float(np.median(f.depth[m == BOX.instance])) for f, m in zip(frames, masks, strict=True)
    ]


def _map(cfg: Config) -> list[str]:
    frames, masks = _corner_frames()
    mapper = Mapper(cfg, expected_frames=len(frames))
    for frame, inst in zip(frames, masks, strict=True):
        mapper.integrate(frame, _detections(inst))
    omap, _ = mapper.finalize()
    return sorted(o.label for o in omap)


def _config(lift_m: float) -> Config:
    cfg = Config()
    cfg.voxel.size_m = 0.05  # coarse voxels for the tiny images
    assert cfg.scan.depth_max_m == 2.0  # the hand-held scan's cap
    cfg.mapping.lift_depth_max_m = lift_m
    return cfg


def test_the_views_see_the_box_only_beyond_two_metres() -> None:
    frames, masks = _corner_frames()
    dist = _box_distances(frames, masks)
    assert min(dist) > 2.1 and max(dist) < 2.6


def test_an_object_seen_only_beyond_the_scan_depth_cap_is_mapped() -> None:
    assert "box" in _map(_config(3.5))
    # the scan's 2 m cap alone (the rule before) lifts none of its pixels
    assert "box" not in _map(_config(0.0))


def test_the_lifting_depth_is_the_larger_of_the_scan_and_mapping_caps() -> None:
    cfg = _config(3.5)
    assert lift_depth_max(cfg) == 3.5
    cfg.scan.depth_max_m = 4.0  # an update raises the scan's cap for its views
    assert lift_depth_max(cfg) == 4.0
    assert lift_depth_max(_config(0.0)) == 2.0


def test_the_mapping_truth_covers_the_range_the_mapper_lifts() -> None:
    frames, masks = _corner_frames()
    views = list(zip(frames, masks, strict=True))
    instances = {k: {"label": v} for k, v in LABELS.items()}
    far = {g.label for g in ground_truth_instances(views, instances, _config(3.5), min_voxels=3)}
    near = {g.label for g in ground_truth_instances(views, instances, _config(0.0), min_voxels=3)}
    assert "box" in far and "box" not in near
