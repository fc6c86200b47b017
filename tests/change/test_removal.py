"""Obsolete-voxel removal on the ray-cast fixture and on hand-built single views."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from dovsg import fixtures
from dovsg.change.removal import RemovalThresholds, obsolete_in_view, remove_obsolete
from dovsg.config import Config
from dovsg.geometry.camera import backproject, project
from dovsg.geometry.transforms import look_at
from dovsg.geometry.voxels import VoxelSet
from dovsg.mapping.lifting import depth_edges
from dovsg.mapping.objects import MapObject, ObjectMap
from dovsg.types import Intrinsics, RGBDFrame

SIZE = 0.01


def _fixture_map(n_frames: int = 8) -> tuple[ObjectMap, list[RGBDFrame]]:
    """Objects straight from the fixture's instance masks (exact geometry, no perception)."""
    frames, masks = fixtures.synthetic_scan(n_frames=n_frames, width=96, height=72)
    omap = ObjectMap()
    for inst in (3, 4, 5):
        pts, cols = [], []
        for f, m in zip(frames, masks, strict=True):
            p, flat = backproject(f.depth, f.intrinsics, mask=m == inst, pose=f.pose)
            pts.append(p)
            cols.append(f.rgb.reshape(-1, 3)[flat])
        vs = VoxelSet.from_points(np.concatenate(pts), np.concatenate(cols), SIZE)
        omap.add(MapObject(omap.new_id(), fixtures.LABELS[inst], vs))
    return omap, frames


def _render_views(monkeypatch: pytest.MonkeyPatch, solids: tuple, poses: list) -> list[RGBDFrame]:
    monkeypatch.setattr(fixtures, "SOLIDS", solids)
    intr = fixtures.default_intrinsics(96, 72)
    views = []
    for k, pose in enumerate(poses):
        rgb, depth, _ = fixtures.render(pose, intr)
        views.append(RGBDFrame(rgb, depth, intr, pose, f"v{k}", k))
    return views


def _by_label(omap: ObjectMap) -> dict[str, MapObject]:
    return {o.label: o for o in omap}


def test_removed_box_goes_everything_else_stays(monkeypatch: pytest.MonkeyPatch) -> None:
    omap, frames = _fixture_map()
    table, _box, cabinet = fixtures.SOLIDS
    views = _render_views(monkeypatch, (table, cabinet), [frames[0].pose, frames[4].pose])
    out = remove_obsolete(omap, views, Config())
    ids = {o.label: o.id for o in omap}
    assert ids["box"] in out.deleted and ids["box"] not in out.objects
    assert out.voxels_removed[ids["box"]] > 0.5 * len(_by_label(omap)["box"].voxels)
    # the table and cabinet did not change: (almost) nothing of them goes
    for name in ("table", "cabinet"):
        assert ids[name] in out.objects
        assert out.voxels_removed[ids[name]] <= 0.01 * len(_by_label(omap)[name].voxels)
    # every box voxel a view sees through (by 10 cm, above the table's keep band, at a usable
    # pixel) went, and none outside the views
    th = RemovalThresholds.of(Config())
    box_vox = _by_label(omap)["box"].voxels
    centres = box_vox.centres()
    for view in views:
        uv, z, inside = project(centres, view.intrinsics, view.pose)
        u = np.clip(np.rint(uv[:, 0]).astype(int), 0, 95)
        v = np.clip(np.rint(uv[:, 1]).astype(int), 0, 71)
        edge = depth_edges(view.depth, th.edge_jump_m, th.edge_margin_px)[v, u]
        far = inside & ~edge & (view.depth[v, u] - z > 0.1) & (centres[:, 2] > 0.8)
        hit = obsolete_in_view(centres, box_vox.colours, view, th)
        assert far.sum() > 20
        assert hit[far].all()
        assert not hit[~inside].any()


