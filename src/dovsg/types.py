"""Core records shared by every part of dovsg.

Conventions: lengths in metres, camera axes as in OpenCV (x right, y down, z forward),
poses are 4x4 camera-to-world matrices. Depth is float32 metres with 0 meaning "no depth".
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.floating[Any]]
Pose = NDArray[np.float64]
"""A 4x4 rigid transform (camera-to-world unless a name says otherwise)."""


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of one camera at one resolution."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        values = (self.fx, self.fy, self.cx, self.cy)
        if not all(np.isfinite(v) for v in values):
            raise ValueError(f"intrinsics must be finite, got {values}")
        if self.fx <= 0 or self.fy <= 0:
            raise ValueError(f"focal lengths must be positive, got fx={self.fx}, fy={self.fy}")
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"image size must be positive, got {self.width}x{self.height}")

    @property
    def matrix(self) -> NDArray[np.float64]:
        """The 3x3 calibration matrix K."""
        return np.array(
            [[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]], dtype=np.float64
        )

    @classmethod
    def from_matrix(cls, k: NDArray[Any], width: int, height: int) -> Intrinsics:
        k = np.asarray(k, dtype=np.float64)
        return cls(float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2]), width, height)

    def scaled(self, width: int, height: int) -> Intrinsics:
        """The same camera resampled to another resolution."""
        sx, sy = width / self.width, height / self.height
        # pixel centres: x' + 0.5 = (x + 0.5) * s
        return Intrinsics(
            self.fx * sx,
            self.fy * sy,
            (self.cx + 0.5) * sx - 0.5,
            (self.cy + 0.5) * sy - 0.5,
            width,
            height,
        )

    def to_dict(self) -> dict[str, float | int]:
        return {
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "width": self.width,
            "height": self.height,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Intrinsics:
        return cls(
            float(d["fx"]),
            float(d["fy"]),
            float(d["cx"]),
            float(d["cy"]),
            int(d["width"]),
            int(d["height"]),
        )


@dataclass
class RGBDFrame:
    """One registered colour + depth view.

    ``rgb`` is HxWx3 uint8, ``depth`` HxW float32 metres (0 = invalid), both at the
    resolution of ``intrinsics``. ``pose`` is camera-to-world or None when unknown.
    The optional fields carry the observation-folder extras (see docs/scan-format.md).
    """

    rgb: NDArray[np.uint8]
    depth: NDArray[np.float32]
    intrinsics: Intrinsics
    pose: Pose | None
    frame_id: str
    index: int
    timestamp: float | None = None
    observation_id: str | None = None
    camera_to_base: Pose | None = None
    base_pose_guess: Pose | None = None
    robot_mask: NDArray[np.bool_] | None = None
    held_mask: NDArray[np.bool_] | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        h, w = self.depth.shape[:2]
        if self.rgb.shape != (h, w, 3):
            raise ValueError(f"rgb shape {self.rgb.shape} does not match depth shape {(h, w)}")
        if (w, h) != (self.intrinsics.width, self.intrinsics.height):
            raise ValueError(
                f"image size {w}x{h} does not match intrinsics "
                f"{self.intrinsics.width}x{self.intrinsics.height}"
            )
        for name in ("robot_mask", "held_mask"):
            mask = getattr(self, name)
            if mask is not None and mask.shape != (h, w):
                raise ValueError(f"{name} shape {mask.shape} does not match image {(h, w)}")

    @property
    def height(self) -> int:
        return int(self.depth.shape[0])

    @property
    def width(self) -> int:
        return int(self.depth.shape[1])

    @property
    def valid_depth(self) -> NDArray[np.bool_]:
        return np.isfinite(self.depth) & (self.depth > 0)

    @property
    def excluded_mask(self) -> NDArray[np.bool_]:
        """Pixels mapping must ignore: the robot's body and whatever it holds."""
        out = np.zeros((self.height, self.width), dtype=bool)
        if self.robot_mask is not None:
            out |= self.robot_mask
        if self.held_mask is not None:
            out |= self.held_mask
        return out

    def with_pose(self, pose: Pose | None) -> RGBDFrame:
        return replace(self, pose=None if pose is None else np.asarray(pose, dtype=np.float64))


class Relation(StrEnum):
    """The three scene-graph relations (formats.md)."""

    ON = "on"
    BELONG = "belong"
    INSIDE = "inside"


FLOOR_ID = "floor"
"""Id of the virtual root node of every scene graph."""


@dataclass(frozen=True)
class Edge:
    """A typed child -> parent edge of the scene graph, with provenance."""

    child: str
    parent: str
    relation: Relation
    rule: str = ""
    version: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {
            "child": self.child,
            "parent": self.parent,
            "relation": self.relation.value,
            "provenance": {"rule": self.rule, "version": self.version},
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Edge:
        prov = d.get("provenance") or {}
        return cls(
            str(d["child"]),
            str(d["parent"]),
            Relation(d["relation"]),
            str(prov.get("rule", "")),
            int(prov.get("version", 0)),
        )
