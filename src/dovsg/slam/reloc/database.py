"""The relocalisation memory: keyframes with everything a query needs, computed once at mapping.

Per keyframe: its pose and intrinsics, a global descriptor for retrieval, RootSIFT keypoints with
their world points (from the keyframe's depth), and its coloured point cloud voxelised at every
ICP scale with normals. All of it lives in flat numpy arrays (per-keyframe slices through offset
tables) so that the memory store can save it as plain arrays plus JSON metadata: no pickles.
The arrays are read-only; relocalisation never changes the memory.
"""

from __future__ import annotations

import bisect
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
PER_KEYFRAME = ("poses", "intrinsics", "global", "vlad")


class KeyframeDatabaseError(DovsgError):
    """A keyframe that cannot enter the memory, or saved arrays that do not form one."""


@dataclass(frozen=True)
class KeyframeCloud:
    xyz: NDArray[np.float32]
    rgb: NDArray[np.float32]  # [0, 1]
    normals: NDArray[np.float32]


def _offsets(counts: Sequence[int]) -> NDArray[np.int64]:
    return np.concatenate([[0], np.cumsum(np.asarray(counts, dtype=np.int64))]).astype(np.int64)


def keyframe_clouds(
    frame: RGBDFrame, voxels: Sequence[float], cfg: RelocConfig
) -> list[KeyframeCloud]:
    """World points of one frame at every voxel size, normals oriented towards its camera.

    Normals are estimated once, at the finest voxel (radius ``icp_normal_radius_factor`` x
    voxel), and the coarser clouds are voxel averages of the finest one (points, colours and
    normals averaged, normals renormalised). Estimating them again at every scale from the
    full-resolution points cost three neighbour searches per keyframe and gave nearly the
    same surfaces: the ICP target is voxel-averaged the same way after its crop anyway.
    """
    import open3d as o3d

    assert frame.pose is not None
    depth = np.where(frame.depth <= cfg.depth_max_m, frame.depth, 0)
    pts, flat = backproject(depth, frame.intrinsics, mask=~frame.excluded_mask, pose=frame.pose)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    pcd.colors = o3d.utility.Vector3dVector(frame.rgb.reshape(-1, 3)[flat] / 255.0)
    finest = min(float(v) for v in voxels)
    fine = pcd.voxel_down_sample(finest)
    fine.estimate_normals(
        o3d.geometry.KDTreeSearchParamHybrid(
            radius=cfg.icp_normal_radius_factor * finest, max_nn=cfg.icp_normal_max_nn
        )
    )
    fine.orient_normals_towards_camera_location(frame.pose[:3, 3])
    out = []
    for voxel in voxels:
        cloud = fine if float(voxel) == finest else fine.voxel_down_sample(float(voxel))
        if cloud is not fine:
            cloud.normalize_normals()
        out.append(
            KeyframeCloud(
                np.asarray(cloud.points, dtype=np.float32),
                np.asarray(cloud.colors, dtype=np.float32),
                np.asarray(cloud.normals, dtype=np.float32),
            )
        )
    return out


