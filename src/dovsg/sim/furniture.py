"""Furniture made of boxes, as multi-link bodies (pure specs, no PyBullet).

Body frame: origin on the floor at the centre of the footprint, x along the width, y along the
depth with the front at +y, z up. Drawers slide along +y (prismatic joints), doors swing about
a vertical hinge at the front-left edge (revolute), and every drawer and door carries a handle
as a link of its own, so each shows up as its own instance in the segmentation.
"""

from __future__ import annotations

import numpy as np

from dovsg.sim.spec import Box, FurnitureSpec, Part, Surface

PANEL = 0.02  # panel thickness
HANDLE_RGBA = [0.75, 0.75, 0.78, 1.0]


def box(cx: float, cy: float, cz: float, hx: float, hy: float, hz: float, rgba: list[float]) -> Box:
    return Box([cx, cy, cz], [hx, hy, hz], list(rgba))


def _tone(rng: np.random.Generator, base: tuple[float, float, float]) -> list[float]:
    jitter = rng.uniform(-0.08, 0.08, size=3)
    return [*np.clip(np.asarray(base) + jitter, 0.05, 1.0).round(3).tolist(), 1.0]


def table(
    key: str, rng: np.random.Generator, w: float, d: float, h: float, tex: str, label: str = "table"
) -> FurnitureSpec:
    top = _tone(rng, (0.85, 0.75, 0.6))
    leg = _tone(rng, (0.35, 0.25, 0.18))
    lx, ly = w / 2 - 0.05, d / 2 - 0.05
    legs = [
        box(sx * lx, sy * ly, (h - 0.04) / 2, 0.025, 0.025, (h - 0.04) / 2, leg)
        for sx in (-1, 1)
        for sy in (-1, 1)
    ]
    parts = [
        Part("top", [box(0, 0, h - 0.02, w / 2, d / 2, 0.02, top)], texture=tex),
        Part("legs", legs),
    ]
    surf = [Surface("top", [-w / 2 + 0.05, w / 2 - 0.05], [-d / 2 + 0.05, d / 2 - 0.05], h, 0.5)]
    return FurnitureSpec(key, "table", label, [0, 0], 0.0, parts, surfaces=surf)


def chair(key: str, rng: np.random.Generator, tex: str) -> FurnitureSpec:
    c = _tone(rng, (0.45, 0.3, 0.2))
    s, seat_h = 0.22, 0.45
    legs = [
        box(sx * 0.19, sy * 0.19, seat_h / 2 - 0.01, 0.018, 0.018, seat_h / 2 - 0.01, c)
        for sx in (-1, 1)
        for sy in (-1, 1)
    ]
    parts = [
        Part("seat", [box(0, 0, seat_h, s, s, 0.02, c)], texture=tex),
        Part("frame", [*legs, box(0, -s + 0.015, seat_h + 0.23, s, 0.015, 0.21, c)]),
    ]
    return FurnitureSpec(key, "chair", "chair", [0, 0], 0.0, parts)


def shelf(
    key: str, rng: np.random.Generator, w: float, d: float, h: float, boards: int, tex: str
) -> FurnitureSpec:
    c = _tone(rng, (0.8, 0.7, 0.55))
    t = PANEL
    boxes = [
        box(-w / 2 + t / 2, 0, h / 2, t / 2, d / 2, h / 2, c),
        box(w / 2 - t / 2, 0, h / 2, t / 2, d / 2, h / 2, c),
        box(0, -d / 2 + t / 2, h / 2, w / 2, t / 2, h / 2, c),
    ]
    levels = np.linspace(0.05, h - t / 2, boards + 1)
    surfaces = []
    for i, z in enumerate(levels):
        boxes.append(box(0, 0, z, w / 2 - t, d / 2, t / 2, c))
        if i < boards:
            gap = float(levels[i + 1] - z - t)
            x = [-w / 2 + t + 0.03, w / 2 - t - 0.03]
            surfaces.append(
                Surface("carcass", x, [-d / 2 + t + 0.03, d / 2 - 0.03], float(z + t / 2), gap)
            )
    surfaces.append(
        Surface("carcass", [-w / 2 + 0.04, w / 2 - 0.04], [-d / 2 + 0.04, d / 2 - 0.04], h, 0.4)
    )
    return FurnitureSpec(
        key, "shelf", "shelf", [0, 0], 0.0, [Part("carcass", boxes, texture=tex)], surfaces=surfaces
    )


