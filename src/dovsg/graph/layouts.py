"""Procedural object layouts with known relations, for tests and the relations benchmark.

Objects are built from axis-aligned voxel boxes (solid, or open-topped shells for containers),
so the true parent of each object is known by construction.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from dovsg.geometry.voxels import VoxelSet
from dovsg.mapping.objects import MapObject
from dovsg.types import FLOOR_ID, Relation


def box_voxels(
    lo: tuple[float, float, float] | NDArray[np.float64],
    hi: tuple[float, float, float] | NDArray[np.float64],
    voxel: float,
    *,
    open_top_shell: bool = False,
    surface: bool = False,
    colour: tuple[float, float, float] = (0.5, 0.5, 0.5),
) -> VoxelSet:
    """Voxels whose centres lie in [lo, hi); a shell keeps walls and bottom one voxel thick,
    a surface all six faces (what a mapper sees of a closed box)."""
    lo_i = np.floor(np.asarray(lo) / voxel + 1e-6).astype(np.int64)
    hi_i = np.maximum(np.ceil(np.asarray(hi) / voxel - 1e-6).astype(np.int64), lo_i + 1)
    axes = [np.arange(a, b) for a, b in zip(lo_i, hi_i, strict=True)]
    ijk = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    if open_top_shell or surface:
        wall = (
            (ijk[:, 0] == lo_i[0])
            | (ijk[:, 0] == hi_i[0] - 1)
            | (ijk[:, 1] == lo_i[1])
            | (ijk[:, 1] == hi_i[1] - 1)
            | (ijk[:, 2] == lo_i[2])
        )
        if surface:
            wall |= ijk[:, 2] == hi_i[2] - 1
        ijk = ijk[wall]
    from dovsg.geometry.voxels import pack

    cols = np.tile(np.asarray(colour, dtype=np.float32), (ijk.shape[0], 1))
    return VoxelSet.from_keys(pack(ijk), cols, size=voxel)


@dataclass
class Layout:
    """Objects and the parent edge each one should get."""

    objects: dict[str, MapObject] = field(default_factory=dict)
    truth: dict[str, tuple[str, Relation]] = field(default_factory=dict)

    def add(
        self,
        oid: str,
        label: str,
        voxels: VoxelSet,
        parent: str = FLOOR_ID,
        relation: Relation = Relation.ON,
        is_part: bool = False,
    ) -> MapObject:
        obj = MapObject(oid, label, voxels, is_part=is_part)
        self.objects[oid] = obj
        self.truth[oid] = (parent, relation)
        return obj


def kitchen(
    voxel: float = 0.01, origin: tuple[float, float] = (0.0, 0.0), prefix: str = ""
) -> Layout:
    """A table with a mug, a tray with a cup, a shelf with books, a cabinet with a drawer.

    Covers: on floor, on supporter, stacked supporters (smallest gap), a low shelf board 5 cm
    above the floor, a cup on a shelf high above a table (max gap), belong (handle -> drawer ->
    cabinet), inside (spoon in the drawer, apple in a bowl, book in a basket), a thin pen and a
    one-voxel rod, a box half under the table (floor) and a lamp hanging above it (unsupported).
    """
    ox, oy = origin
    L = Layout()

    def b(
        lo: tuple[float, float, float],
        hi: tuple[float, float, float],
        shell: bool = False,
        surface: bool = False,
    ) -> VoxelSet:
        lo_w, hi_w = (lo[0] + ox, lo[1] + oy, lo[2]), (hi[0] + ox, hi[1] + oy, hi[2])
        return box_voxels(lo_w, hi_w, voxel, open_top_shell=shell, surface=surface)

    p = prefix
    # table: top 0.70-0.74 on four legs
    table = b((0.0, 0.0, 0.70), (1.0, 0.6, 0.74)).union(b((0.0, 0.0, 0.0), (0.05, 0.05, 0.70)))
    for x, y in ((0.95, 0.0), (0.0, 0.55), (0.95, 0.55)):
        table = table.union(b((x, y, 0.0), (x + 0.05, y + 0.05, 0.70)))
    L.add(p + "table", "table", table)
    # mug on the table, with the table voxels it hides removed (an enclosed hole)
    mug = b((0.2, 0.2, 0.74), (0.28, 0.28, 0.84), shell=True)
    L.objects[p + "table"].voxels = table.difference(b((0.2, 0.2, 0.73), (0.28, 0.28, 0.74)))
    L.add(p + "mug", "mug", mug, p + "table")
    # tray on the table, cup on the tray (smallest gap wins over the table)
    L.add(p + "tray", "tray", b((0.5, 0.1, 0.74), (0.8, 0.4, 0.76), shell=True), p + "table")
    L.add(p + "cup", "cup", b((0.6, 0.2, 0.75), (0.66, 0.26, 0.85), shell=True), p + "tray")
    # a thin pen (one voxel wide) and a collinear rod on the table
    L.add(p + "pen", "pen", b((0.3, 0.45, 0.74), (0.45, 0.45 + voxel, 0.74 + voxel)), p + "table")
    L.add(p + "rod", "rod", b((0.9, 0.1, 0.74), (0.9 + voxel, 0.5, 0.74 + voxel)), p + "table")
    # bowl with an apple inside
    L.add(p + "bowl", "bowl", b((0.05, 0.35, 0.74), (0.2, 0.5, 0.82), shell=True), p + "table")
    L.add(
        p + "apple", "apple", b((0.1, 0.4, 0.75), (0.15, 0.45, 0.80)), p + "bowl", Relation.INSIDE
    )
    # a shelf above the table: a board 1.5 m up on a post; a cup on it is not on the table
    shelf = b((0.0, 0.0, 1.50), (0.4, 0.3, 1.52)).union(b((-0.05, 0.0, 0.0), (0.0, 0.05, 1.52)))
    L.add(p + "shelf", "shelf", shelf)
    L.add(p + "glass", "glass", b((0.1, 0.1, 1.52), (0.16, 0.16, 1.62)), p + "shelf")
    # a low board 5 cm above the floor with a basket on it (low supporter before the floor rule)
    L.add(p + "board", "board", b((1.5, 0.0, 0.03), (2.1, 0.4, 0.05)))
    L.add(p + "basket", "basket", b((1.6, 0.05, 0.05), (1.9, 0.35, 0.2), shell=True), p + "board")
    # a book resting in the basket is inside it
    L.add(p + "book", "book", b((1.7, 0.1, 0.06), (1.8, 0.25, 0.09)), p + "basket", Relation.INSIDE)
    # cabinet 0-0.8 m with an open drawer (a container part) and its handle
    L.add(p + "cabinet", "cabinet", b((2.5, 0.0, 0.0), (3.1, 0.5, 0.8), surface=True))
    drawer = b((2.55, 0.5, 0.4), (3.05, 0.9, 0.6), shell=True)
    L.add(p + "drawer", "drawer", drawer, p + "cabinet", Relation.BELONG, is_part=True)
    L.add(
        p + "handle",
        "handle",
        b((2.75, 0.9, 0.48), (2.85, 0.93, 0.52)),
        p + "drawer",
        Relation.BELONG,
        is_part=True,
    )
    L.add(
        p + "spoon", "spoon", b((2.7, 0.6, 0.41), (2.9, 0.63, 0.43)), p + "drawer", Relation.INSIDE
    )
    # a box half under the table top: on the floor, not on the table 40 cm above it
    L.add(p + "box", "box", b((0.4, 0.45, 0.0), (0.7, 0.75, 0.3), shell=True))
    # a lamp hanging 40 cm above the table with nothing under it within the gap: unsupported
    L.add(p + "lamp", "lamp", b((0.6, 0.45, 1.15), (0.7, 0.55, 1.25)))
    return L
