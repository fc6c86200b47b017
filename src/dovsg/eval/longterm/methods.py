"""The three memory strategies compared on the same trials (issue 13, item 2).

All three run the same executor (:class:`dovsg.robot.executor.Executor`) on the same robot
with the same localisation and the same live perception for grasping; only the memory differs:

- ``dovsg``: the initial memory, updated locally after every observation the executor makes
  (relocalise -> remove obsolete voxels -> perception on the new views -> fuse -> re-identify
  -> local graph update: :func:`dovsg.change.update.plan_update`).
- ``static``: the initial memory, never updated (OK-Robot's setting: a map made once, live
  perception only for grasping).
- ``rebuild``: a ConceptGraphs-style system that re-maps everything from a fresh scan after
  each change. **When it rebuilds:** once per trial, after the person's change and before task
  1 starts (the change is the only change not made by the robot itself): the room is scanned
  again along the same hand-held trajectory as the initial scan and mapped from scratch with
  the same settings; the robot's own pick/place during the tasks triggers no rebuild (a
  rebuild per robot action would cost 8 scans a trial and tell the robot nothing it does not
  know). Its update time is the mapping time of that rebuild (perception + fusion + graph +
  relocalisation database); rendering the scan is not counted (it stands for a person walking
  the room with a camera, which the paper's 27 minutes do not count either).

Localisation is shared: ``oracle`` (default) gives every method the robot's true base pose
after each observation and the update the true camera poses (the comparison isolates the
memory strategy; relocalisation has its own benchmark); ``feature`` runs the real relocaliser
(:mod:`dovsg.slam.reloc`) against each method's own keyframes.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dovsg.config import Config
from dovsg.graph.scene_graph import SceneGraph
from dovsg.mapping.objects import MapObject, ObjectMap

METHODS = ("dovsg", "static", "rebuild")
LOCALISATION = ("oracle", "feature")


@dataclass
class MapState:
    """The method's current memory (what the executor grounds on)."""

    objects: ObjectMap
    graph: SceneGraph
    version: int = 1
    keyframes: list[Any] = field(default_factory=list)  # posed RGBDFrames (dovsg: grows)
    relocaliser: Any = None


class OracleRelocaliser:
    """Relocalisation from the simulator's truth: every view's camera pose is the robot's true
    base pose times the view's ``camera_to_base`` (the base stands still while it captures)."""

    def __init__(self, robot: Any) -> None:
        self.robot = robot

    def relocalise(self, views: Any, prior: Any = None) -> Any:
        from dovsg.slam.reloc import RelocResult

        base = np.asarray(self.robot.true_base_pose(), dtype=np.float64)
        cams = tuple(base @ np.asarray(v.camera_to_base, dtype=np.float64) for v in views)
        return RelocResult(base, cams)


def memory_bytes(objects: Iterable[MapObject], graph: SceneGraph) -> int:
    """Bytes of the map itself: every object's voxel arrays and features plus the graph JSON
    (the same measure for every method; keyframes are reported apart)."""
    import json

    total = 0
    for o in objects:
        vs = o.voxels
        for arr in (vs.keys, vs.colours, vs.counts):
            total += int(np.asarray(arr).nbytes) if arr is not None else 0
        for feat in (o.visual_feature, o.text_feature):
            total += int(np.asarray(feat).nbytes) if feat is not None else 0
    total += len(json.dumps(graph.to_dict()).encode())
    return total


def load_state(memory: Path, cfg: Config, *, keyframes: bool) -> MapState:
    from dovsg.change.observations import relocaliser_for
    from dovsg.memory import load_memory

    snap = load_memory(memory, 1, keyframes=keyframes)
    frames = [k.to_frame(i) for i, k in enumerate(snap.keyframes)] if keyframes else []
    reloc = relocaliser_for(snap, cfg) if keyframes else None
    return MapState(snap.objects, snap.graph, snap.version or 1, frames, reloc)