def _carcass(w: float, d: float, h: float, c: list[float], plinth: float) -> list[Box]:
    t = PANEL
    return [
        box(-w / 2 + t / 2, 0, h / 2, t / 2, d / 2, h / 2, c),
        box(w / 2 - t / 2, 0, h / 2, t / 2, d / 2, h / 2, c),
        box(0, -d / 2 + t / 2, h / 2, w / 2 - t, t / 2, h / 2, c),
        box(0, 0, h - t / 2, w / 2, d / 2, t / 2, c),
        box(0, 0, plinth / 2, w / 2 - t, d / 2 - t, plinth / 2, c),
    ]


def _drawer(
    name: str, x0: float, x1: float, z0: float, z1: float, d: float, c: list[float], tex: str
) -> tuple[list[Part], Surface, Box]:
    """A drawer filling the opening [x0, x1] x [z0, z1] of a carcass of depth d."""
    t, gap = PANEL, 0.004
    w = x1 - x0 - 2 * gap
    h = z1 - z0 - 2 * gap
    dd = d - 2 * t - 0.01  # drawer box depth
    cx, cz = (x0 + x1) / 2, (z0 + z1) / 2
    origin = [cx, d / 2 - dd / 2, cz]  # drawer frame: centre of its box when closed
    boxes = [
        box(0, dd / 2 - t / 2, 0, w / 2, t / 2, h / 2, c),  # front panel
        box(0, 0, -h / 2 + t / 2, w / 2 - t, dd / 2 - t, t / 2, c),  # bottom
        box(-w / 2 + t, 0, -h / 4, t / 2, dd / 2 - t, h / 4, c),
        box(w / 2 - t, 0, -h / 4, t / 2, dd / 2 - t, h / 4, c),
        box(0, -dd / 2 + t / 2, -h / 4, w / 2 - t, t / 2, h / 4, c),
    ]
    interior = Box(
        [0, 0, -h / 2 + t + (h - t) / 2], [w / 2 - 1.5 * t, dd / 2 - 1.5 * t, (h - t) / 2]
    )
    drawer = Part(
        name,
        boxes,
        None,
        "prismatic",
        origin,
        0.0,
        [0, 1, 0],
        [0.0, 0.8 * dd],
        label="drawer",
        texture=tex,
        interior=interior,
    )
    hw = min(0.08, w / 4)
    handle = Part(
        name.replace("drawer", "handle"),
        [
            box(0, dd / 2 + 0.02, 0, hw, 0.01, 0.012, HANDLE_RGBA),
            box(-hw + 0.01, dd / 2 + 0.01, 0, 0.008, 0.01, 0.008, HANDLE_RGBA),
            box(hw - 0.01, dd / 2 + 0.01, 0, 0.008, 0.01, 0.008, HANDLE_RGBA),
        ],
        name,
        "fixed",
        [0, 0, 0],
        label="handle",
    )
    inner_h = h - 1.5 * t
    surface = Surface(
        name,
        [-w / 2 + 2 * t + 0.02, w / 2 - 2 * t - 0.02],
        [-dd / 2 + 2 * t + 0.02, dd / 2 - 2 * t - 0.02],
        -h / 2 + t,
        inner_h,
        hidden=True,
    )
    return [drawer, handle], surface, interior


def drawer_cabinet(
    key: str,
    rng: np.random.Generator,
    w: float,
    d: float,
    h: float,
    columns: int,
    rows: int,
    tex: str,
    label: str = "cabinet",
) -> FurnitureSpec:
    """A carcass whose front is a grid of drawers (counter, nightstand, dresser)."""
    c = _tone(rng, (0.9, 0.88, 0.82))
    plinth, t = 0.08, PANEL
    parts = [Part("carcass", _carcass(w, d, h, c, plinth), texture=tex)]
    surfaces = [
        Surface("carcass", [-w / 2 + 0.05, w / 2 - 0.05], [-d / 2 + 0.05, d / 2 - 0.05], h, 0.45)
    ]
    xs = np.linspace(-w / 2 + t, w / 2 - t, columns + 1)
    zs = np.linspace(plinth, h - t, rows + 1)
    k = 0
    for i in range(columns):
        for j in range(rows):
            dp, s, _ = _drawer(f"drawer_{k}", xs[i], xs[i + 1], zs[j], zs[j + 1], d, c, tex)
            parts += dp
            surfaces.append(s)
            k += 1
    interior = Box([0, 0, (plinth + h - t) / 2], [w / 2 - t, d / 2 - t, (h - t - plinth) / 2])
    return FurnitureSpec(
        key, "drawer_cabinet", label, [0, 0], 0.0, parts, surfaces=surfaces, interior=interior
    )


