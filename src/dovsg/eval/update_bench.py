"""``dovsg bench update``: a local update from one stop against a full rebuild from every frame.

One simulated room is scanned and mapped into a memory (version 1), one change (``minor`` by
default) is made and observed from the robot's stop, and then:

- **local update**: relocalisation + removal + perception on the stop's views + fusion + the
  local graph update (what ``dovsg update`` does, without the write);
- **full rebuild**: perception and mapping of every scan keyframe again, a full graph build and
  the relocalisation index of the keyframes (a rebuilt memory needs it), with the same
  (oracle) perception back end. Model loading is left out on both sides (a running robot has
  its models loaded); the local update includes extending the index with its views.

Model and library loading (open3d) happen before the clock on both sides.

Like for like (``speedup_like_for_like``): the map update alone on both sides, i.e. the local
update's removal, perception, fusion, change rules and graph update against the rebuild's
perception, mapping and full graph. That leaves out what only one side needs or what scales
with other things than the map: the update's relocalisation and pose refinement (a rebuild
starts a new frame), and the relocalisation index (built from every rebuilt keyframe, extended
by the update's views).
Perception is nearly free with the oracle, so a second ratio charges it at a per-frame cost
(``--perception-s``, default 0.5 s: Grounding DINO + SAM + CLIP on a GPU) for every frame each
side perceives. Stored sizes come from the memory's blobs of version 1, per m2 of floor.
"""

from __future__ import annotations

import resource
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from dovsg.config import Config
from dovsg.eval.benchio import markdown_table, work_folder

LIKE_FOR_LIKE_PARTS = ("removal", "perception", "fusion", "changes", "graph")
"""The parts of a local update that the rebuild also does (perception, mapping, graph)."""


class KnownPoses:
    """A relocaliser that returns given camera poses, observation by observation (the poses
    an earlier relocalisation of the same observations found)."""

    def __init__(self, posed: list[Any]) -> None:
        self._poses = [v.pose for v in posed]

    def relocalise(self, views: Any, prior: Any = None) -> Any:
        import numpy as np

        from dovsg.slam.reloc import RelocResult

        cams, self._poses = tuple(self._poses[: len(views)]), self._poses[len(views) :]
        base = np.asarray(cams[0]) @ np.linalg.inv(np.asarray(views[0].camera_to_base))
        return RelocResult(base, cams)


def map_update_cpu_s(
    objects: Any, graph: Any, obs: Any, posed: list[Any], cfg: Config, stored: Any
) -> float:
    """CPU seconds of the map update alone: the same update again from the poses found (no
    relocalisation, no pose refinement). CPU time, unlike wall time, does not grow with what
    else runs on the machine."""
    from dataclasses import replace

    from dovsg.change.update import plan_update

    fixed = replace(cfg, change=replace(cfg.change, pose_refine=False))
    c0 = time.process_time()
    plan_update(objects, graph, 1, obs, KnownPoses(posed), fixed, stored)
    return time.process_time() - c0


def _blob_bytes(memory: Path, rels: list[str]) -> int:
    return sum((memory / r).stat().st_size for r in set(rels))


def stored_sizes(memory: Path, version: int) -> dict[str, int]:
    """Bytes of one version's objects + graph blobs and of its keyframe (+ reloc index) blobs."""
    import json

    m = json.loads((memory / "versions" / f"{version:06d}" / "manifest.json").read_text())
    comp = m["components"]
    objects = [comp["objects"]["arrays"], comp["objects"]["meta"], comp["graph"]]
    keyframes = [k["blob"] for k in comp["keyframes"]]
    reloc = [e["arrays"] for e in comp["extras"].values()]
    return {
        "objects_graph": _blob_bytes(memory, objects),
        "keyframes": _blob_bytes(memory, keyframes),
        "reloc_index": _blob_bytes(memory, reloc),
    }


def _warm_libraries() -> None:
    """Load what a running robot already has loaded: open3d and scipy's k-d tree."""
    import numpy as np
    import open3d as o3d
    from scipy.spatial import cKDTree

    pts = np.random.default_rng(0).random((100, 3))
    o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts)).voxel_down_sample(0.1)
    cKDTree(pts).query(pts[:1])


