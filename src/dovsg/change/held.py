"""Objects in the robot's gripper: out of the map while held, back with the same id when placed.

After a Pick up the object leaves the map (its graph node and edges go, its children are
re-parented by the local graph update) but is kept aside, with its id, voxels and features, in
the memory's ``held`` extra; history keeps it in the earlier versions. After a Place it returns
to the map moved by the placing motion (the executor knows it: the gripper's displacement), with
its id, and the next ``dovsg update`` of the views there refines it like any other object.
A placed object the executor cannot locate may also be left held: the next update re-identifies
it among the new objects by label and features (see :func:`dovsg.change.update.update_objects`).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import Config
from dovsg.errors import DovsgError
from dovsg.graph import update_graph
from dovsg.mapping.objects import MapObject, ObjectMap

HELD_EXTRA = "held"


class HeldObjectError(DovsgError):
    """Picking up what the map does not hold, or placing what is not held."""


def encode_held(held: dict[str, MapObject]) -> tuple[dict[str, NDArray[Any]], dict[str, Any]]:
    from dovsg.memory.codec import encode_objects

    omap = ObjectMap()
    for obj in held.values():
        omap.add(obj)
    return encode_objects(omap)


def held_objects(snapshot: Any) -> dict[str, MapObject]:
    """The objects a snapshot keeps aside as held (empty when none)."""
    from dovsg.memory.codec import decode_objects

    extra = snapshot.extras.get(HELD_EXTRA)
    if extra is None:
        return {}
    arrays, meta = extra
    return {o.id: o for o in decode_objects(arrays, meta, "held objects")}


def pick_up(memory: str | Path, object_id: str, cfg: Config) -> int:
    """A new memory version without ``object_id`` in the map, kept as held. Returns it."""
    from dovsg.memory import MemoryStore

    store = MemoryStore(memory)
    snap = store.load()
    if object_id not in snap.objects:
        raise HeldObjectError(f"{memory}: no object {object_id!r} to pick up")
    held = held_objects(snap)
    objects = ObjectMap(dict(snap.objects.objects), snap.objects.next_index)
    held[object_id] = objects.remove(object_id)
    version = (snap.version or 0) + 1
    graph = update_graph(snap.graph, objects, {object_id}, cfg, version=version)
    extras = {**snap.extras, HELD_EXTRA: encode_held(held)}
    report = {"held": {"picked_up": object_id, "label": held[object_id].label}}
    new = replace(snap, objects=objects, graph=graph, extras=extras, version=None)
    return store.commit(new, f"pick up {object_id}", report)


def place(memory: str | Path, object_id: str, transform: NDArray[np.float64], cfg: Config) -> int:
    """A new version with the held ``object_id`` back in the map, moved by ``transform``
    (4x4, world frame: where the placing motion took it). Returns the version."""
    from dovsg.memory import MemoryStore

    store = MemoryStore(memory)
    snap = store.load()
    held = held_objects(snap)
    if object_id not in held:
        raise HeldObjectError(f"{memory}: {object_id!r} is not held (held: {sorted(held)})")
    t = np.asarray(transform, dtype=np.float64)
    if t.shape != (4, 4) or not np.all(np.isfinite(t)):
        raise HeldObjectError(f"place transform must be a finite 4x4 matrix, got {t.shape}")
    obj = held.pop(object_id)
    objects = ObjectMap(dict(snap.objects.objects), snap.objects.next_index)
    objects.add(replace(obj, voxels=obj.voxels.transformed(t)))
    version = (snap.version or 0) + 1
    graph = update_graph(snap.graph, objects, {object_id}, cfg, version=version)
    extras = dict(snap.extras)
    if held:
        extras[HELD_EXTRA] = encode_held(held)
    else:
        extras.pop(HELD_EXTRA, None)
    report = {"held": {"placed": object_id, "label": obj.label, "parent": graph.parent(object_id)}}
    new = replace(snap, objects=objects, graph=graph, extras=extras, version=None)
    return store.commit(new, f"place {object_id}", report)


__all__ = ["HELD_EXTRA", "HeldObjectError", "encode_held", "held_objects", "pick_up", "place"]
