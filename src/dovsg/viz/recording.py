"""A rerun recording (``.rrd``) of a run: the scan's frames, the objects and the scene graph
of every memory version, and the robot's path.

Timelines: ``frame`` (the scan: camera pose, pinhole, colour and depth) and ``version`` (the
memory: one point cloud per object under ``world/objects/<id>``, cleared when an object leaves
the memory; the graph as 3-D lines between centroids under ``world/graph`` and as a node-link
graph under ``graph``). The path and the observation stops are static. ``rerun-sdk`` (extra
``viz``) is imported only here, when a recording is written.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.errors import DovsgError
from dovsg.graph.scene_graph import SceneGraph
from dovsg.mapping.objects import MapObject
from dovsg.memory.export import object_colour
from dovsg.types import FLOOR_ID, RGBDFrame

RELATION_RGB = {"on": (31, 119, 180), "belong": (44, 160, 44), "inside": (255, 127, 14)}
HIGHLIGHT_RGB = (230, 30, 30)


class RerunMissing(DovsgError):
    """rerun-sdk is not installed."""


def import_rerun() -> Any:
    try:
        import rerun as rr
    except ImportError:
        raise RerunMissing(
            "the .rrd recording needs rerun-sdk: pip install 'dovsg[viz]' "
            "(or pip install rerun-sdk); every other output was written"
        ) from None
    return rr


@dataclass
class VersionView:
    """One memory version as the recording shows it."""

    version: int
    objects: Sequence[MapObject]
    graph: SceneGraph
    highlight: set[str] = field(default_factory=set)


def write_recording(
    out: str | Path,
    frames: Sequence[RGBDFrame],
    versions: Sequence[VersionView],
    *,
    path_xyz: NDArray[np.float64] | None = None,
    stops_xyz: NDArray[np.float64] | None = None,
    application_id: str = "dovsg",
    jpeg_quality: int = 80,
) -> Path:
    """Write ``out`` (.rrd). ``frames`` must be posed; raises :class:`RerunMissing`."""
    rr = import_rerun()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    rec = rr.RecordingStream(application_id=application_id)
    rec.save(str(tmp))
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    for i, frame in enumerate(frames):
        _log_frame(rr, rec, i, frame, jpeg_quality)
    shown: set[str] = set()
    for view in versions:
        rec.set_time("version", sequence=view.version)
        shown = _log_version(rr, rec, view, shown)
    if path_xyz is not None and len(path_xyz) >= 2:
        rec.log(
            "world/robot/path",
            rr.LineStrips3D([np.asarray(path_xyz, dtype=np.float32)], colors=[(0, 0, 0)]),
            static=True,
        )
    if stops_xyz is not None and len(stops_xyz):
        rec.log(
            "world/robot/stops",
            rr.Points3D(np.asarray(stops_xyz, dtype=np.float32), radii=0.05, colors=[(0, 0, 0)]),
            static=True,
        )
    rec.flush()
    rec.disconnect()
    tmp.replace(out)
    return out


def _log_frame(rr: Any, rec: Any, i: int, frame: RGBDFrame, jpeg_quality: int) -> None:
    if frame.pose is None:
        raise ValueError(f"frame {frame.frame_id}: the recording needs posed frames")
    k = frame.intrinsics
    pose = np.asarray(frame.pose, dtype=np.float64)
    rec.set_time("frame", sequence=i)
    rec.log("world/camera", rr.Transform3D(translation=pose[:3, 3], mat3x3=pose[:3, :3]))
    rec.log(
        "world/camera/image",
        rr.Pinhole(
            focal_length=(k.fx, k.fy),
            principal_point=(k.cx, k.cy),
            width=k.width,
            height=k.height,
            camera_xyz=rr.ViewCoordinates.RDF,
        ),
    )
    rec.log("world/camera/image/rgb", rr.Image(frame.rgb).compress(jpeg_quality=jpeg_quality))
    depth_mm = np.clip(np.nan_to_num(frame.depth) * 1000.0, 0, 65535).astype(np.uint16)
    rec.log("world/camera/image/depth", rr.DepthImage(depth_mm, meter=1000.0))


def _log_version(rr: Any, rec: Any, view: VersionView, shown: set[str]) -> set[str]:
    now = {o.id for o in view.objects}
    for gone in sorted(shown - now):
        rec.log(f"world/objects/{gone}", rr.Clear(recursive=True))
    centroids: dict[str, NDArray[np.float64]] = {}
    for obj in view.objects:
        pts = obj.voxels.centres()
        if not len(pts):
            continue
        centroids[obj.id] = obj.centroid()
        colour = HIGHLIGHT_RGB if obj.id in view.highlight else tuple(object_colour(obj.id))
        rec.log(
            f"world/objects/{obj.id}",
            rr.Points3D(pts.astype(np.float32), colors=[colour], radii=float(obj.voxels.size) / 2),
            rr.AnyValues(label=obj.label, changed=obj.id in view.highlight),
        )
    strips, colours = graph_segments(view.graph, centroids)
    rec.log("world/graph", rr.LineStrips3D(strips, colors=colours))
    nodes = [n for n in view.graph.nodes if n == FLOOR_ID or n in centroids]
    rec.log(
        "graph",
        rr.GraphNodes(
            node_ids=nodes,
            labels=[view.graph.nodes[n].label for n in nodes],
            colors=[HIGHLIGHT_RGB if n in view.highlight else (120, 120, 120) for n in nodes],
        ),
        rr.GraphEdges(
            edges=[(e.parent, child) for child, e in view.graph.edges.items() if child in nodes],
            graph_type="directed",
        ),
    )
    return now


def graph_segments(
    graph: SceneGraph, centroids: dict[str, NDArray[np.float64]]
) -> tuple[list[NDArray[np.float32]], list[tuple[int, int, int]]]:
    """One 3-D segment per edge, child centroid to parent centroid (the floor: straight down
    to z = 0), coloured by relation."""
    strips, colours = [], []
    for child, edge in graph.edges.items():
        if child not in centroids:
            continue
        a = centroids[child]
        if edge.parent == FLOOR_ID:
            b = np.array([a[0], a[1], 0.0])
        elif edge.parent in centroids:
            b = centroids[edge.parent]
        else:
            continue
        strips.append(np.stack([a, b]).astype(np.float32))
        colours.append(RELATION_RGB.get(edge.relation.value, (128, 128, 128)))
    return strips, colours


def entity_paths(objects: Iterable[MapObject]) -> list[str]:
    return [f"world/objects/{o.id}" for o in objects]


__all__ = [
    "RerunMissing",
    "VersionView",
    "entity_paths",
    "graph_segments",
    "import_rerun",
    "write_recording",
]
