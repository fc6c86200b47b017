"""The catalogue of small household objects with human class names.

pybullet_data meshes where they exist (mug, toy duck, teddy bear), primitives otherwise; a few
open containers (bowl, box, tray) that other objects can go inside.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dovsg.sim.spec import Box, ObjectSpec


@dataclass(frozen=True)
class Kind:
    label: str
    shape: str
    size: tuple[float, ...]  # as ObjectSpec.size
    colors: tuple[tuple[float, float, float], ...]
    mass: float
    height: float  # standing height, for clearance checks
    footprint: float  # radius of the footprint circle, for spacing
    mesh: str | None = None
    mesh_scale: float = 1.0
    textured: bool = False
    container: bool = False
    rooms: tuple[str, ...] = ("kitchen", "living_room", "office", "bedroom")


K, L, OF, B = "kitchen", "living_room", "office", "bedroom"
CATALOGUE: tuple[Kind, ...] = (
    Kind(
        "mug",
        "mesh",
        (),
        ((0.8, 0.2, 0.2),),
        0.3,
        0.11,
        0.06,
        mesh="objects/mug.urdf",
        rooms=(K, OF, L),
    ),
    Kind(
        "toy duck",
        "mesh",
        (),
        ((1.0, 0.85, 0.1),),
        0.1,
        0.07,
        0.06,
        mesh="duck_vhacd.urdf",
        rooms=(L, B, K),
    ),
    Kind(
        "teddy bear",
        "mesh",
        (),
        ((0.6, 0.4, 0.2),),
        0.2,
        0.15,
        0.12,
        mesh="teddy_vhacd.urdf",
        mesh_scale=2.0,
        rooms=(B, L),
    ),
    Kind("cup", "cylinder", (0.035, 0.09), ((0.2, 0.5, 0.9), (0.9, 0.9, 0.9)), 0.15, 0.09, 0.05),
    Kind(
        "bottle",
        "cylinder",
        (0.032, 0.22),
        ((0.1, 0.6, 0.3), (0.2, 0.3, 0.8)),
        0.4,
        0.22,
        0.05,
        textured=True,
        rooms=(K, L, OF),
    ),
    Kind(
        "can",
        "cylinder",
        (0.033, 0.12),
        ((0.8, 0.1, 0.1), (0.9, 0.8, 0.1)),
        0.3,
        0.12,
        0.045,
        textured=True,
        rooms=(K, L, OF),
    ),
    Kind(
        "apple",
        "sphere",
        (0.04,),
        ((0.8, 0.1, 0.1), (0.5, 0.8, 0.2)),
        0.2,
        0.08,
        0.05,
        rooms=(K, L, OF),
    ),
    Kind("orange", "sphere", (0.042,), ((1.0, 0.55, 0.1),), 0.2, 0.084, 0.05, rooms=(K, L)),
    Kind("banana", "capsule", (0.02, 0.16), ((0.95, 0.85, 0.2),), 0.15, 0.04, 0.11, rooms=(K, L)),
    Kind(
        "pepper",
        "capsule",
        (0.03, 0.05),
        ((0.9, 0.15, 0.1), (0.2, 0.7, 0.2)),
        0.15,
        0.06,
        0.06,
        rooms=(K,),
    ),
    Kind(
        "book",
        "box",
        (0.1, 0.14, 0.018),
        ((0.6, 0.1, 0.1), (0.1, 0.2, 0.5), (0.2, 0.5, 0.2)),
        0.5,
        0.036,
        0.17,
        textured=True,
        rooms=(L, OF, B),
    ),
    Kind("keys", "box", (0.035, 0.02, 0.006), ((0.7, 0.7, 0.65),), 0.05, 0.012, 0.04),
    Kind(
        "remote",
        "box",
        (0.025, 0.09, 0.012),
        ((0.1, 0.1, 0.12),),
        0.1,
        0.024,
        0.09,
        rooms=(L, B, OF),
    ),
    Kind(
        "phone",
        "box",
        (0.037, 0.075, 0.005),
        ((0.05, 0.05, 0.08),),
        0.15,
        0.01,
        0.08,
        rooms=(L, B, OF),
    ),
    Kind("plate", "cylinder", (0.11, 0.02), ((0.95, 0.95, 0.95),), 0.3, 0.02, 0.11, rooms=(K, L)),
    Kind("sponge", "box", (0.045, 0.03, 0.02), ((0.95, 0.9, 0.2),), 0.02, 0.04, 0.05, rooms=(K,)),
    Kind(
        "tissue box",
        "box",
        (0.11, 0.06, 0.05),
        ((0.3, 0.6, 0.8), (0.9, 0.5, 0.6)),
        0.1,
        0.1,
        0.12,
        textured=True,
        rooms=(L, B, OF),
    ),
    Kind(
        "stapler",
        "box",
        (0.07, 0.02, 0.025),
        ((0.2, 0.2, 0.25), (0.7, 0.1, 0.1)),
        0.2,
        0.05,
        0.07,
        rooms=(OF,),
    ),
    Kind(
        "pen",
        "capsule",
        (0.006, 0.13),
        ((0.1, 0.1, 0.6), (0.1, 0.1, 0.1)),
        0.02,
        0.012,
        0.08,
        rooms=(OF, B),
    ),
    Kind(
        "glasses case",
        "capsule",
        (0.025, 0.1),
        ((0.2, 0.1, 0.05),),
        0.05,
        0.05,
        0.08,
        rooms=(B, OF, L),
    ),
    Kind("candle", "cylinder", (0.035, 0.08), ((0.95, 0.9, 0.8),), 0.15, 0.08, 0.045, rooms=(L, B)),
    Kind("lemon", "sphere", (0.032,), ((0.95, 0.9, 0.2),), 0.1, 0.064, 0.04, rooms=(K,)),
    Kind("tomato", "sphere", (0.035,), ((0.85, 0.1, 0.05),), 0.1, 0.07, 0.045, rooms=(K,)),
    Kind(
        "jar",
        "cylinder",
        (0.04, 0.12),
        ((0.6, 0.3, 0.1), (0.9, 0.6, 0.2)),
        0.3,
        0.12,
        0.05,
        textured=True,
        rooms=(K,),
    ),
    Kind(
        "cereal box",
        "box",
        (0.09, 0.03, 0.14),
        ((0.9, 0.7, 0.1), (0.2, 0.5, 0.9)),
        0.3,
        0.28,
        0.1,
        textured=True,
        rooms=(K,),
    ),
    Kind(
        "milk carton",
        "box",
        (0.035, 0.035, 0.1),
        ((0.95, 0.95, 0.95),),
        0.4,
        0.2,
        0.05,
        textured=True,
        rooms=(K,),
    ),
    Kind("spoon", "capsule", (0.008, 0.15), ((0.8, 0.8, 0.85),), 0.03, 0.016, 0.09, rooms=(K,)),
    Kind(
        "kettle",
        "cylinder",
        (0.07, 0.16),
        ((0.3, 0.3, 0.35), (0.8, 0.2, 0.2)),
        0.6,
        0.16,
        0.08,
        rooms=(K,),
    ),
    Kind(
        "salt shaker", "cylinder", (0.02, 0.08), ((0.95, 0.95, 0.95),), 0.05, 0.08, 0.03, rooms=(K,)
    ),
    Kind(
        "vase",
        "cylinder",
        (0.05, 0.2),
        ((0.3, 0.5, 0.7), (0.7, 0.3, 0.5)),
        0.5,
        0.2,
        0.06,
        textured=True,
        rooms=(L, B),
    ),
    Kind(
        "alarm clock",
        "box",
        (0.06, 0.03, 0.045),
        ((0.9, 0.2, 0.2), (0.2, 0.2, 0.2)),
        0.2,
        0.09,
        0.07,
        rooms=(B, OF),
    ),
    Kind(
        "notebook",
        "box",
        (0.075, 0.105, 0.008),
        ((0.1, 0.4, 0.7), (0.8, 0.3, 0.1)),
        0.2,
        0.016,
        0.13,
        textured=True,
        rooms=(OF, B, L),
    ),
    Kind("tape", "cylinder", (0.045, 0.05), ((0.85, 0.8, 0.7),), 0.1, 0.05, 0.05, rooms=(OF,)),
    Kind(
        "lotion",
        "cylinder",
        (0.025, 0.15),
        ((0.9, 0.85, 0.95), (0.5, 0.8, 0.9)),
        0.2,
        0.15,
        0.035,
        textured=True,
        rooms=(B,),
    ),
    Kind(
        "headphones", "capsule", (0.03, 0.1), ((0.1, 0.1, 0.1),), 0.2, 0.06, 0.08, rooms=(OF, L, B)
    ),
    Kind(
        "game controller",
        "box",
        (0.07, 0.045, 0.02),
        ((0.15, 0.15, 0.2),),
        0.2,
        0.04,
        0.08,
        rooms=(L,),
    ),
    Kind(
        "picture frame",
        "box",
        (0.08, 0.012, 0.1),
        ((0.5, 0.3, 0.2),),
        0.3,
        0.2,
        0.08,
        textured=True,
        rooms=(L, B, OF),
    ),
    Kind(
        "bowl",
        "bowl",
        (0.08, 0.06),
        ((0.9, 0.9, 0.85), (0.3, 0.5, 0.7)),
        0.3,
        0.06,
        0.09,
        container=True,
        rooms=(K, L),
    ),
    Kind(
        "box",
        "open_box",
        (0.1, 0.08, 0.05),
        ((0.65, 0.5, 0.3),),
        0.3,
        0.1,
        0.13,
        textured=True,
        container=True,
    ),
)
_BY_LABEL = {k.label: k for k in CATALOGUE}


def kind_of(label: str) -> Kind:
    return _BY_LABEL[label]


def kinds_for(room: str) -> list[Kind]:
    return [k for k in CATALOGUE if room in k.rooms]


def container_boxes(obj: ObjectSpec) -> list[Box]:
    """The boxes of an open container, in its frame (bottom at z = 0)."""
    t = 0.006
    if obj.shape == "open_box":
        hx, hy, hz = obj.size
        return [
            Box([0, 0, t / 2], [hx, hy, t / 2], obj.rgba),
            Box([-hx + t / 2, 0, hz], [t / 2, hy, hz], obj.rgba),
            Box([hx - t / 2, 0, hz], [t / 2, hy, hz], obj.rgba),
            Box([0, -hy + t / 2, hz], [hx - t, t / 2, hz], obj.rgba),
            Box([0, hy - t / 2, hz], [hx - t, t / 2, hz], obj.rgba),
        ]
    if obj.shape == "bowl":
        r, h = obj.size
        boxes = [Box([0, 0, t / 2], [r * 0.6, r * 0.6, t / 2], obj.rgba)]
        for a in np.linspace(0, 2 * np.pi, 10, endpoint=False):
            # slanted-looking wall from staves: each a thin box tangent to the rim
            boxes.append(
                Box(
                    [r * 0.85 * np.cos(a), r * 0.85 * np.sin(a), h / 2],
                    [t, r * 0.3, h / 2],
                    obj.rgba,
                )
            )
        return boxes
    raise ValueError(f"{obj.shape} is not an open container")


def stave_yaws(obj: ObjectSpec) -> list[float]:
    """Yaw of each box of :func:`container_boxes` (bowl staves face the centre)."""
    if obj.shape == "bowl":
        return [0.0, *np.linspace(0, 2 * np.pi, 10, endpoint=False).tolist()]
    return [0.0] * 5


def container_interior(shape: str, size: tuple[float, ...] | list[float]) -> Box:
    t = 0.006
    if shape == "open_box":
        hx, hy, hz = size
        return Box([0, 0, hz + t / 2], [hx - t, hy - t, hz - t / 2])
    r, h = size
    return Box([0, 0, h / 2 + t / 2], [r * 0.6, r * 0.6, h / 2 + 0.01])


def local_half_extents(obj: ObjectSpec) -> np.ndarray:
    """Half extents of the object's box in its frame (origin at the centre of that box)."""
    if obj.shape == "box":
        return np.asarray(obj.size, dtype=float)
    if obj.shape == "sphere":
        return np.full(3, obj.size[0])
    if obj.shape == "cylinder":
        r, h = obj.size
        return np.array([r, r, h / 2])
    if obj.shape == "capsule":
        r, length = obj.size  # lying along x
        return np.array([length / 2 + r, r, r])
    raise ValueError(obj.shape)