def run_update_bench(
    cfg: Config,
    room: str,
    area_m2: float,
    frames: int,
    width: int,
    height: int,
    seed: int,
    level: str,
    perception_s: float,
    work_dir: Path | None,
    progress: Callable[[str], None] = lambda m: None,
    max_changes: int = 4,
) -> dict[str, Any]:
    from dovsg.change.bootstrap import init_memory
    from dovsg.change.observations import read_observations, relocaliser_for
    from dovsg.change.reloc_index import extend_database
    from dovsg.change.update import UpdateRefused, plan_update
    from dovsg.graph import build_graph
    from dovsg.io import open_dataset
    from dovsg.mapping.run import build_perception, load_frames, map_frames
    from dovsg.memory import load_memory
    from dovsg.sim.changes import apply_change
    from dovsg.sim.scan import scan_room
    from dovsg.slam.reloc import KeyframeDatabase

    with work_folder(work_dir, "dovsg-bench-update-") as work:
        run = work / f"{room}-{int(area_m2)}m2-s{seed}-{frames}f"
        if not (run / "scan.json").is_file():
            progress(f"scanning {room} ({area_m2} m2, {frames} frames, {width}x{height})")
            scan_room(
                room, seed, run, cfg, frames=frames, width=width, height=height, area_m2=area_m2
            )
        reader = open_dataset(run)
        idx = list(range(0, len(reader), cfg.scan.keyframe_stride))
        memory = run.with_suffix(".mem")
        if not (memory / "memory.json").is_file():
            progress(f"mapping {len(idx)} keyframes into {memory}")
            init_memory(reader, memory, cfg, "oracle", idx)
        snap = load_memory(memory, 1)
        stored = [k.to_frame(i) for i, k in enumerate(snap.keyframes)]
        refused: list[str] = []
        for attempt in range(1, max_changes + 1):
            change = run / "changes" / str(attempt)
            if not (change / "change.json").is_file():
                progress(f"applying a {level} change ({attempt})")
                change = apply_change(run, level, seed + attempt - 1, cfg)
            progress(f"local update from {change}")
            obs = read_observations(change / "obs", cfg, "oracle")
            for o in obs:  # a running robot has its models loaded: not timed on either side
                if o.perceive is not None:
                    o.perceive(o.views[0])
            _warm_libraries()  # nor its libraries (open3d's first call takes seconds)
            t0 = time.perf_counter()
            reloc = relocaliser_for(snap, cfg)  # loading the stored index counts
            try:
                plan = plan_update(snap.objects, snap.graph, 1, obs, reloc, cfg, stored)
            except UpdateRefused as exc:  # timing needs a complete update: try another stop
                refused.append(str(exc))
                progress(str(exc))
                continue
            t_index = time.perf_counter()
            # the new views must enter the relocalisation index (what dovsg update stores)
            extend_database(
                reloc.database, plan.posed, cfg.reloc, [str(v.frame_id) for v in plan.posed]
            )
            index_s = time.perf_counter() - t_index
            local_s = time.perf_counter() - t0
            break
        else:
            raise UpdateRefused(f"every one of {max_changes} observations was refused", {})
        n_views = sum(len(o.views) for o in obs)
        local_map_cpu = map_update_cpu_s(snap.objects, snap.graph, obs, plan.posed, cfg, stored)

        progress(f"full rebuild from {len(idx)} keyframes + {n_views} views")
        perceive = build_perception("oracle", reader, cfg)
        scan_frames, _ = load_frames(reader, idx, cfg)
        perceive(scan_frames[0])  # loaded models, as on the local side
        t0, c0 = time.perf_counter(), time.process_time()
        _, objects, _, seconds, _ = map_frames(scan_frames, perceive, cfg)
        t_map = time.perf_counter()
        build_graph(objects, cfg, version=2)
        t_graph, full_map_cpu = time.perf_counter(), time.process_time() - c0
        KeyframeDatabase.build(scan_frames, cfg.reloc)  # the rebuilt memory needs its index
        full_s = time.perf_counter() - t0
        full_perception = seconds["perception"]
        local_perception = plan.seconds.get("perception", 0.0)
        n_scan = len(idx)
        # the issue charges the rebuild for every scan frame, the update for its stop's views
        charged_full = full_s - full_perception + perception_s * frames
        charged_local = local_s - local_perception + perception_s * n_views
        charged_full_keyframes = full_s - full_perception + perception_s * n_scan
        local_map_s = sum(plan.seconds.get(k, 0.0) for k in LIKE_FOR_LIKE_PARTS)
        full_map_s = t_graph - t0
        sizes = stored_sizes(memory, 1)
        peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        return {
            "speedup_vs_full_rebuild": full_s / local_s,
            "speedup_charged": charged_full / charged_local,
            "speedup_charged_keyframes_only": charged_full_keyframes / charged_local,
            "speedup_like_for_like": full_map_s / local_map_s if local_map_s > 0 else None,
            "local_map_update_s": local_map_s,
            "full_map_rebuild_s": full_map_s,
            "speedup_like_for_like_cpu": full_map_cpu / local_map_cpu if local_map_cpu else None,
            "local_map_update_cpu_s": local_map_cpu,
            "full_map_rebuild_cpu_s": full_map_cpu,
            "local_update_s": local_s,
            "full_rebuild_s": full_s,
            "local_update_breakdown_s": {
                **{k: round(v, 3) for k, v in plan.seconds.items()},
                "reloc_index": round(index_s, 3),
            },
            "full_rebuild_breakdown_s": {
                "mapping": round(t_map - t0, 3),
                "perception_in_mapping": round(full_perception, 3),
                "graph": round(t_graph - t_map, 3),
                "reloc_index": round(full_s - (t_graph - t0), 3),
            },
            "scan_frames_charged": frames,
            "perception_charged_s_per_frame": perception_s,
            "full_rebuild_frames": n_scan,
            "local_update_views": n_views,
            "peak_rss_mb": peak_mb,
            "objects_bytes_per_m2": sizes["objects_graph"] / area_m2,
            "keyframes_bytes_per_m2": sizes["keyframes"] / area_m2,
            "reloc_index_bytes_per_m2": sizes["reloc_index"] / area_m2,
            "objects": len(snap.objects),
            "voxels": int(sum(len(o.voxels) for o in snap.objects)),
            "relocalisation_refused_before": refused,
            "change": str(change),
            "changes_reported": [
                {k: c[k] for k in ("object", "label", "kind")} for c in plan.report["changes"]
            ],
            "room": room,
            "area_m2": area_m2,
            "scan": {"frames": frames, "width": width, "height": height, "seed": seed},
        }


