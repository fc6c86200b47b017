"""Interim on-disk object map (``objects.npz`` + ``objects.json``) written by ``dovsg map``.

The versioned memory store (:mod:`dovsg.memory`) is the long-term format; this pair of files
is what the mapping step hands over until ``dovsg map`` writes the store itself. One npz
member group per object (``<id>/keys``, ``<id>/colours``, ``<id>/counts``, ``<id>/visual``,
``<id>/text``), and a JSON index with labels, votes, detection counts and the voxel size.
Both files are written atomically; reading needs no pickle.
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from dovsg.errors import DatasetError
from dovsg.fsutil import atomic_write_bytes, atomic_write_json
from dovsg.geometry.voxels import VoxelSet
from dovsg.mapping.objects import MapObject, ObjectMap

SCHEMA = "dovsg.object_map.interim"
VERSION = 1


def write_object_map(
    out_dir: str | Path, omap: ObjectMap, meta: dict[str, Any] | None = None
) -> Path:
    """Write ``objects.npz`` and ``objects.json`` into ``out_dir``; returns the JSON path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, Any] = {}
    records = []
    size = None
    for obj in omap:
        size = obj.voxels.size
        arrays[f"{obj.id}/keys"] = obj.voxels.keys
        arrays[f"{obj.id}/colours"] = obj.voxels.colours
        arrays[f"{obj.id}/counts"] = obj.voxels.counts
        for name, f in (("visual", obj.visual_feature), ("text", obj.text_feature)):
            if f is not None:
                arrays[f"{obj.id}/{name}"] = np.asarray(f, np.float32)
        records.append(
            {
                "id": obj.id,
                "label": obj.label,
                "n_detections": obj.n_detections,
                "label_votes": obj.label_votes,
                "is_part": obj.is_part,
                "n_voxels": len(obj.voxels),
                "bbox_min": obj.bbox()[0].tolist() if len(obj.voxels) else None,
                "bbox_max": obj.bbox()[1].tolist() if len(obj.voxels) else None,
            }
        )
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write_bytes(out / "objects.npz", buf.getvalue())
    index = {
        "schema": SCHEMA,
        "version": VERSION,
        "voxel_size_m": size,
        "next_index": omap.next_index,
        "objects": records,
        "meta": meta or {},
    }
    return atomic_write_json(out / "objects.json", index)


def read_object_map(out_dir: str | Path) -> ObjectMap:
    """Inverse of :func:`write_object_map`."""
    root = Path(out_dir)
    path = root / "objects.json"
    try:
        index = json.loads(path.read_text(encoding="utf-8"))
        if index.get("schema") != SCHEMA:
            raise DatasetError(path, f"not an interim object map (schema {index.get('schema')!r})")
        size = index["voxel_size_m"]
        omap = ObjectMap(next_index=int(index["next_index"]))
        with np.load(root / "objects.npz", allow_pickle=False) as z:
            members = set(z.files)
            for rec in index["objects"]:
                oid = rec["id"]
                vox = VoxelSet.from_keys(
                    z[f"{oid}/keys"], z[f"{oid}/colours"], z[f"{oid}/counts"], size=size
                )
                obj = MapObject(
                    id=oid,
                    label=rec["label"],
                    voxels=vox,
                    visual_feature=z[f"{oid}/visual"] if f"{oid}/visual" in members else None,
                    text_feature=z[f"{oid}/text"] if f"{oid}/text" in members else None,
                    n_detections=int(rec["n_detections"]),
                    label_votes={str(k): float(v) for k, v in rec["label_votes"].items()},
                    is_part=bool(rec["is_part"]),
                )
                omap.add(obj)
    except (OSError, KeyError, TypeError, ValueError, json.JSONDecodeError) as exc:
        raise DatasetError(path, f"cannot read the object map ({exc})") from None
    return omap