def test_moved_box_leaves_old_place_and_occluded_voxels_stay(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    omap, frames = _fixture_map()
    table, box, cabinet = fixtures.SOLIDS
    moved = fixtures.Box("box", 4, (1.5, 1.1, 0.75), (1.8, 1.4, 0.95), box.colour)
    # a new tall crate in front of the cabinet: the cabinet is hidden, not gone
    crate = fixtures.Box("crate", 6, (0.7, 0.3, 0.0), (0.9, 1.0, 1.2), (20, 200, 20))
    cam = look_at(np.array([2.2, 0.6, 1.2]), np.array([0.35, 0.6, 0.45]))
    views = _render_views(monkeypatch, (table, moved, cabinet, crate), [frames[0].pose, cam])
    out = remove_obsolete(omap, views, Config())
    ids = {o.label: o.id for o in omap}
    cab = _by_label(omap)["cabinet"]
    inside = project(cab.voxels.centres(), views[1].intrinsics, cam)[2]
    assert inside.mean() > 0.5  # the cabinet is in the crate view's frustum, behind the crate
    assert ids["cabinet"] in out.objects
    assert out.voxels_removed[ids["cabinet"]] <= 0.01 * len(cab.voxels)
    assert ids["box"] not in out.objects or out.voxels_removed[ids["box"]] > 0


def _plane_view(depth: float, colour: tuple[int, int, int]) -> RGBDFrame:
    intr = Intrinsics(50.0, 50.0, 15.5, 11.5, 32, 24)
    rgb = np.zeros((24, 32, 3), np.uint8)
    rgb[:] = colour
    return RGBDFrame(rgb, np.full((24, 32), depth, np.float32), intr, np.eye(4), "plane", 0)


def _column(zs: list[float], colour: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    centres = np.array([[0.0, 0.0, z] for z in zs])  # on the optical axis: one pixel
    return centres, np.tile(np.array(colour, np.float32), (len(zs), 1))


def test_each_voxel_uses_its_own_depth_not_the_front_most() -> None:
    th = RemovalThresholds.of(Config())
    # a voxel at 1.0 m was removed, the one at 1.5 m is what the view now sees: only the
    # front one goes (comparing the pixel's front-most voxel would delete both)
    centres, colours = _column([1.0, 1.5], (0.5, 0.5, 0.5))
    gone = obsolete_in_view(centres, colours, _plane_view(1.5, (128, 128, 128)), th)
    assert gone.tolist() == [True, False]
    # a nearer surface hides both: nothing is evidence of absence
    gone = obsolete_in_view(centres, colours, _plane_view(0.8, (128, 128, 128)), th)
    assert gone.tolist() == [False, False]


def test_colour_rule_and_thresholds() -> None:
    # the method's rule alone (the keep band below would keep voxels 1.5 cm off a surface)
    th = replace(RemovalThresholds.of(Config()), keep_radius_vox=-1, disparity_noise_px=0.0)
    centres, colours = _column([1.0], (0.5, 0.5, 0.5))
    same, other = (128, 128, 128), (250, 20, 20)
    # dz 1.5 cm: deleted only when the colour changed too
    assert not obsolete_in_view(centres, colours, _plane_view(1.015, same), th)[0]
    assert obsolete_in_view(centres, colours, _plane_view(1.015, other), th)[0]
    # dz 2.5 cm: deleted whatever the colour; dz 0.5 cm: kept whatever the colour
    assert obsolete_in_view(centres, colours, _plane_view(1.025, same), th)[0]
    assert not obsolete_in_view(centres, colours, _plane_view(1.005, other), th)[0]


def test_masked_and_invalid_pixels_never_delete() -> None:
    th = RemovalThresholds.of(Config())
    centres, colours = _column([1.0], (0.5, 0.5, 0.5))
    view = _plane_view(1.5, (128, 128, 128))
    mask = np.zeros((24, 32), bool)
    mask[10:14, 14:18] = True
    for name in ("robot_mask", "held_mask"):
        masked = replace(view, **{name: mask})
        assert not obsolete_in_view(centres, colours, masked, th)[0]
    invalid = _plane_view(0.0, (128, 128, 128))
    assert not obsolete_in_view(centres, colours, invalid, th)[0]
    beyond = _plane_view(5.0, (128, 128, 128))  # past scan.depth_max_m: not valid depth
    assert not obsolete_in_view(centres, colours, beyond, th)[0]
    behind = np.array([[0.0, 0.0, -1.0]])  # z < 0: never projected
    assert not obsolete_in_view(behind, colours, view, th)[0]


def test_object_deleted_only_past_the_fraction() -> None:
    cfg = Config()
    cfg.change.removal_keep_radius_vox = -1  # the method's rule alone, voxel by voxel
    cfg.change.removal_disparity_noise_px = 0.0
    zs = [1.005 + 0.01 * k for k in range(4)]  # voxel centres 1.005 .. 1.035 m
    keys = VoxelSet.from_points(np.array([[0.0, 0.0, z] for z in zs]), size=SIZE).keys
    near = ObjectMap()
    # a wall at 1.04 m sees through the first two voxels (dz 3.5, 2.5 cm): 50 %, kept
    near.add(MapObject("o0", "mug", VoxelSet.from_keys(keys, size=SIZE)))
    out = remove_obsolete(near, [_plane_view(1.04, (0, 0, 0))], cfg)
    assert out.voxels_removed["o0"] == 2 and "o0" in out.objects and not out.deleted
    assert len(out.objects["o0"].voxels) == 2
    assert len(near["o0"].voxels) == 4  # input untouched
    out = remove_obsolete(near, [_plane_view(1.05, (0, 0, 0))], cfg)
    assert "o0" in out.deleted and "o0" not in out.objects


def test_keep_band_spares_voxels_at_the_observed_surface() -> None:
    th = RemovalThresholds.of(Config())
    centres, colours = _column([1.0], (0.5, 0.5, 0.5))
    # 1.5 cm behind with another colour: the method's rule says gone, but the observed surface
    # passes within a voxel (quantisation, grazing rays), so it stays
    assert not obsolete_in_view(centres, colours, _plane_view(1.015, (250, 20, 20)), th)[0]
    # 6 cm behind is beyond the band at 1 m (1.5 footprints = 3 cm): gone
    assert obsolete_in_view(centres, colours, _plane_view(1.06, (128, 128, 128)), th)[0]


def test_far_voxels_need_a_gap_beyond_the_depth_noise() -> None:
    """Stereo depth noise grows with z^2: at 3 m (f = 50 px here) a 10 cm gap is noise."""
    th = replace(RemovalThresholds.of(Config()), keep_radius_vox=-1)
    assert th.disparity_noise_px > 0
    noise_3m = float(th.depth_noise_m(np.array([3.0]), 50.0)[0])
    assert noise_3m == pytest.approx(th.disparity_noise_px * 9 / (50 * th.stereo_baseline_m))
    centres, colours = _column([3.0], (0.5, 0.5, 0.5))
    grey = (128, 128, 128)
    assert not obsolete_in_view(centres, colours, _plane_view(3.0 + 0.9 * noise_3m, grey), th)[0]
    assert obsolete_in_view(centres, colours, _plane_view(3.0 + 1.1 * noise_3m, grey), th)[0]
    off = replace(th, disparity_noise_px=0.0)  # the method's fixed 2 cm
    assert obsolete_in_view(centres, colours, _plane_view(3.0 + 0.9 * noise_3m, grey), off)[0]


def test_another_surface_seen_in_a_thin_objects_place() -> None:
    from dovsg.change.removal import other_surface_before

    th = replace(RemovalThresholds.of(Config()), disparity_noise_px=0.0)
    centres, colours = _column([1.0], (0.1, 0.8, 0.1))  # a green sheet 1.5 cm above a table
    table, green = (140, 90, 50), (26, 204, 26)
    assert other_surface_before(centres, colours, [_plane_view(1.015, table)], th)[0]
    # the sheet itself seen there before, or a nearer surface hiding the place: no evidence
    assert not other_surface_before(centres, colours, [_plane_view(1.015, green)], th)[0]
    assert not other_surface_before(centres, colours, [_plane_view(0.8, table)], th)[0]
    # most views that measured the place saw its own colour (texture, shading): not another
    views = [_plane_view(1.01, green), _plane_view(1.0, green), _plane_view(1.015, table)]
    assert not other_surface_before(centres, colours, views, th)[0]
    assert other_surface_before(centres, colours, [*views[1:], views[2]], th)[0]