def door_cabinet(
    key: str,
    rng: np.random.Generator,
    w: float,
    d: float,
    h: float,
    boards: int,
    tex: str,
    label: str = "cabinet",
) -> FurnitureSpec:
    """A carcass with inner boards behind one door (cabinet, wardrobe, fridge)."""
    base = (0.93, 0.93, 0.95) if label == "fridge" else (0.75, 0.6, 0.45)
    c = _tone(rng, base)
    plinth, t = 0.06, PANEL
    boxes = _carcass(w, d, h, c, plinth)
    levels = np.linspace(plinth, h - t, boards + 1)
    surfaces = []
    for i in range(boards):
        z = float(levels[i])
        if i > 0:
            boxes.append(box(0, -0.01, z - t / 2, w / 2 - t, d / 2 - t - 0.01, t / 2, c))
        gap = float(levels[i + 1] - z - (t if i + 1 < boards else 0))
        surfaces.append(
            Surface(
                "carcass",
                [-w / 2 + t + 0.04, w / 2 - t - 0.04],
                [-d / 2 + t + 0.04, d / 2 - t - 0.06],
                z,
                gap,
                hidden=True,
            )
        )
    surfaces.append(
        Surface("carcass", [-w / 2 + 0.05, w / 2 - 0.05], [-d / 2 + 0.05, d / 2 - 0.05], h, 0.4)
    )
    dw = w - 0.006
    door = Part(
        "door_0",
        [box(dw / 2, t / 2, (h - plinth) / 2, dw / 2, t / 2, (h - plinth) / 2 - 0.003, c)],
        None,
        "revolute",
        [-w / 2 + 0.003, d / 2, plinth],
        0.0,
        [0, 0, 1],
        [0.0, 1.9],
        label="door",
        texture=tex,
    )
    handle_z = min(1.0, (h - plinth) / 2) if label != "fridge" else (h - plinth) * 0.55
    handle = Part(
        "handle_0",
        [
            box(dw - 0.05, t + 0.025, handle_z, 0.012, 0.01, 0.09, HANDLE_RGBA),
            box(dw - 0.05, t + 0.01, handle_z + 0.07, 0.008, 0.008, 0.008, HANDLE_RGBA),
            box(dw - 0.05, t + 0.01, handle_z - 0.07, 0.008, 0.008, 0.008, HANDLE_RGBA),
        ],
        "door_0",
        "fixed",
        [0, 0, 0],
        label="handle",
    )
    interior = Box([0, 0, (plinth + h - t) / 2], [w / 2 - t, d / 2 - t, (h - t - plinth) / 2])
    parts = [Part("carcass", boxes, texture=tex), door, handle]
    return FurnitureSpec(
        key, "door_cabinet", label, [0, 0], 0.0, parts, surfaces=surfaces, interior=interior
    )


def sofa(key: str, rng: np.random.Generator, w: float, tex: str) -> FurnitureSpec:
    c = _tone(rng, (0.35, 0.4, 0.55))
    d = 0.85
    boxes = [
        box(0, 0.05, 0.22, w / 2 - 0.12, d / 2 - 0.05, 0.22, c),
        box(0, -d / 2 + 0.1, 0.45, w / 2, 0.1, 0.45, c),
        box(-w / 2 + 0.06, 0.05, 0.32, 0.06, d / 2 - 0.05, 0.32, c),
        box(w / 2 - 0.06, 0.05, 0.32, 0.06, d / 2 - 0.05, 0.32, c),
    ]
    surf = [Surface("body", [-w / 2 + 0.2, w / 2 - 0.2], [-0.1, d / 2 - 0.1], 0.44, 0.4)]
    return FurnitureSpec(
        key, "sofa", "sofa", [0, 0], 0.0, [Part("body", boxes, texture=tex)], surfaces=surf
    )


def bed(
    key: str, rng: np.random.Generator, w: float, length: float, tex_frame: str, tex_cover: str
) -> FurnitureSpec:
    c = _tone(rng, (0.5, 0.35, 0.25))
    m = _tone(rng, (0.85, 0.85, 0.9))
    frame = [
        box(0, 0, 0.15, w / 2, length / 2, 0.15, c),
        box(0, -length / 2 + 0.04, 0.5, w / 2, 0.04, 0.5, c),
    ]
    mattress = [box(0, 0.04, 0.4, w / 2 - 0.03, length / 2 - 0.08, 0.1, m)]
    parts = [Part("frame", frame, texture=tex_frame), Part("mattress", mattress, texture=tex_cover)]
    surf = [
        Surface(
            "mattress",
            [-w / 2 + 0.15, w / 2 - 0.15],
            [-length / 2 + 0.5, length / 2 - 0.3],
            0.5,
            0.5,
        )
    ]
    return FurnitureSpec(key, "bed", "bed", [0, 0], 0.0, parts, surfaces=surf)
