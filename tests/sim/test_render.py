from __future__ import annotations

import numpy as np

from dovsg.config import SimConfig
from dovsg.geometry.camera import backproject
from dovsg.geometry.transforms import look_at
from dovsg.sim.noise import depth_edges, noisy_depth
from dovsg.sim.render import linearise_depth, render, view_matrix
from dovsg.sim.rooms import generate_room
from dovsg.sim.world import SimWorld
from dovsg.types import Intrinsics


def test_view_matrix_is_world_to_opengl_camera():
    pose = look_at(np.array([1.0, 2.0, 1.5]), np.array([0.0, 0.0, 0.5]))
    view = np.asarray(view_matrix(pose)).reshape(4, 4).T  # column-major
    target_cam = view @ np.array([0.0, 0.0, 0.5, 1.0])
    assert target_cam[2] < 0  # OpenGL looks down -z
    assert abs(target_cam[0]) < 1e-9 and abs(target_cam[1]) < 1e-9


def test_linearise_depth_inverts_the_projection():
    near, far = 0.05, 12.0
    z = np.array([0.3, 1.0, 4.0])
    zbuf = (far + near) / (far - near) - 2 * far * near / ((far - near) * z)
    zbuf = (zbuf + 1) / 2
    np.testing.assert_allclose(linearise_depth(zbuf, near, far), z, rtol=1e-5)
    assert linearise_depth(np.array([1.0]), near, far)[0] == 0.0


def test_backprojected_floor_and_walls_land_on_their_planes():
    spec = generate_room("kitchen", 3, SimConfig())
    spec.furniture, spec.objects = [], []
    intr = Intrinsics(386.0, 386.0, 319.5, 239.5, 640, 480).scaled(160, 120)
    w, d = spec.room.width, spec.room.depth
    with SimWorld(spec) as world:
        walls = {i.key: i.instance_id for i in world.instances}
        for pose in (
            look_at(np.array([0.3, -0.2, 1.4]), np.array([w / 2, d / 2, 0.0])),
            look_at(np.array([-0.5, 0.4, 1.6]), np.array([-w / 2, -d / 2, 0.4])),
        ):
            view = render(world, pose, intr, 0.05, 12.0)
            floor, _ = backproject(view.depth, intr, view.instances == walls["floor"], pose)
            assert len(floor) > 500
            assert np.abs(floor[:, 2]).max() < 1e-3
            east, _ = backproject(view.depth, intr, view.instances == walls["wall_1"], pose)
            west, _ = backproject(view.depth, intr, view.instances == walls["wall_3"], pose)
            for pts, x in ((east, w / 2), (west, -w / 2)):
                if len(pts):
                    assert np.abs(pts[:, 0] - x).max() < 2e-3


def test_depth_noise_grows_with_range_and_drops_edges():
    cfg = SimConfig()
    depth = np.full((200, 200), 1.0, dtype=np.float32)
    depth[:, 100:] = 3.0
    out = noisy_depth(depth, 386.0, cfg, np.random.default_rng(0))
    near, far = out[:, 10:90], out[:, 110:190]
    near, far = near[near > 0], far[far > 0]
    assert 0 < near.std() < far.std() < 0.1
    assert abs(np.median(far) - 3.0) < 0.02
    edge = depth_edges(depth, cfg.depth_edge_jump_m)
    assert edge[:, 99:101].all() and not edge[:, 10:90].any()
    assert (out[edge] == 0).mean() > 0.4 > (out[~edge] == 0).mean()
    # quantised disparity: few distinct depth values at a constant true depth
    assert len(np.unique(far)) < 40
