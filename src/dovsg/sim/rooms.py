"""Procedural rooms: kitchen, living room, office, bedroom, each a pure function of a seed.

Furniture goes against the walls (tried at random positions until it overlaps nothing), a
table group in the middle; small objects go on the support surfaces, a share of them inside
drawers and cabinets (hidden in the initial scan), some inside bowls and boxes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dovsg.config import SimConfig
from dovsg.sim import furniture as fu
from dovsg.sim.kinematics import part_matrix, yaw_quat
from dovsg.sim.objects import Kind, container_interior, kinds_for
from dovsg.sim.spec import (
    FurnitureSpec,
    ObjectSpec,
    RoomSpec,
    SimError,
    Surface,
    TextureSpec,
    WorldSpec,
)

ROOM_TYPES = ("kitchen", "living_room", "office", "bedroom")
Rng = np.random.Generator


@dataclass
class _Item:
    make: Callable[[Rng], FurnitureSpec]
    place: str = "wall"  # wall | centre | bed


def _textures(rng: Rng) -> list[TextureSpec]:
    def col(base: tuple[int, int, int], spread: int = 30) -> list[int]:
        return np.clip(np.asarray(base) + rng.integers(-spread, spread, 3), 0, 255).tolist()

    def seed() -> int:
        return int(rng.integers(0, 2**31))

    floor_kind = "wood" if rng.random() < 0.5 else "tiles"
    return [
        TextureSpec("floor", floor_kind, seed(), [col((150, 110, 70)), col((210, 180, 140))], 768),
        *[
            TextureSpec(
                f"wall_{i}",
                "plaster",
                seed(),
                [col((225, 222, 210), 15), col((150, 145, 135))],
                1024,
            )
            for i in range(4)
        ],
        TextureSpec("wood_a", "wood", seed(), [col((120, 80, 45)), col((200, 160, 110))]),
        TextureSpec("wood_b", "wood", seed(), [col((170, 150, 120)), col((235, 220, 195))]),
        TextureSpec("fabric_a", "fabric", seed(), [col((60, 70, 110)), col((140, 150, 190))]),
        TextureSpec("fabric_b", "fabric", seed(), [col((200, 200, 210)), col((120, 90, 110))]),
        TextureSpec("metal", "speckle", seed(), [col((200, 200, 205), 10), col((120, 120, 130))]),
        *[
            TextureSpec(
                f"label_{i}", "label", seed(), [col((230, 230, 220)), col((40, 60, 160), 80)], 128
            )
            for i in range(4)
        ],
    ]


def _items(kind: str, rng: Rng) -> list[_Item]:
    u = rng.uniform
    if kind == "kitchen":
        return [
            _Item(
                lambda r: fu.drawer_cabinet(
                    "counter", r, u(1.5, 2.0), 0.6, 0.9, 3, 2, "wood_b", "counter"
                )
            ),
            _Item(lambda r: fu.door_cabinet("fridge", r, 0.7, 0.65, 1.8, 4, "metal", "fridge")),
            _Item(lambda r: fu.shelf("shelf", r, u(0.7, 0.9), 0.35, 1.6, 4, "wood_a")),
            _Item(lambda r: fu.door_cabinet("cabinet", r, 0.8, 0.45, 0.9, 2, "wood_a")),
            _Item(lambda r: fu.table("table", r, u(1.0, 1.3), 0.8, 0.75, "wood_a"), "centre"),
        ]
    if kind == "living_room":
        return [
            _Item(lambda r: fu.sofa("sofa", r, u(1.7, 2.1), "fabric_a")),
            _Item(
                lambda r: fu.drawer_cabinet(
                    "tv_stand", r, 1.4, 0.45, 0.5, 2, 1, "wood_a", "tv stand"
                )
            ),
            _Item(lambda r: fu.shelf("bookshelf", r, 0.9, 0.35, 1.8, 5, "wood_b")),
            _Item(lambda r: fu.door_cabinet("cabinet", r, 0.8, 0.45, 0.9, 2, "wood_a")),
            _Item(lambda r: fu.table("side_table", r, 0.45, 0.45, 0.55, "wood_b", "side table")),
            _Item(
                lambda r: fu.table("coffee_table", r, 1.0, 0.55, 0.42, "wood_a", "coffee table"),
                "centre",
            ),
        ]
    if kind == "office":
        return [
            _Item(lambda r: fu.table("desk", r, u(1.2, 1.5), 0.7, 0.75, "wood_b", "desk")),
            _Item(
                lambda r: fu.drawer_cabinet("drawers", r, 0.45, 0.5, 0.7, 1, 3, "metal", "cabinet")
            ),
            _Item(lambda r: fu.shelf("bookshelf", r, 0.9, 0.35, 1.8, 5, "wood_a")),
            _Item(lambda r: fu.door_cabinet("cabinet", r, 0.8, 0.45, 1.2, 3, "wood_a")),
            _Item(lambda r: fu.table("table", r, 1.0, 0.7, 0.75, "wood_a"), "centre"),
        ]
    if kind == "bedroom":
        return [
            _Item(lambda r: fu.bed("bed", r, 1.4, 2.0, "wood_a", "fabric_b"), "bed"),
            _Item(
                lambda r: fu.drawer_cabinet(
                    "nightstand", r, 0.45, 0.4, 0.55, 1, 2, "wood_b", "nightstand"
                )
            ),
            _Item(lambda r: fu.door_cabinet("wardrobe", r, 1.0, 0.6, 2.0, 4, "wood_b", "wardrobe")),
            _Item(
                lambda r: fu.drawer_cabinet("dresser", r, 1.0, 0.5, 0.8, 2, 2, "wood_a", "dresser")
            ),
            _Item(lambda r: fu.shelf("shelf", r, 0.8, 0.3, 1.2, 3, "wood_a")),
        ]
    raise SimError(f"unknown room type {kind!r} (known: {', '.join(ROOM_TYPES)})")


def _extent(f: FurnitureSpec) -> tuple[float, float]:
    """Half width (x) and half depth (y) of a furniture footprint in its own frame."""
    xs, ys = [], []
    for p in f.parts:
        if p.joint != "fixed" or p.parent is not None:
            continue
        for b in p.boxes:
            xs += [b.center[0] - b.half[0], b.center[0] + b.half[0]]
            ys += [b.center[1] - b.half[1], b.center[1] + b.half[1]]
    return max(abs(v) for v in xs), max(abs(v) for v in ys)


def _footprint(f: FurnitureSpec) -> tuple[float, float, float, float]:
    hx, hy = _extent(f)
    if abs(np.sin(f.yaw)) > 0.5:
        hx, hy = hy, hx
    x, y = f.position
    return x - hx, x + hx, y - hy, y + hy


def _overlaps(a: tuple[float, ...], b: tuple[float, ...], gap: float) -> bool:
    return a[0] < b[1] + gap and b[0] < a[1] + gap and a[2] < b[3] + gap and b[2] < a[3] + gap


def _wall_pose(
    wall: int, s: float, half_depth: float, w: float, d: float
) -> tuple[list[float], float]:
    """Pose of furniture with its back to ``wall`` at coordinate ``s`` along it."""
    if wall == 0:
        return [s - w / 2, -d / 2 + half_depth + 0.01], 0.0
    if wall == 1:
        return [w / 2 - half_depth - 0.01, s - d / 2], np.pi / 2
    if wall == 2:
        return [w / 2 - s, d / 2 - half_depth - 0.01], np.pi
    return [-w / 2 + half_depth + 0.01, d / 2 - s], -np.pi / 2


def _place_furniture(kind: str, room: RoomSpec, rng: Rng) -> list[FurnitureSpec]:
    w, d = room.width, room.depth
    placed: list[FurnitureSpec] = []
    bounds = (-w / 2, w / 2, -d / 2, d / 2)
    for item in _items(kind, rng):
        f = item.make(rng)
        hx, hy = _extent(f)
        ok = False
        for attempt in range(200):
            if item.place == "centre":
                f.position = [float(rng.uniform(-0.15, 0.15)), float(rng.uniform(-0.15, 0.15))]
                f.yaw = float(rng.integers(0, 2) * np.pi)
                if kind == "living_room":  # coffee table in front of the sofa would be nicer
                    f.position[1] -= 0.1
            else:
                wall = int(rng.integers(0, 4))
                length = w if wall in (0, 2) else d
                lo, hi = hx + 0.02, length - hx - 0.02
                if item.place == "bed":
                    lo, hi = length / 2 - 0.3, length / 2 + 0.3
                if hi <= lo:
                    continue
                f.position, f.yaw = _wall_pose(wall, float(rng.uniform(lo, hi)), hy, w, d)
                f.position = [float(v) for v in f.position]
            fp = _footprint(f)
            inside = (
                fp[0] > bounds[0] and fp[1] < bounds[1] and fp[2] > bounds[2] and fp[3] < bounds[3]
            )
            gap = 0.6 if item.place == "centre" else 0.05  # room for chairs
            if inside and not any(_overlaps(fp, _footprint(g), gap) for g in placed):
                ok = True
                break
            if attempt > 150 and item.place == "centre":
                break
        if ok:
            placed.append(f)
            if item.place == "centre" and f.label in {"table"}:
                placed += _chairs(f, rng, placed, bounds)
        elif item.place != "centre":
            raise SimError(
                f"{kind}: no room for {f.key} in a {w:.1f} x {d:.1f} m room; make it larger"
            )
    return placed


def _chairs(
    table: FurnitureSpec, rng: Rng, placed: list[FurnitureSpec], bounds: tuple[float, ...]
) -> list[FurnitureSpec]:
    hx, hy = _extent(table)
    if abs(np.sin(table.yaw)) > 0.5:
        hx, hy = hy, hx
    x, y = table.position
    chairs: list[FurnitureSpec] = []
    # a chair's back is at its -y: yaw so that it faces the table
    for i, (dx, dy, yaw) in enumerate(
        [
            (0, -hy - 0.3, 0.0),
            (0, hy + 0.3, np.pi),
            (-hx - 0.3, 0, -np.pi / 2),
            (hx + 0.3, 0, np.pi / 2),
        ]
    ):
        c = fu.chair(f"chair_{i}", rng, "wood_a")
        c.position, c.yaw = [float(x + dx), float(y + dy)], float(yaw)
        fp = _footprint(c)
        inside = fp[0] > bounds[0] and fp[1] < bounds[1] and fp[2] > bounds[2] and fp[3] < bounds[3]
        if inside and not any(
            _overlaps(fp, _footprint(g), 0.02) for g in [*placed, *chairs] if g is not table
        ):
            chairs.append(c)
        if len(chairs) >= 2:
            break
    return chairs


def surface_corners(f: FurnitureSpec, s: Surface) -> tuple[np.ndarray, np.ndarray]:
    """World transform of a surface's part and the surface's rectangle corners in that part."""
    m = part_matrix(f, s.part, {})  # generation: drawers and doors closed
    return m, np.array([[s.x[0], s.y[0]], [s.x[1], s.y[1]]])


def _object(kind: Kind, key: str, rng: Rng, textures: int) -> ObjectSpec:
    color = kind.colors[int(rng.integers(0, len(kind.colors)))]
    rgba = [*np.clip(np.asarray(color) + rng.uniform(-0.05, 0.05, 3), 0, 1).round(3).tolist(), 1.0]
    tex = f"label_{int(rng.integers(0, textures))}" if kind.textured else None
    obj = ObjectSpec(
        key,
        kind.label,
        kind.shape,
        list(kind.size),
        rgba,
        kind.mass,
        [0, 0, 0],
        mesh=kind.mesh,
        mesh_scale=kind.mesh_scale,
        texture=tex,
    )
    if kind.container:
        obj.interior = container_interior(kind.shape, kind.size)
    return obj


def _populate(
    kind: str, furniture: list[FurnitureSpec], cfg: SimConfig, rng: Rng
) -> list[ObjectSpec]:
    n = int(rng.integers(cfg.objects_min, cfg.objects_max + 1))
    surfaces = [(f, s) for f in furniture for s in f.surfaces]
    hidden = [fs for fs in surfaces if fs[1].hidden]
    visible = [fs for fs in surfaces if not fs[1].hidden]
    n_hidden = max(1, round(cfg.hidden_fraction * n)) if hidden else 0
    pool = kinds_for(kind)
    order = list(rng.permutation(len(pool)))
    occupied: dict[int, list[tuple[float, float, float]]] = {}
    objects: list[ObjectSpec] = []
    containers: list[ObjectSpec] = []
    attempts = 0
    while len(objects) < n and attempts < 40 * n:
        attempts += 1
        k = (
            pool[int(order[len(objects) % len(order)])]
            if attempts <= n
            else pool[int(rng.integers(0, len(pool)))]
        )
        want_hidden = len(objects) < n_hidden
        cands = [
            fs for fs in (hidden if want_hidden else visible) if fs[1].clearance > k.height + 0.015
        ]
        if want_hidden:
            cands = [fs for fs in cands if not k.container]
        if not cands:
            continue
        area = np.array([(s.x[1] - s.x[0]) * (s.y[1] - s.y[0]) for _, s in cands])
        f, s = cands[int(rng.choice(len(cands), p=area / area.sum()))]
        m, corners = surface_corners(f, s)
        if (m @ np.array([0.0, 0.0, s.z, 1.0]))[2] > cfg.max_surface_height_m:
            continue
        r = k.footprint
        if corners[1, 0] - corners[0, 0] < 2 * r or corners[1, 1] - corners[0, 1] < 2 * r:
            continue
        lx = rng.uniform(corners[0, 0] + r, corners[1, 0] - r)
        ly = rng.uniform(corners[0, 1] + r, corners[1, 1] - r)
        world = m @ np.array([lx, ly, s.z, 1.0])
        sid = id(s)
        if any(
            np.hypot(world[0] - ox, world[1] - oy) < r + orr + 0.01
            for ox, oy, orr in occupied.get(sid, [])
        ):
            continue
        occupied.setdefault(sid, []).append((world[0], world[1], r))
        obj = _object(k, f"{k.label.replace(' ', '_')}_{len(objects)}", rng, 4)
        obj.position = [float(world[0]), float(world[1]), float(world[2])]
        obj.orientation = yaw_quat(float(rng.uniform(-np.pi, np.pi)))
        obj.drop_z = float(world[2])
        obj.on = f"{f.key}/{s.part}"
        objects.append(obj)
        if k.container:
            containers.append(obj)
    # a few small things inside bowls and boxes
    small = [k for k in pool if k.footprint <= 0.055 and not k.container]
    for c in containers:
        if rng.random() < 0.3 or not small or c.interior is None:
            continue
        k = small[int(rng.integers(0, len(small)))]
        if k.height > 2 * c.interior.half[2]:
            continue
        obj = _object(k, f"{k.label.replace(' ', '_')}_{len(objects)}", rng, 4)
        obj.position = [c.position[0], c.position[1], c.position[2] + 0.01]
        obj.orientation = yaw_quat(float(rng.uniform(-np.pi, np.pi)))
        obj.drop_z = c.position[2] + 0.012
        obj.on = f"{c.key}/interior"
        objects.append(obj)
    return objects


def room_dimensions(area_m2: float, rng: Rng) -> tuple[float, float]:
    aspect = float(rng.uniform(1.0, 1.35))
    width = float(np.sqrt(area_m2 * aspect))
    return round(width, 3), round(area_m2 / width, 3)


def generate_room(kind: str, seed: int, cfg: SimConfig, area_m2: float | None = None) -> WorldSpec:
    """The world spec of room type ``kind`` for ``seed`` (objects not yet settled)."""
    if kind not in ROOM_TYPES:
        raise SimError(f"unknown room type {kind!r} (known: {', '.join(ROOM_TYPES)})")
    area = float(cfg.area_m2 if area_m2 is None else area_m2)
    if not 9.0 <= area <= cfg.max_area_m2:
        raise SimError(f"room area {area} m2 is outside [9, {cfg.max_area_m2}] m2")
    rng = np.random.default_rng([seed, ROOM_TYPES.index(kind)])
    width, depth = room_dimensions(area, rng)
    room = RoomSpec(kind, seed, width, depth)
    textures = _textures(rng)
    furniture = _place_furniture(kind, room, rng)
    objects = _populate(kind, furniture, cfg, rng)
    return WorldSpec(
        room, textures, furniture, objects, meta={"generator": "dovsg.sim.rooms", "area_m2": area}
    )
