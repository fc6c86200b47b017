"""The relocalisation memory: keyframes with everything a query needs, computed once at mapping.

Per keyframe: its pose and intrinsics, a global descriptor for retrieval, RootSIFT keypoints with
their world points (from the keyframe's depth), and its coloured point cloud voxelised at every
ICP scale with normals. All of it lives in flat numpy arrays (per-keyframe slices through offset
tables) so that the memory store can save it as plain arrays plus JSON metadata: no pickles.
The arrays are read-only; relocalisation never changes the memory.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import RelocConfig
from dovsg.errors import DovsgError
from dovsg.geometry.camera import backproject
from dovsg.slam.reloc.features import (
    extract_sift,
    global_descriptor,
    lift_to_3d,
    train_vocabulary,
    vlad,
)
from dovsg.types import Intrinsics, Pose, RGBDFrame

FORMAT_VERSION = 1
CLOUD_FIELDS = ("xyz", "rgb", "normals")


class KeyframeDatabaseError(DovsgError):
    """A keyframe that cannot enter the memory, or saved arrays that do not form one."""


@dataclass(frozen=True)
class KeyframeCloud:
    xyz: NDArray[np.float32]
    rgb: NDArray[np.float32]  # [0, 1]
    normals: NDArray[np.float32]


def _offsets(counts: Sequence[int]) -> NDArray[np.int64]:
    return np.concatenate([[0], np.cumsum(np.asarray(counts, dtype=np.int64))]).astype(np.int64)


def keyframe_cloud(frame: RGBDFrame, voxel: float, cfg: RelocConfig) -> KeyframeCloud:
    """World points of one frame at one voxel size, normals oriented towards its camera."""
    import open3d as o3d

    assert frame.pose is not None
    depth = np.where(frame.depth <= cfg.depth_max_m, frame.depth, 0)
    pts, flat = backproject(depth, frame.intrinsics, mask=~frame.excluded_mask, pose=frame.pose)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    pcd.colors = o3d.utility.Vector3dVector(frame.rgb.reshape(-1, 3)[flat] / 255.0)
    pcd = pcd.voxel_down_sample(voxel)
    pcd.estimate_normals(
        o3d.geometry.KDTreeSearchParamHybrid(
            radius=cfg.icp_normal_radius_factor * voxel, max_nn=cfg.icp_normal_max_nn
        )
    )
    pcd.orient_normals_towards_camera_location(frame.pose[:3, 3])
    return KeyframeCloud(
        np.asarray(pcd.points, dtype=np.float32),
        np.asarray(pcd.colors, dtype=np.float32),
        np.asarray(pcd.normals, dtype=np.float32),
    )


class KeyframeDatabase:
    """Immutable set of keyframes; build with :meth:`build`, save with :meth:`to_arrays`."""

    def __init__(self, arrays: dict[str, NDArray[Any]], meta: dict[str, Any]) -> None:
        self._check(arrays, meta)
        self._a = {k: np.array(v, copy=True) for k, v in arrays.items()}
        for v in self._a.values():
            v.setflags(write=False)
        self._meta: dict[str, Any] = {
            "version": FORMAT_VERSION,
            "ids": [str(i) for i in meta["ids"]],
            "voxel_sizes_m": [float(s) for s in meta["voxel_sizes_m"]],
            "thumbnail_size": [int(s) for s in meta["thumbnail_size"]],
            "descriptor": "rootsift",
        }

    # ---- construction -----------------------------------------------------------------
    @classmethod
    def build(cls, frames: Iterable[RGBDFrame], cfg: RelocConfig) -> KeyframeDatabase:
        """Compute every keyframe's features; frames must carry their (world) poses."""
        size = (int(cfg.global_thumbnail_size[0]), int(cfg.global_thumbnail_size[1]))
        voxels = [float(v) for v in cfg.icp_voxel_sizes_m]
        ids: list[str] = []
        poses, intr_rows, glob = [], [], []
        kp_uv, kp_desc, kp_xyz, kp_counts = [], [], [], []
        all_desc = []  # every keypoint, with or without depth, feeds the VLAD vocabulary
        clouds: list[list[KeyframeCloud]] = [[] for _ in voxels]
        for frame in frames:
            if frame.pose is None:
                raise KeyframeDatabaseError(f"keyframe {frame.frame_id}: no pose")
            if not np.any(frame.valid_depth):
                raise KeyframeDatabaseError(f"keyframe {frame.frame_id}: no valid depth")
            ids.append(str(frame.frame_id))
            poses.append(np.asarray(frame.pose, dtype=np.float64))
            i = frame.intrinsics
            intr_rows.append([i.fx, i.fy, i.cx, i.cy, i.width, i.height])
            glob.append(global_descriptor(frame.rgb, size))
            feats = extract_sift(frame.rgb, cfg)
            all_desc.append(feats.desc)
            xyz, ok = lift_to_3d(feats.uv, frame.depth, i, frame.pose, cfg)
            ok &= ~frame.excluded_mask.reshape(-1)[
                np.clip(np.rint(feats.uv[:, 1]).astype(np.int64), 0, i.height - 1) * i.width
                + np.clip(np.rint(feats.uv[:, 0]).astype(np.int64), 0, i.width - 1)
            ]
            kp_uv.append(feats.uv[ok])
            kp_desc.append(feats.desc[ok])
            kp_xyz.append(xyz[ok].astype(np.float32))
            kp_counts.append(int(ok.sum()))
            for s, voxel in enumerate(voxels):
                clouds[s].append(keyframe_cloud(frame, voxel, cfg))
        if not ids:
            raise KeyframeDatabaseError("no keyframes given")
        vocabulary = train_vocabulary(np.concatenate(all_desc), int(cfg.vlad_words))
        arrays: dict[str, NDArray[Any]] = {
            "poses": np.stack(poses),
            "intrinsics": np.asarray(intr_rows, dtype=np.float64),
            "global": np.stack(glob).astype(np.float32),
            "vocabulary": vocabulary,
            "vlad": np.stack([vlad(d, vocabulary) for d in all_desc]),
            "kp_offsets": _offsets(kp_counts),
            "kp_uv": np.concatenate(kp_uv).astype(np.float32),
            "kp_desc": np.concatenate(kp_desc).astype(np.float32),
            "kp_xyz": np.concatenate(kp_xyz).astype(np.float32),
        }
        for s, per_frame in enumerate(clouds):
            arrays[f"cloud{s}_offsets"] = _offsets([len(c.xyz) for c in per_frame])
            for name in CLOUD_FIELDS:
                arrays[f"cloud{s}_{name}"] = np.concatenate([getattr(c, name) for c in per_frame])
        meta = {"ids": ids, "voxel_sizes_m": voxels, "thumbnail_size": list(size)}
        return cls(arrays, meta)

    # ---- persistence contract ---------------------------------------------------------
    def to_arrays(self) -> tuple[dict[str, NDArray[Any]], dict[str, Any]]:
        """Plain arrays and JSON-able metadata (copies) that :meth:`from_arrays` restores."""
        return {k: v.copy() for k, v in self._a.items()}, {
            k: list(v) if isinstance(v, list) else v for k, v in self._meta.items()
        }

    @classmethod
    def from_arrays(cls, arrays: dict[str, NDArray[Any]], meta: dict[str, Any]) -> KeyframeDatabase:
        return cls(arrays, meta)

    @staticmethod
    def _check(arrays: dict[str, NDArray[Any]], meta: dict[str, Any]) -> None:
        for key in ("ids", "voxel_sizes_m", "thumbnail_size"):
            if key not in meta:
                raise KeyframeDatabaseError(f"keyframe metadata lacks {key!r}")
        if int(meta.get("version", FORMAT_VERSION)) != FORMAT_VERSION:
            raise KeyframeDatabaseError(f"keyframe format version {meta['version']} unsupported")
        n = len(meta["ids"])
        need = ["poses", "intrinsics", "global", "vocabulary", "vlad"]
        need += ["kp_offsets", "kp_uv", "kp_desc", "kp_xyz"]
        for s in range(len(meta["voxel_sizes_m"])):
            need += [f"cloud{s}_offsets"] + [f"cloud{s}_{f}" for f in CLOUD_FIELDS]
        missing = [k for k in need if k not in arrays]
        if missing:
            raise KeyframeDatabaseError(f"keyframe arrays missing {missing}")
        if (
            arrays["poses"].shape != (n, 4, 4)
            or not len(arrays["global"]) == len(arrays["vlad"]) == n
        ):
            raise KeyframeDatabaseError(f"keyframe arrays do not hold {n} keyframes")
        for prefix, rows in [("kp", "kp_uv")] + [
            (f"cloud{s}", f"cloud{s}_xyz") for s in range(len(meta["voxel_sizes_m"]))
        ]:
            off = arrays[f"{prefix}_offsets"]
            if off.shape != (n + 1,) or off[0] != 0 or off[-1] != len(arrays[rows]):
                raise KeyframeDatabaseError(f"{prefix}_offsets do not match {rows}")

    # ---- access -----------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self._meta["ids"])

    @property
    def ids(self) -> list[str]:
        return list(self._meta["ids"])

    @property
    def voxel_sizes_m(self) -> list[float]:
        return list(self._meta["voxel_sizes_m"])

    @property
    def thumbnail_size(self) -> tuple[int, int]:
        w, h = self._meta["thumbnail_size"]
        return int(w), int(h)

    @property
    def poses(self) -> NDArray[np.float64]:
        return self._a["poses"]

    @property
    def global_descriptors(self) -> NDArray[np.float32]:
        """(K, w*h) unit-norm thumbnails."""
        return self._a["global"]

    @property
    def vlad_descriptors(self) -> NDArray[np.float32]:
        """(K, words*128) unit-norm VLAD vectors."""
        return self._a["vlad"]

    @property
    def vocabulary(self) -> NDArray[np.float32]:
        return self._a["vocabulary"]

    def intrinsics(self, k: int) -> Intrinsics:
        fx, fy, cx, cy, w, h = self._a["intrinsics"][k]
        return Intrinsics(float(fx), float(fy), float(cx), float(cy), int(w), int(h))

    def pose(self, k: int) -> Pose:
        return np.array(self._a["poses"][k])

    def keypoints(self, k: int) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[Any]]:
        """(uv, descriptors, world points) of keyframe ``k``."""
        lo, hi = self._a["kp_offsets"][k], self._a["kp_offsets"][k + 1]
        return self._a["kp_uv"][lo:hi], self._a["kp_desc"][lo:hi], self._a["kp_xyz"][lo:hi]

    def cloud(self, keyframes: Sequence[int], scale: int) -> KeyframeCloud:
        """The union of the given keyframes' clouds at ICP scale index ``scale``."""
        off = self._a[f"cloud{scale}_offsets"]
        parts = {
            name: [self._a[f"cloud{scale}_{name}"][off[k] : off[k + 1]] for k in keyframes]
            for name in CLOUD_FIELDS
        }
        return KeyframeCloud(*(np.concatenate(parts[name]) for name in CLOUD_FIELDS))

    def nbytes(self) -> int:
        return int(sum(v.nbytes for v in self._a.values()))