def scan_world(world_json: Path, room_run: Path, out: Path, cfg: Config) -> float:
    """Scan a (changed) world along the room's own hand-held trajectory; returns seconds."""
    import json

    from dovsg.fsutil import atomic_write_json
    from dovsg.sim.gt_graph import ground_truth_graph
    from dovsg.sim.scan import load_world, write_views
    from dovsg.sim.trajectory import handheld_trajectory, scan_intrinsics
    from dovsg.sim.world import SimWorld

    manifest = json.loads((room_run / "sim.json").read_text(encoding="utf-8"))
    t0 = time.perf_counter()
    intr = scan_intrinsics(cfg.sim, manifest["width"], manifest["height"])
    with SimWorld(load_world(world_json)) as world:
        poses = handheld_trajectory(world.spec.room, manifest["frames"], cfg.sim, manifest["seed"])
        meta = {"source": "dovsg.eval.longterm", "room": manifest["room"], "rebuild": True}
        write_views(
            world,
            out,
            poses,
            intr,
            cfg,
            manifest["seed"],
            noise=bool(manifest.get("depth_noise", True)),
            meta=meta,
        )
        atomic_write_json(
            out / "gt" / "scene_graph.json",
            ground_truth_graph(world, cfg.classes, cfg.graph.inside_ratio),
        )
    atomic_write_json(out / "sim.json", {**manifest, "rebuild_of": str(world_json)})
    return time.perf_counter() - t0


REBUILD_TIMED = ("frames", "mapping", "graph")
"""The rebuild's stages its update time counts: what the local update also does (read the
views, perceive, fuse, relate). The relocalisation index and the store write are timed
apart: the local update (``LocalUpdater``, known poses) neither extends the index nor writes
a version, and with them 16 of the rebuild's 20 CPU seconds in the living room went to
the index (11 s: normals of every keyframe cloud) and the store write (5 s)."""


def rebuild_memory(
    trial_dir: Path,
    room_run: Path,
    out: Path,
    cfg: Config,
    map_stride: int,
    reloc_index: bool = False,
) -> dict[str, Any]:
    """The rebuild method's map of a trial's changed world (cached in ``out``); with
    ``reloc_index`` (feature localisation relocalises against it) its keyframe index too."""
    import json
    import shutil

    from dovsg.change.bootstrap import init_memory
    from dovsg.fsutil import atomic_write_json
    from dovsg.io import open_dataset

    done = out / "rebuild.json"
    trial_seed = json.loads((trial_dir / "trial.json").read_text(encoding="utf-8"))["seed"]
    if done.is_file():
        info: dict[str, Any] = json.loads(done.read_text(encoding="utf-8"))
        # the rebuild of this very trial draw, timed by stage, with the index if one is needed
        if (
            info.get("trial_seed") == trial_seed
            and "stage_cpu_s" in info
            and (info.get("reloc_index") or not reloc_index)
        ):
            return info
    if out.exists():
        shutil.rmtree(out)  # a killed rebuild
    scan_dir = out / "scan"
    scan_s = scan_world(trial_dir / "change" / "world.json", room_run, scan_dir, cfg)
    reader = open_dataset(scan_dir)
    _, summary = init_memory(
        reader,
        out / "memory",
        cfg,
        "oracle",
        list(range(0, len(reader), map_stride)),
        reloc_index=reloc_index,
    )
    wall, cpu = summary["stage_s"], summary["stage_cpu_s"]
    info = {
        "scan_s": round(scan_s, 3),
        "update_s": round(sum(wall[k] for k in REBUILD_TIMED), 3),
        "update_cpu_s": round(sum(cpu[k] for k in REBUILD_TIMED), 3),
        "with_index_and_store_s": round(sum(wall.values()), 3),
        "with_index_and_store_cpu_s": round(sum(cpu.values()), 3),
        "stage_s": wall,
        "stage_cpu_s": cpu,
        "reloc_index": reloc_index,
        "objects": summary["objects"],
        "frames": summary["frames"],
        "trial_seed": trial_seed,
    }
    atomic_write_json(done, info)
    return info


__all__ = [
    "LOCALISATION",
    "METHODS",
    "MapState",
    "OracleRelocaliser",
    "load_state",
    "memory_bytes",
    "rebuild_memory",
    "scan_world",
]