def markdown(r: dict[str, Any]) -> str:
    rows = [
        ["local update (s)", r["local_update_s"]],
        ["full rebuild (s)", r["full_rebuild_s"]],
        ["speed-up (raw)", r["speedup_vs_full_rebuild"]],
        ["map update alone: local (s)", r.get("local_map_update_s")],
        ["map rebuild alone: perception + mapping + graph (s)", r.get("full_map_rebuild_s")],
        ["speed-up like for like (map update alone)", r.get("speedup_like_for_like")],
        ["map update alone: local (CPU s)", r.get("local_map_update_cpu_s")],
        ["map rebuild alone (CPU s)", r.get("full_map_rebuild_cpu_s")],
        ["speed-up like for like, CPU", r.get("speedup_like_for_like_cpu")],
        [
            f"speed-up (perception at {r['perception_charged_s_per_frame']} s/frame)",
            r["speedup_charged"],
        ],
        [
            "speed-up (perception charged for the mapped keyframes only)",
            r.get("speedup_charged_keyframes_only"),
        ],
        ["peak RSS (MB)", r["peak_rss_mb"]],
        ["objects + graph (bytes/m2)", r["objects_bytes_per_m2"]],
        ["keyframes (bytes/m2)", r["keyframes_bytes_per_m2"]],
        ["reloc index (bytes/m2)", r["reloc_index_bytes_per_m2"]],
    ]
    return (
        "# dovsg bench update\n\n"
        + markdown_table(["quantity", "value"], rows)
        + f"\n{r['room']}, {r['area_m2']} m2, scan {r['scan']}; rebuild {r['full_rebuild_frames']} "
        f"frames (charged for {r.get('scan_frames_charged')} scan frames), local update "
        f"{r['local_update_views']} views; command: `{r.get('command', '')}`\n"
        f"\nlocal update breakdown (s): {r['local_update_breakdown_s']}\n"
        f"\nfull rebuild breakdown (s): {r.get('full_rebuild_breakdown_s')}\n"
    )


__all__ = ["markdown", "run_update_bench", "stored_sizes"]
