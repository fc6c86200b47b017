"""The view-frustum test that lets visibility checks skip renders of objects out of view."""

from __future__ import annotations

import numpy as np

from dovsg.sim.change_context import may_show
from dovsg.types import Intrinsics

INTR = Intrinsics(100.0, 100.0, 80.0, 60.0, 160, 120)  # fx fy cx cy, 160 x 120: +-38.7 deg


def _box(centre: tuple[float, float, float], half: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    c = np.asarray(centre, dtype=np.float64)
    return c - half, c + half


def _camera_at_origin_looking_along_x() -> np.ndarray:
    # OpenCV axes: camera z (forward) = world x, camera x (right) = world -y, camera y (down) = -z
    m = np.eye(4)
    m[:3, :3] = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    return m


def test_boxes_in_view_or_straddling_an_edge_may_show() -> None:
    cam = _camera_at_origin_looking_along_x()
    assert may_show(_box((2.0, 0.0, 0.0)), cam, INTR, 0.1, 8.0)
    # the left image edge is at y = 2 * 80 / 100 = 1.6 m at 2 m depth: a box across it
    assert may_show(_box((2.0, 1.62, 0.0)), cam, INTR, 0.1, 8.0)
    # large box around the camera itself
    assert may_show(_box((0.0, 0.0, 0.0), half=1.0), cam, INTR, 0.1, 8.0)


def test_boxes_wholly_outside_one_plane_are_culled() -> None:
    cam = _camera_at_origin_looking_along_x()
    assert not may_show(_box((-2.0, 0.0, 0.0)), cam, INTR, 0.1, 8.0)  # behind
    assert not may_show(_box((2.0, 2.5, 0.0)), cam, INTR, 0.1, 8.0)  # left of the image
    assert not may_show(_box((2.0, -2.5, 0.0)), cam, INTR, 0.1, 8.0)  # right
    assert not may_show(_box((2.0, 0.0, 2.0)), cam, INTR, 0.1, 8.0)  # above
    assert not may_show(_box((2.0, 0.0, -2.0)), cam, INTR, 0.1, 8.0)  # below
    assert not may_show(_box((9.0, 0.0, 0.0)), cam, INTR, 0.1, 8.0)  # beyond the far plane
    assert not may_show(_box((0.02, 0.0, 0.0), half=0.01), cam, INTR, 0.1, 8.0)  # before near


def test_a_box_beside_the_frustum_but_not_outside_one_plane_is_kept() -> None:
    # conservative: a box that no single plane excludes may show (it is rendered, not guessed)
    cam = _camera_at_origin_looking_along_x()
    assert may_show(_box((1.0, 1.2, 0.9), half=0.3), cam, INTR, 0.1, 8.0)


def test_a_culled_instance_renders_no_pixel_in_a_real_room(kitchen_run, sim_cfg) -> None:
    """Over random camera poses in the kitchen, every instance the test culls is absent from
    the render, and the test does cull (the point of it)."""
    from dovsg.sim.change_context import body_aabb
    from dovsg.sim.render import render
    from dovsg.sim.scan import load_world
    from dovsg.sim.world import SimWorld

    s = sim_cfg.sim
    rng = np.random.default_rng(3)
    culled = shown_culled = 0
    with SimWorld(load_world(kitchen_run / "gt" / "world.json")) as world:
        insts = [i for i in world.instances if i.category in ("object", "part")]
        boxes = {i.instance_id: body_aabb(world, i.uid) for i in insts}
        for _ in range(6):
            yaw = rng.uniform(-np.pi, np.pi)
            cam = _camera_at_origin_looking_along_x()
            rot = np.array(
                [[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]]
            )
            cam[:3, :3] = rot @ cam[:3, :3]
            cam[:3, 3] = [rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), 1.2]
            view = render(world, cam, INTR, s.near_m, s.far_m)
            for inst in insts:
                if not may_show(boxes[inst.instance_id], cam, INTR, s.near_m, s.far_m):
                    culled += 1
                    shown_culled += int((view.instances == inst.instance_id).sum())
    assert culled > 0
    assert shown_culled == 0
