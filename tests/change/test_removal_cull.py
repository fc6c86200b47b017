"""The removal's view cull and pixel window: the same obsolete voxels as testing every voxel."""

from __future__ import annotations

import numpy as np
import pytest

from dovsg import fixtures
from dovsg.change import removal
from dovsg.change.removal import RemovalThresholds, boxes_in_view, obsolete_mask
from dovsg.config import Config
from dovsg.geometry.camera import project
from dovsg.geometry.transforms import look_at
from dovsg.geometry.voxels import VoxelSet
from dovsg.mapping.objects import MapObject, ObjectMap
from dovsg.types import RGBDFrame


def _views() -> list[RGBDFrame]:
    frames, _ = fixtures.synthetic_scan(n_frames=6, width=96, height=72)
    return frames


def _random_map(rng: np.random.Generator, n_objects: int = 40) -> ObjectMap:
    """Blobs all over and around the fixture room (many out of every view, some behind)."""
    omap = ObjectMap()
    for _ in range(n_objects):
        centre = rng.uniform([-2.0, -2.0, -0.5], [6.0, 6.0, 2.5])
        pts = centre + rng.normal(scale=rng.uniform(0.02, 0.6), size=(int(rng.integers(5, 400)), 3))
        cols = rng.uniform(0, 255, size=(pts.shape[0], 3))
        omap.add(MapObject(omap.new_id(), "blob", VoxelSet.from_points(pts, cols, 0.01)))
    return omap


def _unculled_mask(omap: ObjectMap, views: list[RGBDFrame], th: RemovalThresholds) -> np.ndarray:
    objs = [o for o in omap if len(o.voxels)]
    centres = np.concatenate([o.voxels.centres() for o in objs])
    colours = np.concatenate([o.voxels.colours for o in objs]).astype(np.float32)
    gone = np.zeros(centres.shape[0], dtype=bool)
    for view in views:
        gone |= removal.obsolete_in_view(centres, colours, view, th)
    return gone


def test_culled_mask_equals_testing_every_voxel(monkeypatch: pytest.MonkeyPatch) -> None:
    views = _views()
    th = RemovalThresholds.of(Config())
    rng = np.random.default_rng(3)
    omap = _random_map(rng)
    with monkeypatch.context() as m:  # the reference: no cull, the keep band on all pixels
        m.setattr(removal, "_pixel_window", lambda lo, hi, view: None)
        want = _unculled_mask(omap, views, th)
    assert want.sum() > 50  # the case has voxels to remove
    np.testing.assert_array_equal(_unculled_mask(omap, views, th), want)  # the window alone
    for chunk in (1, 7, 512):
        monkeypatch.setattr(removal, "_chunk_boxes", lambda c, k=chunk: _chunks(c, k))
        _, _, got = obsolete_mask(omap, views, th)
        np.testing.assert_array_equal(got, want)


def _chunks(centres: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    starts = np.arange(0, centres.shape[0], k)
    return (
        starts,
        np.minimum.reduceat(centres, starts, axis=0),
        np.maximum.reduceat(centres, starts, axis=0),
    )


def test_a_culled_box_holds_no_voxel_inside_the_image() -> None:
    """Boxes around single points a hair off every image edge, behind and in front."""
    intr = fixtures.default_intrinsics(96, 72)
    pose = look_at(np.array([0.3, -0.2, 1.2]), np.array([2.0, 1.5, 0.6]))
    view = RGBDFrame(
        np.zeros((72, 96, 3), np.uint8), np.ones((72, 96), np.float32), intr, pose, "v", 0
    )
    th = RemovalThresholds.of(Config())
    rng = np.random.default_rng(5)
    # points near the frustum's planes: pixel coordinates around the edges, various depths
    u = rng.choice([-0.5, 95.5, 47.0], 4000) + rng.normal(scale=2.0, size=4000)
    v = rng.choice([-0.5, 71.5, 35.0], 4000) + rng.normal(scale=2.0, size=4000)
    z = rng.uniform(-0.5, th.depth_max_m + 0.5, 4000)
    cam = np.stack([(u - intr.cx) / intr.fx * z, (v - intr.cy) / intr.fy * z, z], axis=1)
    pts = cam @ pose[:3, :3].T + pose[:3, 3]
    _, depth, inside = project(pts, intr, pose)
    live = boxes_in_view(pts, pts, view, th)
    # every point the projection puts inside (and within range) is kept
    assert live[inside & (depth <= th.depth_max_m)].all()
    # and it is tight: every point behind the camera, beyond the depth range or more than
    # the margin (1 px) past an edge is dropped
    beyond = 0.5 + removal.CULL_MARGIN_PX + 0.01
    far = (z < -1e-3) | (z > th.depth_max_m + 2e-3)
    far |= (z > 0) & ((u < -beyond) | (u > 95 + beyond) | (v < -beyond) | (v > 71 + beyond))
    assert far.sum() > 1000 and not live[far].any()
    # a box spanning the camera keeps whatever it holds
    assert boxes_in_view(pts.min(axis=0)[None], pts.max(axis=0)[None], view, th).all()


def test_a_view_without_pose_still_raises() -> None:
    views = _views()
    omap = _random_map(np.random.default_rng(0), 3)
    th = RemovalThresholds.of(Config())
    with pytest.raises(ValueError, match="no pose"):
        obsolete_mask(omap, [views[0].with_pose(None)], th)
