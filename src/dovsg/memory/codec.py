"""Objects and keyframes <-> plain arrays + JSON (the store's encoding; docs/format.md)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.geometry.voxels import VoxelSet
from dovsg.mapping.objects import MapObject, ObjectMap
from dovsg.memory.blobs import Arrays
from dovsg.memory.errors import CorruptStoreError, StoreError
from dovsg.types import Intrinsics, Pose, RGBDFrame

OBJECTS_FORMAT = "dovsg.objects"
_KNOWN_FIELDS = {
    "id", "label", "voxels", "visual_feature", "text_feature", "n_detections", "label_votes",
    "is_part", "meta",
}  # fmt: skip


def voxel_digest(vs: VoxelSet) -> str:
    """Short hash of an object's voxel keys: equal iff the geometry is the same."""
    return hashlib.sha1(np.ascontiguousarray(vs.keys).tobytes()).hexdigest()[:16]


def object_summary(obj: MapObject) -> dict[str, Any]:
    """What history and diff compare without loading voxels."""
    if len(obj.voxels):
        lo, hi = obj.bbox()
        centroid: list[float] | None = [float(v) for v in obj.centroid()]
        box: list[list[float]] | None = [[float(v) for v in lo], [float(v) for v in hi]]
    else:
        centroid, box = None, None
    return {
        "n_voxels": len(obj.voxels),
        "voxel_digest": voxel_digest(obj.voxels),
        "centroid": centroid,
        "bbox": box,
        "n_detections": int(obj.n_detections),
    }


def _features(objs: list[MapObject], name: str) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
    vecs = [getattr(o, name) for o in objs]
    dims = {np.asarray(v).reshape(-1).shape[0] for v in vecs if v is not None}
    if len(dims) > 1:
        raise StoreError(f"objects have {name} of different lengths {sorted(dims)}")
    dim = dims.pop() if dims else 0
    out = np.zeros((len(objs), dim), dtype=np.float32)
    has = np.zeros(len(objs), dtype=bool)
    for i, v in enumerate(vecs):
        if v is not None:
            out[i] = np.asarray(v, dtype=np.float32).reshape(-1)
            has[i] = True
    return out, has


def _jsonable(value: Any, where: str) -> Any:
    try:
        json.dumps(value)
    except (TypeError, ValueError) as exc:
        raise StoreError(
            f"{where} is not JSON-serialisable ({exc}); the store keeps no pickles"
        ) from None
    return value


def encode_objects(objects: ObjectMap) -> tuple[Arrays, dict[str, Any]]:
    objs = list(objects)
    counts = [len(o.voxels) for o in objs]
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)

    def cat(name: str, shape: tuple[int, ...], dtype: Any) -> NDArray[Any]:
        parts = [getattr(o.voxels, name) for o in objs]
        return np.concatenate(parts).astype(dtype) if parts else np.zeros(shape, dtype)

    arrays: Arrays = {
        "voxel_offsets": offsets,
        "voxel_keys": cat("keys", (0,), np.int64),
        "voxel_colours": cat("colours", (0, 3), np.float32).reshape(-1, 3),
        "voxel_counts": cat("counts", (0,), np.int64),
        "voxel_size": np.array([o.voxels.size for o in objs], dtype=np.float64),
        "n_detections": np.array([o.n_detections for o in objs], dtype=np.int64),
        "is_part": np.array([o.is_part for o in objs], dtype=bool),
    }
    for name in ("visual_feature", "text_feature"):
        arrays[name], arrays[f"has_{name}"] = _features(objs, name)
    records = []
    for i, o in enumerate(objs):
        extra: dict[str, Any] = {}
        for f in dataclasses.fields(o):
            if f.name in _KNOWN_FIELDS:
                continue
            v = getattr(o, f.name)
            if isinstance(v, np.ndarray):
                arrays[f"field.{f.name}.{i}"] = v
                extra[f.name] = {"array": f"field.{f.name}.{i}"}
            else:
                extra[f.name] = {"value": _jsonable(v, f"object {o.id} field {f.name!r}")}
        records.append(
            {
                "id": o.id,
                "label": o.label,
                "label_votes": {str(k): float(v) for k, v in o.label_votes.items()},
                "meta": _jsonable(o.meta, f"object {o.id} meta"),
                "extra_fields": extra,
                "summary": object_summary(o),
            }
        )
    meta = {"format": OBJECTS_FORMAT, "next_index": objects.next_index, "objects": records}
    return arrays, meta


