"""A small room for robot tests: a table with a mug and a tray on a second table."""

from __future__ import annotations

import numpy as np

from dovsg.sim import furniture as fu
from dovsg.sim.objects import container_interior
from dovsg.sim.spec import ObjectSpec, RoomSpec, TextureSpec, WorldSpec

TABLE_HEIGHT = 0.72
MUG_SCALE = 0.8  # the pybullet_data mug (8.8 cm) is wider than the xArm gripper opens (8.3 cm)


def pick_place_world() -> WorldSpec:
    rng = np.random.default_rng(3)
    textures = [
        TextureSpec("floor", "wood", 1, [[150, 110, 70], [210, 180, 140]], 128),
        TextureSpec("wall", "plaster", 2, [[225, 222, 210], [180, 175, 165]], 128),
        TextureSpec("wood_a", "wood", 3, [[120, 80, 45], [200, 160, 110]], 64),
    ]
    table = fu.table("table", rng, 0.9, 0.6, TABLE_HEIGHT, "wood_a")
    table.position = [1.2, 0.0]
    side = fu.table("side_table", rng, 0.6, 0.6, TABLE_HEIGHT, "wood_a", label="side table")
    side.position = [-0.2, 1.3]
    top = TABLE_HEIGHT
    mug = ObjectSpec(
        "mug",
        "mug",
        "mesh",
        [],
        [0.8, 0.2, 0.2, 1.0],
        0.3,
        [0.88, 0.0, top + 0.01],
        mesh="objects/mug.urdf",
        mesh_scale=MUG_SCALE,
        drop_z=top,
    )
    tray = ObjectSpec(
        "tray",
        "tray",
        "open_box",
        [0.13, 0.11, 0.02],
        [0.3, 0.5, 0.7, 1.0],
        0.4,
        [-0.2, 1.12, top + 0.01],
        drop_z=top,
        interior=container_interior("open_box", [0.13, 0.11, 0.02]),
    )
    return WorldSpec(RoomSpec("kitchen", 0, 4.0, 4.0), textures, [table, side], [mug, tray])
