"""A tv stand with a pulled drawer, shared by the relation and local-update tests."""

from __future__ import annotations

from dovsg.graph.layouts import box_voxels
from dovsg.mapping.objects import MapObject


def tv_stand_with_drawer(pull: float, pad_y: tuple[float, float]) -> list[MapObject]:
    """A tv stand (its face at y = 1.35) whose drawer the views see only where it stands out
    of the stand: its front (pulled ``pull`` m towards -y) and the bottom board out to the
    face; a game controller lies on the board at ``pad_y``."""
    v = 0.01
    stand = box_voxels((0.75, 1.35, 0.0), (2.25, 1.9, 0.6), v, surface=True)
    y0 = 1.35 - pull
    front = box_voxels((1.45, y0, 0.07), (2.2, y0 + 0.02, 0.5), v)
    board = box_voxels((1.45, y0 + 0.02, 0.07), (2.2, 1.35, 0.09), v)
    handle = box_voxels((1.7, y0 - 0.03, 0.25), (1.95, y0, 0.29), v)
    pad = box_voxels((1.84, pad_y[0], 0.09), (1.98, pad_y[1], 0.15), v, surface=True)
    return [
        MapObject("stand", "tv stand", stand),
        MapObject("d", "drawer", front.union(board), is_part=True),
        MapObject("h", "handle", handle, is_part=True),
        MapObject("pad", "game controller", pad),
    ]