def decode_objects(arrays: Arrays, meta: dict[str, Any], origin: str) -> ObjectMap:
    try:
        records = meta["objects"]
        offsets = arrays["voxel_offsets"]
        n = len(records)
        if offsets.shape != (n + 1,) or offsets[-1] != len(arrays["voxel_keys"]):
            raise CorruptStoreError(f"{origin}: voxel offsets do not match {n} objects")
        out = ObjectMap(next_index=int(meta.get("next_index", 0)))
        known = {f.name for f in dataclasses.fields(MapObject)}
        for i, rec in enumerate(records):
            a, b = int(offsets[i]), int(offsets[i + 1])
            vs = VoxelSet.from_keys(
                arrays["voxel_keys"][a:b],
                arrays["voxel_colours"][a:b],
                arrays["voxel_counts"][a:b],
                float(arrays["voxel_size"][i]),
            )
            feats = {
                name: arrays[name][i].copy() if bool(arrays[f"has_{name}"][i]) else None
                for name in ("visual_feature", "text_feature")
            }
            extra = {}
            for fname, spec in rec.get("extra_fields", {}).items():
                if fname in known:  # fields this dovsg's MapObject lacks are dropped
                    extra[fname] = arrays[spec["array"]] if "array" in spec else spec["value"]
            obj = MapObject(
                id=str(rec["id"]),
                label=str(rec["label"]),
                voxels=vs,
                n_detections=int(arrays["n_detections"][i]),
                label_votes={str(k): float(v) for k, v in rec.get("label_votes", {}).items()},
                is_part=bool(arrays["is_part"][i]),
                meta=dict(rec.get("meta") or {}),
                **feats,
                **extra,
            )
            out.add(obj)
        out.next_index = max(out.next_index, int(meta.get("next_index", 0)))
        return out
    except KeyError as exc:
        raise CorruptStoreError(f"{origin}: objects lack {exc.args[0]!r}") from None


@dataclass
class Keyframe:
    """A stored view for relocalisation: colour, depth, camera-to-world pose, intrinsics."""

    id: str
    rgb: NDArray[np.uint8]
    depth: NDArray[np.float32]
    pose: Pose
    intrinsics: Intrinsics
    meta: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_frame(cls, frame: RGBDFrame) -> Keyframe:
        if frame.pose is None:
            raise StoreError(f"keyframe {frame.frame_id} has no pose")
        return cls(
            frame.frame_id,
            frame.rgb,
            frame.depth,
            np.asarray(frame.pose, np.float64),
            frame.intrinsics,
        )

    def to_frame(self, index: int = 0) -> RGBDFrame:
        return RGBDFrame(self.rgb, self.depth, self.intrinsics, self.pose, self.id, index)

    def to_arrays(self) -> Arrays:
        return {
            "rgb": np.asarray(self.rgb, dtype=np.uint8),
            "depth": np.asarray(self.depth, dtype=np.float32),
            "pose": np.asarray(self.pose, dtype=np.float64),
        }

    @classmethod
    def from_arrays(cls, rec: dict[str, Any], arrays: Arrays, origin: str) -> Keyframe:
        try:
            intr = Intrinsics.from_dict(rec["intrinsics"])
            rgb, depth, pose = arrays["rgb"], arrays["depth"], arrays["pose"]
        except KeyError as exc:
            raise CorruptStoreError(f"{origin}: keyframe lacks {exc.args[0]!r}") from None
        if rgb.shape != (intr.height, intr.width, 3) or depth.shape != (intr.height, intr.width):
            raise CorruptStoreError(
                f"{origin}: keyframe {rec.get('id')} images do not match its intrinsics"
            )
        return cls(str(rec["id"]), rgb, depth, pose, intr, dict(rec.get("meta") or {}))
