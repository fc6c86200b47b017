"""Exports of a stored version: coloured object point clouds as PLY, graph documents."""

from __future__ import annotations

import zlib
from collections.abc import Iterable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from dovsg.fsutil import atomic_write_bytes, atomic_write_text
from dovsg.graph.export import to_dot, to_graphml
from dovsg.graph.scene_graph import SceneGraph
from dovsg.mapping.objects import MapObject

GRAPH_FORMATS = ("json", "graphml", "dot")


def object_colour(oid: str) -> NDArray[np.uint8]:
    """A stable, distinct-enough colour per object id (for instance views)."""
    h = zlib.crc32(oid.encode("utf-8"))
    hsv_h = (h % 360) / 60.0
    x = 1 - abs(hsv_h % 2 - 1)
    r, g, b = [(1, x, 0), (x, 1, 0), (0, 1, x), (0, x, 1), (x, 0, 1), (1, 0, x)][int(hsv_h) % 6]
    return (np.array([r, g, b]) * 0.8 * 255 + 0.2 * 255).astype(np.uint8)


def ply_bytes(
    points: NDArray[np.floating],
    colours: NDArray[np.uint8],
    labels: NDArray[np.int32] | None = None,
) -> bytes:
    """Binary little-endian PLY: x y z (float32), red green blue (uchar), optional object index."""
    n = len(points)
    fields = [
        ("x", "<f4"),
        ("y", "<f4"),
        ("z", "<f4"),
        ("red", "u1"),
        ("green", "u1"),
        ("blue", "u1"),
    ]
    if labels is not None:
        fields.append(("object", "<i4"))
    rec = np.zeros(n, dtype=fields)
    for i, ax in enumerate("xyz"):
        rec[ax] = points[:, i]
    for i, ch in enumerate(("red", "green", "blue")):
        rec[ch] = colours[:, i]
    if labels is not None:
        rec["object"] = labels
    types = {"<f4": "float", "u1": "uchar", "<i4": "int"}
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {n}"]
    header += [f"property {types[t]} {name}" for name, t in fields]
    header.append("end_header")
    return ("\n".join(header) + "\n").encode("ascii") + rec.tobytes()


def objects_ply(objects: Iterable[MapObject], colour_by: str = "voxel") -> bytes:
    """All objects in one cloud: voxel centres with their mean colour (or one colour per object)."""
    pts, cols, idx = [], [], []
    for i, o in enumerate(objects):
        if not len(o.voxels):
            continue
        pts.append(o.voxels.centres())
        if colour_by == "object":
            cols.append(np.tile(object_colour(o.id), (len(o.voxels), 1)))
        else:
            cols.append(np.clip(np.rint(o.voxels.colours * 255), 0, 255).astype(np.uint8))
        idx.append(np.full(len(o.voxels), i, np.int32))
    if not pts:
        return ply_bytes(np.zeros((0, 3)), np.zeros((0, 3), np.uint8), np.zeros(0, np.int32))
    return ply_bytes(np.concatenate(pts), np.concatenate(cols), np.concatenate(idx))


def export_graph(graph: SceneGraph, path: str | Path, fmt: str) -> Path:
    text = {
        "json": graph.to_json,
        "graphml": lambda: to_graphml(graph),
        "dot": lambda: to_dot(graph),
    }
    if fmt not in text:
        raise ValueError(f"unknown graph format {fmt!r} (known: {', '.join(GRAPH_FORMATS)})")
    return atomic_write_text(path, text[fmt]())


def export_ply(
    objects: Iterable[MapObject],
    path: str | Path,
    colour_by: str = "voxel",
    per_object: bool = False,
) -> list[Path]:
    """One PLY of every object, or (``per_object``) a folder with ``<id>_<label>.ply`` each."""
    path = Path(path)
    if not per_object:
        return [atomic_write_bytes(path, objects_ply(objects, colour_by))]
    out = []
    for o in objects:
        safe = "".join(c if c.isalnum() else "_" for c in o.label)
        out.append(atomic_write_bytes(path / f"{o.id}_{safe}.ply", objects_ply([o], colour_by)))
    return out
