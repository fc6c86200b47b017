"""The world description: plain dataclasses that round-trip through ``world.json``.

A :class:`WorldSpec` holds everything needed to rebuild a simulated room exactly: the room
shell, each piece of furniture as a tree of box-made parts with joint values, and each small
object with its pose. Generation writes one; physics settles it; the settled poses are read
back into it; scene changes edit it. Nothing here imports PyBullet.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from dovsg.errors import DovsgError

WORLD_SCHEMA = "dovsg.sim_world"
WORLD_VERSION = 1


class SimError(DovsgError):
    """A world, run folder or request the simulator cannot use."""


@dataclass
class Box:
    """An axis-aligned box in a part's frame: centre and half extents (metres)."""

    center: list[float]
    half: list[float]
    rgba: list[float] = field(default_factory=lambda: [1.0, 1.0, 1.0, 1.0])

    @property
    def volume(self) -> float:
        return 8.0 * self.half[0] * self.half[1] * self.half[2]


@dataclass
class Surface:
    """A horizontal rectangle objects can stand on, in a part's frame.

    ``clearance`` is the free height above it; ``hidden`` marks surfaces inside a closed
    drawer or cabinet (objects there are not visible in the initial scan).
    """

    part: str
    x: list[float]
    y: list[float]
    z: float
    clearance: float
    hidden: bool = False


@dataclass
class Part:
    """One link of a furniture body.

    ``label`` is the class name when the part is an instance of its own (drawer, door,
    handle); structural parts (legs, panels) have none and count as the body itself.
    ``origin`` is the joint frame in the parent part's frame (translation + yaw).
    """

    name: str
    boxes: list[Box]
    parent: str | None = None
    joint: str = "fixed"  # fixed | prismatic | revolute
    origin: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    origin_yaw: float = 0.0
    axis: list[float] = field(default_factory=lambda: [1.0, 0.0, 0.0])
    limits: list[float] = field(default_factory=lambda: [0.0, 0.0])
    label: str | None = None
    texture: str | None = None
    interior: Box | None = None


@dataclass
class FurnitureSpec:
    key: str
    kind: str
    label: str
    position: list[float]  # x, y on the floor (z = 0)
    yaw: float
    parts: list[Part]
    joints: dict[str, float] = field(default_factory=dict)
    surfaces: list[Surface] = field(default_factory=list)
    interior: Box | None = None  # container interior in the body frame (cabinet, fridge)

    def part(self, name: str) -> Part:
        for p in self.parts:
            if p.name == name:
                return p
        raise SimError(f"furniture {self.key} has no part {name!r}")


@dataclass
class ObjectSpec:
    """A small movable object: a primitive, an open container made of boxes, or a mesh."""

    key: str
    label: str
    shape: str  # box | cylinder | sphere | capsule | open_box | bowl | mesh
    size: list[float]  # box: half extents; cylinder/capsule: [radius, height]; sphere: [r]
    rgba: list[float]
    mass: float
    position: list[float]
    orientation: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0, 1.0])
    mesh: str | None = None  # URDF path inside pybullet_data
    mesh_scale: float = 1.0
    texture: str | None = None
    interior: Box | None = None  # for containers, in the object frame
    drop_z: float | None = None  # generation only: put the lowest point here, then settle
    on: str | None = None  # generation only: "<furniture or object key>/<surface part>"


@dataclass
class TextureSpec:
    name: str
    kind: str  # wood | tiles | plaster | fabric | speckle | label
    seed: int
    colors: list[list[int]]
    size: int = 256


@dataclass
class RoomSpec:
    kind: str
    seed: int
    width: float  # along x
    depth: float  # along y
    wall_height: float = 2.6
    wall_thickness: float = 0.1
    floor_texture: str = "floor"
    wall_texture: str = "wall"  # wall i uses "wall_i" where the world defines it


@dataclass
class WorldSpec:
    room: RoomSpec
    textures: list[TextureSpec]
    furniture: list[FurnitureSpec]
    objects: list[ObjectSpec]
    meta: dict[str, Any] = field(default_factory=dict)

    def furniture_by_key(self, key: str) -> FurnitureSpec:
        for f in self.furniture:
            if f.key == key:
                return f
        raise SimError(f"no furniture {key!r} in this world")

    def object_by_key(self, key: str) -> ObjectSpec:
        for o in self.objects:
            if o.key == key:
                return o
        raise SimError(f"no object {key!r} in this world")

    def to_dict(self) -> dict[str, Any]:
        return {"schema": WORLD_SCHEMA, "version": WORLD_VERSION, **asdict(self)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> WorldSpec:
        if data.get("schema") != WORLD_SCHEMA:
            raise SimError(f"not a simulator world (schema must be {WORLD_SCHEMA!r})")
        if int(data.get("version", 0)) > WORLD_VERSION:
            raise SimError(f"world version {data.get('version')} is newer than this dovsg reads")
        try:
            return cls(
                room=RoomSpec(**data["room"]),
                textures=[TextureSpec(**t) for t in data["textures"]],
                furniture=[_furniture_from(f) for f in data["furniture"]],
                objects=[_object_from(o) for o in data["objects"]],
                meta=dict(data.get("meta") or {}),
            )
        except (KeyError, TypeError) as exc:
            raise SimError(f"invalid world description ({exc})") from None


def _box_or_none(d: dict[str, Any] | None) -> Box | None:
    return None if d is None else Box(**d)


def _furniture_from(d: dict[str, Any]) -> FurnitureSpec:
    parts = [
        Part(
            **{
                **p,
                "boxes": [Box(**b) for b in p["boxes"]],
                "interior": _box_or_none(p.get("interior")),
            }
        )
        for p in d["parts"]
    ]
    return FurnitureSpec(
        **{
            **d,
            "parts": parts,
            "surfaces": [Surface(**s) for s in d.get("surfaces", [])],
            "interior": _box_or_none(d.get("interior")),
        }
    )


def _object_from(d: dict[str, Any]) -> ObjectSpec:
    return ObjectSpec(**{**d, "interior": _box_or_none(d.get("interior"))})
