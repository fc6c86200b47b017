"""dovsg's own scan / observation folder (documented in docs/scan-format.md).

    scan.json            index: schema, depth scale, default intrinsics, one entry per frame
    color/<id>.png|jpg   8-bit RGB
    depth/<id>.png       16-bit depth in 1/depth_scale metres, 0 = invalid
    masks/<id>.robot.png, masks/<id>.held.png   optional 8-bit masks (non-zero = masked)
    gt/                  optional simulator sidecar (instances.json, masks/<id>.png)

Per frame, ``scan.json`` may carry ``camera_to_world``, ``intrinsics`` (if not the default),
``observation_id``, ``camera_to_base`` and ``base_pose_guess`` (formats.md).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import NDArray
from PIL import Image

from dovsg.errors import DatasetError
from dovsg.fsutil import atomic_write, atomic_write_json
from dovsg.io.base import (
    DatasetReader,
    check_intrinsics,
    check_sizes,
    read_color,
    read_depth_image,
    validate_pose,
)
from dovsg.types import Intrinsics, Pose, RGBDFrame

SCHEMA = "dovsg.scan"
SCHEMA_VERSION = 1
INDEX_FILE = "scan.json"
GT_DIR = "gt"


def _read_mask(path: Path, shape: tuple[int, int]) -> NDArray[np.bool_]:
    if not path.is_file():
        raise DatasetError(path, "missing mask image")
    try:
        with Image.open(path) as im:
            mask = np.asarray(im.convert("L")) > 0
    except OSError as exc:
        raise DatasetError(path, f"cannot decode mask ({exc})") from None
    if mask.shape != shape:
        raise DatasetError(path, f"mask is {mask.shape[::-1]} but the image is {shape[::-1]}")
    return mask


class NativeScanReader(DatasetReader):
    format_name = "native"
    description = "dovsg scan / observation folder (scan.json, color/, depth/)"

    @classmethod
    def detect(cls, root: Path) -> bool:
        return (root / INDEX_FILE).is_file()

    def __init__(self, root: str | Path) -> None:
        super().__init__(root)
        path = self.root / INDEX_FILE
        try:
            index = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError) as exc:
            raise DatasetError(path, f"cannot read ({exc})") from None
        except json.JSONDecodeError as exc:
            raise DatasetError(path, f"invalid JSON ({exc})") from None
        if not isinstance(index, dict) or index.get("schema") != SCHEMA:
            raise DatasetError(path, f"not a dovsg scan index (schema must be {SCHEMA!r})")
        version = index.get("version")
        if not isinstance(version, int) or version > SCHEMA_VERSION:
            raise DatasetError(
                path, f"scan version {version!r} is newer than this dovsg reads ({SCHEMA_VERSION})"
            )
        frames = index.get("frames")
        if not isinstance(frames, list) or not frames:
            raise DatasetError(path, "lists no frames")
        self._index = index
        self._frames: list[dict[str, Any]] = frames
        self.depth_scale = float(index.get("depth_scale", 1000.0))
        self.meta: dict[str, Any] = dict(index.get("meta") or {})

    def __len__(self) -> int:
        return len(self._frames)

    def _intrinsics_of(self, entry: dict[str, Any]) -> Intrinsics:
        raw = entry.get("intrinsics") or self._index.get("intrinsics")
        if raw is None:
            raise DatasetError(self.root / INDEX_FILE, f"intrinsics missing for {entry.get('id')}")
        try:
            return Intrinsics.from_dict(raw)
        except (KeyError, TypeError, ValueError) as exc:
            raise DatasetError(self.root / INDEX_FILE, f"invalid intrinsics ({exc})") from None

    @cached_property
    def intrinsics(self) -> Intrinsics:
        return self._intrinsics_of(self._frames[0])

    @cached_property
    def has_poses(self) -> bool:
        return all(f.get("camera_to_world") is not None for f in self._frames)

    @property
    def frame_ids(self) -> list[str]:
        return [str(f["id"]) for f in self._frames]

    def _pose(self, entry: dict[str, Any], key: str) -> Pose | None:
        value = entry.get(key)
        if value is None:
            return None
        where = self.root / INDEX_FILE
        try:
            m = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise DatasetError(where, f"{key} of frame {entry.get('id')} is not numeric") from None
        return validate_pose(m, where, f"{key} of frame {entry.get('id')}")

    def frame(self, index: int) -> RGBDFrame:
        self._check_index(index)
        e = self._frames[index]
        try:
            fid = str(e["id"])
            color_path = self.root / e["color"]
            depth_path = self.root / e["depth"]
        except (KeyError, TypeError):
            raise DatasetError(
                self.root / INDEX_FILE, f"frame {index} lacks id/color/depth"
            ) from None
        rgb = read_color(color_path)
        depth = read_depth_image(depth_path, self.depth_scale)
        check_sizes(color_path, rgb, depth)
        intr = self._intrinsics_of(e)
        check_intrinsics(self.root / INDEX_FILE, intr, depth.shape[1], depth.shape[0])
        masks = {}
        for kind in ("robot_mask", "held_mask"):
            if e.get(kind):
                masks[kind] = _read_mask(self.root / e[kind], depth.shape)
        return RGBDFrame(
            rgb,
            depth,
            intr,
            self._pose(e, "camera_to_world"),
            frame_id=fid,
            index=index,
            timestamp=None if e.get("timestamp") is None else float(e["timestamp"]),
            observation_id=e.get("observation_id"),
            camera_to_base=self._pose(e, "camera_to_base"),
            base_pose_guess=self._pose(e, "base_pose_guess"),
            robot_mask=masks.get("robot_mask"),
            held_mask=masks.get("held_mask"),
        )

    # ---- ground-truth sidecar (only the oracle back end and metrics may call these) ----
    @property
    def has_ground_truth(self) -> bool:
        return (self.root / GT_DIR / "instances.json").is_file()

    @cached_property
    def gt_instances(self) -> dict[int, dict[str, Any]]:
        """Instance id (pixel value in the gt masks) -> record with at least ``label``."""
        path = self.root / GT_DIR / "instances.json"
        if not path.is_file():
            raise DatasetError(path, "no ground-truth sidecar in this scan")
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            return {int(k): v for k, v in data["instances"].items()}
        except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
            raise DatasetError(path, f"invalid ground-truth instances ({exc})") from None

    def gt_instance_mask(self, index: int) -> NDArray[np.int32]:
        self._check_index(index)
        path = self.root / GT_DIR / "masks" / f"{self._frames[index]['id']}.png"
        if not path.is_file():
            raise DatasetError(path, "missing ground-truth instance mask")
        with Image.open(path) as im:
            return np.asarray(im).astype(np.int32)


@dataclass
class NativeScanWriter:
    """Writes a native scan folder; ``scan.json`` is written atomically on :meth:`close`.

    Use as a context manager; frames are written as they are added, the index last, so a
    crashed writer leaves no folder that claims to be complete.
    """

    root: Path
    depth_scale: float = 1000.0
    color_format: str = "png"
    meta: dict[str, Any] = field(default_factory=dict)
    _entries: list[dict[str, Any]] = field(default_factory=list, init=False)
    _default_intrinsics: Intrinsics | None = field(default=None, init=False)
    _gt_instances: dict[int, dict[str, Any]] = field(default_factory=dict, init=False)

    def __post_init__(self) -> None:
        self.root = Path(self.root)
        if self.color_format not in {"png", "jpg"}:
            raise ValueError("color_format must be 'png' or 'jpg'")
        for sub in ("color", "depth"):
            (self.root / sub).mkdir(parents=True, exist_ok=True)

    def __enter__(self) -> NativeScanWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()

    def add(self, frame: RGBDFrame, gt_mask: NDArray[np.integer[Any]] | None = None) -> None:
        fid = frame.frame_id or f"{len(self._entries):06d}"
        if any(e["id"] == fid for e in self._entries):
            raise ValueError(f"duplicate frame id {fid!r}")
        color_rel = f"color/{fid}.{self.color_format}"
        depth_rel = f"depth/{fid}.png"
        _save_image(self.root / color_rel, frame.rgb, self.color_format)
        mm = np.round(np.nan_to_num(frame.depth, nan=0.0) * self.depth_scale)
        _save_image(self.root / depth_rel, np.clip(mm, 0, 65535).astype(np.uint16), "png")
        entry: dict[str, Any] = {"id": fid, "color": color_rel, "depth": depth_rel}
        if self._default_intrinsics is None:
            self._default_intrinsics = frame.intrinsics
        elif frame.intrinsics != self._default_intrinsics:
            entry["intrinsics"] = frame.intrinsics.to_dict()
        for key, value in (
            ("timestamp", frame.timestamp),
            ("observation_id", frame.observation_id),
        ):
            if value is not None:
                entry[key] = value
        for key, pose in (
            ("camera_to_world", frame.pose),
            ("camera_to_base", frame.camera_to_base),
            ("base_pose_guess", frame.base_pose_guess),
        ):
            entry[key] = None if pose is None else np.asarray(pose, dtype=float).tolist()
        for key, mask in (("robot_mask", frame.robot_mask), ("held_mask", frame.held_mask)):
            if mask is not None:
                rel = f"masks/{fid}.{key.split('_')[0]}.png"
                _save_image(self.root / rel, mask.astype(np.uint8) * 255, "png")
                entry[key] = rel
        if gt_mask is not None:
            if gt_mask.shape != frame.depth.shape:
                raise ValueError("ground-truth mask must match the image size")
            if gt_mask.max(initial=0) > 65535 or gt_mask.min(initial=0) < 0:
                raise ValueError("ground-truth instance ids must fit in uint16")
            _save_image(
                self.root / GT_DIR / "masks" / f"{fid}.png", gt_mask.astype(np.uint16), "png"
            )
        self._entries.append(entry)

    def set_gt_instances(self, instances: dict[int, dict[str, Any]]) -> None:
        """Instance id -> record (``label`` at least, e.g. ``{"id": "body:7", "label": "mug"}``)."""
        self._gt_instances = dict(instances)

    def close(self) -> Path:
        if not self._entries:
            raise ValueError(f"{self.root}: no frames were added")
        if self._gt_instances:
            atomic_write_json(
                self.root / GT_DIR / "instances.json",
                {"instances": {str(k): v for k, v in sorted(self._gt_instances.items())}},
            )
        assert self._default_intrinsics is not None
        index = {
            "schema": SCHEMA,
            "version": SCHEMA_VERSION,
            "depth_scale": self.depth_scale,
            "intrinsics": self._default_intrinsics.to_dict(),
            "meta": self.meta,
            "frames": self._entries,
        }
        return atomic_write_json(self.root / INDEX_FILE, index, indent=1)


def _save_image(path: Path, array: NDArray[Any], fmt: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    image = Image.fromarray(array)
    pil_format = "JPEG" if fmt == "jpg" else "PNG"
    kwargs: dict[str, Any] = {"quality": 95} if fmt == "jpg" else {"compress_level": 1}
    atomic_write(path, lambda fh: image.save(fh, format=pil_format, **kwargs))


def write_scan(
    root: str | Path, frames: list[RGBDFrame], meta: dict[str, Any] | None = None
) -> Path:
    """Write ``frames`` as a native scan folder and return the index path."""
    with NativeScanWriter(Path(root), meta=dict(meta or {})) as writer:
        for f in frames:
            writer.add(f)
    return Path(root) / INDEX_FILE
