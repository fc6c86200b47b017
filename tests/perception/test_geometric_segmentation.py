from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dovsg.config import Config, GeometricConfig
from dovsg.fixtures import SOLIDS
from dovsg.perception.geometric import (
    FLOOR,
    OBJECT,
    TABLE,
    WALL,
    GeometricSegmenter,
    cluster_rest,
    plane_label,
    segment_frame,
)
from dovsg.perception.text import HashingTextEncoder

# Hand-made boxes in the 7-Scenes redkitchen world frame (metres, x/y/z min and max): pixels
# picked by eye around each object in frames 250-500, back-projected with the dataset poses,
# points above the fitted table plane, 2nd-98th percentiles (table: 1st-99th of its top).
KITCHEN_BOXES = {
    "table": ((-0.82, -0.23, 1.44), (1.15, 0.18, 2.27)),
    "white mug": ((-0.78, -0.19, 1.89), (-0.66, -0.10, 1.97)),
    "patterned mug": ((0.24, -0.11, 1.76), (0.35, -0.02, 1.85)),
    "plastic box": ((0.45, -0.13, 1.62), (0.70, 0.04, 1.87)),
}


def test_plane_labels() -> None:
    cfg = GeometricConfig()
    up = np.array([0.0, 0.0, 1.0])
    assert plane_label(up, 0.02, cfg) == FLOOR
    assert plane_label(-up, 0.74, cfg) == TABLE
    assert plane_label(np.array([1.0, 0.0, 0.05]), 1.0, cfg) == WALL
    assert plane_label(np.array([1.0, 0.0, 1.0]) / np.sqrt(2), 0.5, cfg) is None


def test_clusters_split_at_gaps_and_colour_edges() -> None:
    cfg = GeometricConfig(min_segment_px=10)
    h, w = 20, 30
    v, u = np.mgrid[0:h, 0:w]
    pts = np.stack([u * 0.005, v * 0.005, np.full((h, w), 1.0)], -1)
    pts[:, 20:, 2] = 1.3  # a 30 cm depth step between columns 19 and 20
    lab = np.zeros((h, w, 3), np.float32)
    lab[:10, :20] = (50, 60, 0)  # a colour edge between rows 9 and 10 on the left
    free = np.ones((h, w), bool)
    segs = cluster_rest(pts, lab, free, cfg)
    sizes = sorted(int(s.mask.sum()) for s in segs)
    assert sizes == [200, 200, 200]
    assert all(s.label == OBJECT for s in segs)
    assert cluster_rest(pts, lab, np.zeros((h, w), bool), cfg) == []


def test_synthetic_room_floor_walls_and_objects() -> None:
    from dovsg.fixtures import synthetic_scan

    frames, masks = synthetic_scan(n_frames=4, width=160, height=120)
    cfg = Config()
    cfg.scan.depth_max_m = 6.0
    cfg.geometric.pixel_stride = 1
    segs = segment_frame(frames[0], cfg)
    labels = {s.label for s in segs}
    assert FLOOR in labels and WALL in labels and OBJECT in labels
    floor_px = np.zeros(masks[0].shape, bool)
    for s in segs:
        if s.label == FLOOR:
            floor_px |= s.mask
    # the floor segments are floor pixels of the ground truth
    assert (masks[0][floor_px] == 1).mean() > 0.95
    box = next(s for s in SOLIDS if s.name == "box").instance
    dets = GeometricSegmenter(cfg, HashingTextEncoder()).frame(frames[0])
    assert len(dets) == len(segs)
    best = max(
        (d for d in dets if d.label != FLOOR),
        key=lambda d: (d.mask & (masks[0] == box)).sum() / (d.mask | (masks[0] == box)).sum(),
    )
    assert (best.mask & (masks[0] == box)).sum() / (best.mask | (masks[0] == box)).sum() > 0.7
    assert all(np.isclose(np.linalg.norm(d.visual_feature), 1.0) for d in dets)
    assert segment_frame(dataclasses.replace(frames[0], pose=None), cfg) == []


def _aabb_iou(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]) -> float:
    lo, hi = np.maximum(a[0], b[0]), np.minimum(a[1], b[1])
    inter = float(np.prod(np.clip(hi - lo, 0, None)))
    union = float(np.prod(a[1] - a[0]) + np.prod(b[1] - b[0])) - inter
    return inter / union


def test_redkitchen_table_mugs_and_box(redkitchen) -> None:
    from dovsg.io import open_dataset
    from dovsg.mapping.run import load_frames, map_frames

    cfg = Config()
    cfg.floor.sample_points = 50000  # a coarser floor fit keeps the test short
    cfg.floor.ransac_iterations = 300
    reader = open_dataset(redkitchen)
    frames, transform = load_frames(reader, list(range(250, 500, 12)), cfg)
    assert transform is not None
    seg = GeometricSegmenter(cfg, HashingTextEncoder())
    _, omap, _, _, _ = map_frames(frames, seg.frame, cfg)
    back = np.linalg.inv(transform)
    boxes = []
    for obj in omap:
        c = obj.voxels.centres() @ back[:3, :3].T + back[:3, 3]  # into the dataset's frame
        # robust extent: views registered 1-2 cm apart thicken a fused object's outer shell
        boxes.append((obj, (np.percentile(c, 5, axis=0), np.percentile(c, 95, axis=0))))
    found = {}
    for name, (lo, hi) in KITCHEN_BOXES.items():
        ious = [(_aabb_iou(bb, (np.array(lo), np.array(hi))), o.id) for o, bb in boxes]
        found[name] = max(ious)
    assert all(iou >= 0.5 for iou, _ in found.values()), found
    # one segment per box: four different map objects
    assert len({oid for _, oid in found.values()}) == 4
    table = next(o for o in omap if o.id == found["table"][1])
    assert table.label == TABLE
    assert pytest.approx(1.0) == np.linalg.norm(table.visual_feature)
