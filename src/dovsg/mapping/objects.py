"""The object record of the map and the id-keyed collection that holds them.

Objects keep stable ids (``o<N>``) across updates; the scene graph and the memory store key
everything by these ids. Geometry is a :class:`~dovsg.geometry.voxels.VoxelSet` in the
floor-aligned world (z up, floor z = 0).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.geometry.voxels import VoxelSet


@dataclass
class MapObject:
    """One open-vocabulary 3-D object.

    ``visual_feature`` / ``text_feature`` are unit vectors (detection-count-weighted means,
    renormalised); ``label_votes`` accumulates detection scores per class name and ``label``
    is its arg-max; ``is_part`` marks part classes (handles, knobs, doors, drawers).
    """

    id: str
    label: str
    voxels: VoxelSet
    visual_feature: NDArray[np.float32] | None = None
    text_feature: NDArray[np.float32] | None = None
    n_detections: int = 1
    label_votes: dict[str, float] = field(default_factory=dict)
    is_part: bool = False
    meta: dict[str, Any] = field(default_factory=dict)

    def centroid(self) -> NDArray[np.float64]:
        return np.asarray(self.voxels.centres().mean(axis=0), dtype=np.float64)

    def bbox(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(min, max) of voxel centres, padded by half a voxel: the occupied extent."""
        lo, hi = self.voxels.bounds()
        half = self.voxels.size / 2
        return lo - half, hi + half


@dataclass
class ObjectMap:
    """Objects by id, with a monotonically increasing id allocator (ids are never reused)."""

    objects: dict[str, MapObject] = field(default_factory=dict)
    next_index: int = 0

    def new_id(self) -> str:
        oid = f"o{self.next_index}"
        self.next_index += 1
        return oid

    def add(self, obj: MapObject) -> None:
        if obj.id in self.objects:
            raise KeyError(f"object id {obj.id} already in the map")
        self.objects[obj.id] = obj
        if obj.id.startswith("o") and obj.id[1:].isdigit():
            self.next_index = max(self.next_index, int(obj.id[1:]) + 1)

    def remove(self, oid: str) -> MapObject:
        return self.objects.pop(oid)

    def __getitem__(self, oid: str) -> MapObject:
        return self.objects[oid]

    def __contains__(self, oid: object) -> bool:
        return oid in self.objects

    def __iter__(self) -> Iterator[MapObject]:
        return iter(list(self.objects.values()))

    def __len__(self) -> int:
        return len(self.objects)

    def ids(self) -> list[str]:
        return list(self.objects)