class KeyframeDatabase:
    """Immutable set of keyframes; build with :meth:`build`, save with :meth:`to_arrays`."""

    def __init__(
        self, arrays: dict[str, NDArray[Any]], meta: dict[str, Any], *, copy: bool = True
    ) -> None:
        """``copy=False`` keeps read-only views of ``arrays`` (the caller hands them over and
        must not change them: e.g. freshly built or loaded read-only from the memory), which
        saves copying a few hundred MB per load of a large index."""
        self._check(arrays, meta)
        self._a = {
            k: np.array(v, copy=True) if copy else np.asarray(v).view() for k, v in arrays.items()
        }
        for v in self._a.values():
            v.setflags(write=False)
        self._meta: dict[str, Any] = {
            "version": FORMAT_VERSION,
            "ids": [str(i) for i in meta["ids"]],
            "voxel_sizes_m": [float(s) for s in meta["voxel_sizes_m"]],
            "thumbnail_size": [int(s) for s in meta["thumbnail_size"]],
            "descriptor": "rootsift",
        }
        # the ragged arrays (keypoints, clouds) live in segments: one for a built or loaded
        # database, one per joined part (see :meth:`joined`)
        self._segments: list[dict[str, NDArray[Any]]] = [
            {k: v for k, v in self._a.items() if k.startswith(("kp_", "cloud"))}
        ]
        self._starts: list[int] = [0]

    @classmethod
    def joined(cls, base: KeyframeDatabase, parts: Sequence[KeyframeDatabase]) -> KeyframeDatabase:
        """``base``'s keyframes followed by each part's, without copying keypoints or clouds.

        Parts must be described with ``base``'s vocabulary and voxel sizes. Only the small
        per-keyframe arrays (poses, descriptors) are concatenated; the ragged arrays stay in
        their parts, so joining an index of hundreds of MB with an update's few keyframes costs
        what the new keyframes cost, not a copy of the index.
        """
        dbs = [base, *parts]
        for part in parts:
            if part.voxel_sizes_m != base.voxel_sizes_m:
                raise KeyframeDatabaseError("a keyframe part has other ICP voxel sizes")
            if not np.array_equal(part.vocabulary, base.vocabulary):
                raise KeyframeDatabaseError("a keyframe part was described with another vocabulary")
        out = cls.__new__(cls)
        out._meta = {**base._meta, "ids": [i for db in dbs for i in db._meta["ids"]]}
        small = {
            k: np.concatenate([db._a[k].astype(base._a[k].dtype, copy=False) for db in dbs])
            for k in PER_KEYFRAME
        }
        out._a = {**small, "vocabulary": base._a["vocabulary"]}
        for v in out._a.values():
            v.setflags(write=False)
        out._segments, out._starts = [], []
        count = 0
        for db in dbs:
            for seg, start in zip(db._segments, db._starts, strict=True):
                out._segments.append(seg)
                out._starts.append(count + start)
            count += len(db)
        return out

    # ---- construction -----------------------------------------------------------------
    @classmethod
    def build(
        cls,
        frames: Iterable[RGBDFrame],
        cfg: RelocConfig,
        vocabulary: NDArray[np.float32] | None = None,
    ) -> KeyframeDatabase:
        """Compute every keyframe's features; frames must carry their (world) poses.

        The VLAD vocabulary is trained on these keyframes' descriptors unless one is given
        (new keyframes of an existing database are described with its vocabulary)."""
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
            for s, cloud in enumerate(keyframe_clouds(frame, voxels, cfg)):
                clouds[s].append(cloud)
        if not ids:
            raise KeyframeDatabaseError("no keyframes given")
        if vocabulary is None:
            vocabulary = train_vocabulary(np.concatenate(all_desc), int(cfg.vlad_words))
        arrays: dict[str, NDArray[Any]] = {
            "poses": np.stack(poses),
            "intrinsics": np.asarray(intr_rows, dtype=np.float64),
            "global": np.stack(glob).astype(np.float32),
            "vocabulary": np.array(vocabulary),  # a given one may be the caller's: copy (small)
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
        return cls(arrays, meta, copy=False)

    # ---- persistence contract ---------------------------------------------------------
    def to_arrays(self, copy: bool = True) -> tuple[dict[str, NDArray[Any]], dict[str, Any]]:
        """Plain arrays and JSON-able metadata that :meth:`from_arrays` restores: copies, or
        with ``copy=False`` the database's own read-only arrays (a joined database's ragged
        arrays are concatenated here, once)."""
        arrays = self._a if len(self._segments) == 1 else {**self._a, **self._ragged_joined()}
        return {k: v.copy() if copy else v for k, v in arrays.items()}, {
            k: list(v) if isinstance(v, list) else v for k, v in self._meta.items()
        }

    def _ragged_joined(self) -> dict[str, NDArray[Any]]:
        prefixes = [("kp", ("uv", "desc", "xyz"))]
        prefixes += [(f"cloud{s}", CLOUD_FIELDS) for s in range(len(self.voxel_sizes_m))]
        out: dict[str, NDArray[Any]] = {}
        for prefix, fields in prefixes:
            offsets = [self._segments[0][f"{prefix}_offsets"]]
            for seg in self._segments[1:]:
                offsets.append(seg[f"{prefix}_offsets"][1:] + offsets[-1][-1])
            out[f"{prefix}_offsets"] = np.concatenate(offsets)
            for name in fields:
                key = f"{prefix}_{name}"
                dtype = self._segments[0][key].dtype
                out[key] = np.concatenate(
                    [seg[key].astype(dtype, copy=False) for seg in self._segments]
                )
        return out

    @classmethod
    def from_arrays(
        cls, arrays: dict[str, NDArray[Any]], meta: dict[str, Any], *, copy: bool = True
    ) -> KeyframeDatabase:
        return cls(arrays, meta, copy=copy)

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
        seg, j = self._locate(k)
        lo, hi = seg["kp_offsets"][j], seg["kp_offsets"][j + 1]
        return seg["kp_uv"][lo:hi], seg["kp_desc"][lo:hi], seg["kp_xyz"][lo:hi]

    def cloud(self, keyframes: Sequence[int], scale: int) -> KeyframeCloud:
        """The union of the given keyframes' clouds at ICP scale index ``scale``."""
        parts: dict[str, list[NDArray[Any]]] = {name: [] for name in CLOUD_FIELDS}
        for k in keyframes:
            seg, j = self._locate(int(k))
            off = seg[f"cloud{scale}_offsets"]
            for name in CLOUD_FIELDS:
                parts[name].append(seg[f"cloud{scale}_{name}"][off[j] : off[j + 1]])
        return KeyframeCloud(*(np.concatenate(parts[name]) for name in CLOUD_FIELDS))

    def cloud_sizes(self, scale: int) -> NDArray[np.int64]:
        """(len(self),) points per keyframe in its cloud at ICP scale index ``scale``, in the
        order :meth:`cloud` concatenates them."""
        if not self._segments:
            return np.zeros(0, dtype=np.int64)
        return np.concatenate(
            [np.diff(seg[f"cloud{scale}_offsets"]).astype(np.int64) for seg in self._segments]
        )

    def _locate(self, k: int) -> tuple[dict[str, NDArray[Any]], int]:
        """The segment holding keyframe ``k`` and ``k``'s index inside it."""
        if not 0 <= k < len(self):
            raise IndexError(f"keyframe {k} of {len(self)}")
        i = bisect.bisect_right(self._starts, k) - 1
        return self._segments[i], k - self._starts[i]

    def nbytes(self) -> int:
        unique = {id(v): v for d in (self._a, *self._segments) for v in d.values()}
        return int(sum(v.nbytes for v in unique.values()))
