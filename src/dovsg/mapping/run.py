"""Map a whole scan: poses (given or tracked), floor alignment, perception, the mapper.

:func:`build_perception` turns a back-end name into a per-frame callable; :func:`map_scan`
runs everything and reports counts and times. Heavy back ends are imported only when chosen.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import Config
from dovsg.errors import DovsgError
from dovsg.geometry.camera import frame_points
from dovsg.io.base import DatasetReader
from dovsg.mapping.mapper import FinalReport, Mapper
from dovsg.mapping.objects import ObjectMap
from dovsg.perception.base import Detection
from dovsg.types import RGBDFrame

log = logging.getLogger(__name__)

FramePerception = Callable[[RGBDFrame], list[Detection]]
PERCEPTION_BACKENDS = ("oracle", "geometric", "transformers")


class MappingRunError(DovsgError):
    """A scan that cannot be mapped as asked (no ground truth for the oracle, no poses...)."""


def build_perception(name: str, reader: DatasetReader, cfg: Config) -> FramePerception:
    """The per-frame detector for back end ``name`` (see :data:`PERCEPTION_BACKENDS`)."""
    if name == "oracle":
        from dovsg.perception.oracle import OraclePerception
        from dovsg.perception.text import build_text_encoder

        if not getattr(reader, "has_ground_truth", False):
            raise MappingRunError(
                f"{reader.root}: the oracle back end needs a simulator scan with a gt/ sidecar; "
                "use --perception geometric or transformers for real scans"
            )
        return OraclePerception.from_reader(
            reader, cfg.perception, build_text_encoder(cfg.perception)
        ).frame
    if name == "geometric":
        from dovsg.perception.geometric import GeometricSegmenter
        from dovsg.perception.text import build_text_encoder

        return GeometricSegmenter(cfg, build_text_encoder(cfg.perception)).frame
    if name == "transformers":
        from dovsg.perception.registry import build_pipeline

        pipe = build_pipeline(cfg)
        return lambda frame: pipe(frame.rgb, frame.excluded_mask)
    raise MappingRunError(
        f"unknown perception back end {name!r} (known: {', '.join(PERCEPTION_BACKENDS)})"
    )


def floor_transform_of(frames: Sequence[RGBDFrame], cfg: Config) -> NDArray[np.float64] | None:
    """World -> floor-aligned transform from a subsample of the frames (None if no floor)."""
    from dovsg.geometry.floor import FloorNotFoundError, find_floor

    posed = [f for f in frames if f.pose is not None]
    if not posed:
        return None
    step = max(1, len(posed) // 30)
    pts = [
        frame_points(f.depth, f.intrinsics, f.pose, cfg.scan.depth_min_m, 6.0, stride=8)[0]
        for f in posed[::step]
    ]
    poses = np.stack([np.asarray(f.pose) for f in posed])
    try:
        return find_floor(np.concatenate(pts), poses, cfg.floor).transform
    except FloorNotFoundError as exc:
        log.warning("no floor alignment (%s); mapping in the scan's own world frame", exc)
        return None


@dataclass
class MapRun:
    object_map: ObjectMap
    final: FinalReport
    frames: int
    detections: int
    warnings: Counter[str]
    skipped: Counter[str]
    floor_transform: NDArray[np.float64] | None
    seconds: dict[str, float] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        labels = Counter(o.label for o in self.object_map)
        return {
            "frames": self.frames,
            "detections": self.detections,
            "objects": len(self.object_map),
            "labels": dict(sorted(labels.items())),
            "merges": self.final.merges,
            "removed": len(self.final.removed),
            "warnings": dict(self.warnings),
            "skipped": dict(self.skipped),
            "floor_aligned": self.floor_transform is not None,
            "seconds": self.seconds,
        }


def load_frames(
    reader: DatasetReader, indices: Sequence[int], cfg: Config, floor: str = "auto"
) -> tuple[list[RGBDFrame], NDArray[np.float64] | None]:
    """Read frames, estimate poses when the scan has none, align the floor.

    ``floor``: ``auto`` (align unless the scan says it is floor-aligned, as simulator scans
    are), ``always`` or ``never``.
    """
    frames = [reader.frame(i) for i in indices]
    if not frames:
        raise MappingRunError(f"{reader.root}: the frame selection is empty")
    if any(f.pose is None for f in frames):
        from dovsg.slam.tracker import track

        log.info("no poses in the scan: tracking %d frames", len(frames))
        traj = track(frames, cfg.odometry)
        frames = [f.with_pose(p) for f, p in zip(frames, traj.poses, strict=True)]
    meta = getattr(reader, "meta", {}) or {}
    aligned = bool(meta.get("floor_aligned")) or meta.get("source") == "dovsg.sim"
    transform = None
    if floor == "always" or (floor == "auto" and not aligned):
        # the floor from frames spread over the whole scan, not only the selection: a short
        # selection may see no floor (a table top would win)
        n = len(reader)
        spread = list(range(0, n, max(1, n // 30)))
        sample = frames if len(spread) <= len(frames) else [reader.frame(i) for i in spread]
        if any(f.pose is None for f in sample):
            sample = frames
        transform = floor_transform_of(sample, cfg)
        if transform is not None:
            frames = [f.with_pose(transform @ np.asarray(f.pose)) for f in frames]
    elif floor not in {"auto", "never"}:
        raise MappingRunError(f"floor must be auto, always or never, got {floor!r}")
    return frames, transform


def map_frames(
    frames: Sequence[RGBDFrame],
    perceive: FramePerception,
    cfg: Config,
    progress: Callable[[int], None] | None = None,
    min_detections: int | None = None,
) -> tuple[Mapper, ObjectMap, FinalReport, dict[str, float], int]:
    mapper = Mapper(cfg, expected_frames=len(frames))
    t_perc = t_map = 0.0
    n_det = 0
    for k, frame in enumerate(frames):
        t0 = time.perf_counter()
        dets = perceive(frame)
        t1 = time.perf_counter()
        mapper.integrate(frame, dets)
        t2 = time.perf_counter()
        t_perc += t1 - t0
        t_map += t2 - t1
        n_det += len(dets)
        if progress is not None:
            progress(k + 1)
    t0 = time.perf_counter()
    omap, final = mapper.finalize(min_detections)
    t_fin = time.perf_counter() - t0
    seconds = {"perception": t_perc, "mapping": t_map, "finalize": t_fin}
    return mapper, omap, final, seconds, n_det


def map_scan(
    reader: DatasetReader,
    cfg: Config,
    perception: str,
    indices: Sequence[int],
    floor: str = "auto",
    progress: Callable[[int], None] | None = None,
) -> MapRun:
    """Everything ``dovsg map`` does except writing."""
    perceive = build_perception(perception, reader, cfg)
    frames, transform = load_frames(reader, indices, cfg, floor)
    mapper, omap, final, seconds, n_det = map_frames(frames, perceive, cfg, progress)
    return MapRun(
        omap, final, len(frames), n_det, mapper.warnings, mapper.skipped, transform, seconds
    )
