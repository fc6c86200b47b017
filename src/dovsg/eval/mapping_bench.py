"""``dovsg bench mapping``: map quality on simulated rooms and back-end speed vs map size.

Quality (issue 6, item 10): each of the 4 room types is scanned by the simulator
(:func:`dovsg.sim.scan.scan_room`, default size and frame count), mapped with the oracle back
end at default realism, and scored by :mod:`dovsg.eval.mapping_quality`. Counts are pooled
over rooms (micro averages); per-room numbers are kept too. When the simulator cannot run,
the synthetic fixture room is scored instead and ``sim`` says why.

Speed (item 11): a 640x480 synthetic frame sequence with oracle detections (computed before
timing: perception is excluded), integrated into maps that already hold 10, 100 or 1000
objects (the room's own objects plus distractor objects, surfaces of 6-12 cm boxes spread
through the room). Time per frame covers lifting, association, fusion and the periodic
denoising (amortised: the pass is timed on the full map and divided by its interval).
The same frames run with the release's brute-force association (a k-d tree per map object,
every object tested) for the ratio. ``ms_per_frame`` is wall time; ``cpu_ms_per_frame`` is the
process's CPU time for the same frames (hash path), which a loaded shared machine inflates
far less than wall time.
"""

from __future__ import annotations

import logging
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from dovsg.config import Config
from dovsg.eval.mapping_quality import MappingScores, ground_truth_instances, score_map
from dovsg.geometry.voxels import VoxelSet
from dovsg.mapping.lifting import voxel_extent
from dovsg.mapping.mapper import Mapper
from dovsg.mapping.objects import MapObject, ObjectMap
from dovsg.perception.base import Detection, normalise_rows
from dovsg.types import RGBDFrame

log = logging.getLogger(__name__)

ROOMS = ("kitchen", "living_room", "office", "bedroom")
MAP_SIZES = (10, 100, 1000)


# ---- quality ------------------------------------------------------------------------------
def score_scan(
    scan_dir: Path, cfg: Config, stride: int = 1
) -> tuple[MappingScores, dict[str, Any]]:
    """Map one simulated scan with the oracle and score it."""
    from dovsg.io import NativeScanReader
    from dovsg.mapping.run import build_perception, map_frames

    reader = NativeScanReader(scan_dir)
    perceive = build_perception("oracle", reader, cfg)
    frames = [reader.frame(i) for i in range(0, len(reader), stride)]
    masks = [reader.gt_instance_mask(f.index) for f in frames]
    truth = ground_truth_instances(zip(frames, masks, strict=True), reader.gt_instances, cfg)
    mapper, omap, final, seconds, n_det = map_frames(frames, perceive, cfg)
    scores = score_map(omap, truth)
    extra = {
        "frames": len(frames),
        "detections": n_det,
        "merges": final.merges,
        "seconds": seconds,
        "warnings": dict(mapper.warnings),
    }
    return scores, extra


def _pooled(per_room: dict[str, MappingScores]) -> dict[str, float]:
    objs = sum(s.n_objects for s in per_room.values())
    inst = sum(s.n_instances for s in per_room.values())
    matched = sum(s.n_matched for s in per_room.values())
    over = sum(s.oversegmentation * s.n_instances for s in per_room.values())
    labels = sum(s.label_accuracy * s.n_matched for s in per_room.values())
    return {
        "precision": matched / objs if objs else 0.0,
        "recall": matched / inst if inst else 0.0,
        "oversegmentation": over / inst if inst else 0.0,
        "label_accuracy": labels / matched if matched else 0.0,
    }


def synthetic_quality(cfg: Config) -> tuple[MappingScores, dict[str, Any]]:
    """The fixture room (table, box, cabinet) mapped with the oracle: the no-simulator case."""
    from dovsg.fixtures import LABELS, synthetic_scan
    from dovsg.mapping.run import map_frames
    from dovsg.perception.oracle import OraclePerception
    from dovsg.perception.text import build_text_encoder

    frames, masks = synthetic_scan(n_frames=36, width=320, height=240)
    c = replace(cfg, scan=replace(cfg.scan, depth_max_m=5.0))
    oracle = OraclePerception(
        {k: {"label": v} for k, v in LABELS.items()},
        lambda i: masks[i],
        c.perception,
        build_text_encoder(c.perception),
    )
    truth = ground_truth_instances(
        zip(frames, masks, strict=True), {k: {"label": v} for k, v in LABELS.items()}, c
    )
    _, omap, _, seconds, n_det = map_frames(frames, oracle.frame, c)
    return score_map(omap, truth), {"frames": len(frames), "detections": n_det, "seconds": seconds}


def quality(
    cfg: Config,
    rooms: Sequence[str],
    scans_dir: Path | None,
    frames: int | None,
    seed: int,
    progress: Callable[[str], None] | None = None,
    width: int | None = None,
    height: int | None = None,
) -> dict[str, Any]:
    """Scores per room and pooled; scans are made (or reused) at ``width`` x ``height``
    (default ``sim.width`` x ``sim.height``)."""
    per_room: dict[str, MappingScores] = {}
    details: dict[str, Any] = {}
    sim_status = "ok"
    try:
        from dovsg.sim.scan import scan_room
    except Exception as exc:  # the simulator is optional here
        scan_room = None  # type: ignore[assignment]
        sim_status = f"simulator unavailable ({exc})"
    if scan_room is not None:
        with tempfile.TemporaryDirectory(prefix="dovsg-bench-mapping-") as tmp:
            base = scans_dir or Path(tmp)
            for room in rooms:
                size = "" if width is None and height is None else f"-{width}x{height}"
                run = base / f"{room}-{seed}{size}"
                try:
                    if not (run / "scan.json").is_file():
                        if progress:
                            progress(f"scanning {room}")
                        scan_room(room, seed, run, cfg, frames=frames, width=width, height=height)
                    if progress:
                        progress(f"mapping {room}")
                    scores, extra = score_scan(run, cfg)
                except Exception as exc:
                    log.warning("room %s failed: %s", room, exc)
                    details[room] = {"error": str(exc)}
                    sim_status = "partial"
                    continue
                per_room[room] = scores
                details[room] = {**scores.as_dict(), **extra}
    out: dict[str, Any] = {"sim": sim_status, "rooms": details}
    if per_room:
        out.update(_pooled(per_room))
        out["source"] = "simulator"
    else:
        scores, extra = synthetic_quality(cfg)
        out.update(_pooled({"synthetic": scores}))
        out["source"] = "synthetic fixture (simulator pending)"
        out["rooms"]["synthetic"] = {**scores.as_dict(), **extra}
    return out


# ---- speed --------------------------------------------------------------------------------
def _shell(lo: np.ndarray, edge: float, size: float) -> VoxelSet:
    """Surface voxels of an axis-aligned cube."""
    n = max(2, round(edge / size))
    g = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3)
    surface = g[(g == 0).any(axis=1) | (g == n - 1).any(axis=1)]
    return VoxelSet.from_points(lo + (surface + 0.5) * size, size=size)


def distractors(
    n: int,
    room_lo: np.ndarray,
    room_hi: np.ndarray,
    dims: tuple[int, int],
    size: float,
    seed: int,
    texts: Sequence[np.ndarray] = (),
) -> list[MapObject]:
    """``n`` small boxes spread through the room with random visual features; their text
    features cycle through ``texts`` (the room's own labels) so the label gate cannot skip
    them for free, as it could with random text vectors."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        edge = float(rng.uniform(0.06, 0.12))
        lo = rng.uniform(room_lo, room_hi - edge)
        vis = normalise_rows(rng.normal(size=dims[0]))
        text = texts[k % len(texts)] if texts else normalise_rows(rng.normal(size=dims[1]))
        vox = _shell(lo, edge, size)
        out.append(MapObject(f"d{k}", "distractor", vox, vis, text, n_detections=5))
    return out


def _copy_map(base: ObjectMap) -> ObjectMap:
    m = ObjectMap(next_index=base.next_index)
    for o in base:
        m.add(replace(o, label_votes=dict(o.label_votes), meta=dict(o.meta)))
    return m


def speed(
    cfg: Config,
    sizes: Sequence[int] = MAP_SIZES,
    n_frames: int = 12,
    repeats: int = 1,
    expected_frames: int = 300,
) -> dict[str, Any]:
    """ms per frame for each map size, hash lookup vs brute-force k-d tree."""
    from dovsg.fixtures import LABELS, ROOM, synthetic_scan
    from dovsg.perception.oracle import OraclePerception
    from dovsg.perception.text import HashingTextEncoder

    frames, masks = synthetic_scan(n_frames=n_frames, width=640, height=480)
    c = replace(cfg, scan=replace(cfg.scan, depth_max_m=5.0))
    text = HashingTextEncoder()
    oracle = OraclePerception(
        {k: {"label": v} for k, v in LABELS.items()}, lambda i: masks[i], c.perception, text
    )
    dets: list[list[Detection]] = [oracle.frame(f) for f in frames]
    # the room's own objects, then distractors up to each size
    warm = Mapper(c)
    for f, d in zip(frames, dets, strict=True):
        warm.integrate(f, d)
    own = list(warm.map)
    first = next(
        (d.visual_feature for ds in dets for d in ds if d.visual_feature is not None), None
    )
    dims = (int(first.shape[0]) if first is not None else 132, text.dim)
    room_lo, room_hi = np.array(ROOM.lo) + 0.05, np.array(ROOM.hi) - 0.05
    results: dict[str, Any] = {
        "ms_per_frame": {},
        "ms_per_frame_bruteforce": {},
        "cpu_ms_per_frame": {},
        "detail": {},
    }
    for n in sizes:
        base = ObjectMap()
        for o in own[:n]:
            base.add(o)
        texts = [o.text_feature for o in own if o.text_feature is not None]
        extra = max(0, n - len(base))
        for o in distractors(extra, room_lo, room_hi, dims, c.voxel.size_m, n, texts):
            base.add(o)
        row: dict[str, float] = {}
        for method in ("hash", "kdtree"):
            cm = replace(c, mapping=replace(c.mapping, association=method))
            ms, cpu_ms = _time_frames(cm, base, frames, dets, repeats)
            probe = Mapper(cm, _copy_map(base), expected_frames=expected_frames)
            # a pass denoises the objects changed since the last one: here the room's own
            # objects (the frames touch nothing else), once per interval
            probe._dirty = {o.id for o in own if o.id in probe.map}
            t0, c0 = time.perf_counter(), time.process_time()
            probe.denoise()
            denoise_ms = (time.perf_counter() - t0) * 1000 / probe.denoise_every
            denoise_cpu = (time.process_time() - c0) * 1000 / probe.denoise_every
            row[method] = ms + denoise_ms
            row[f"{method}_cpu"] = cpu_ms + denoise_cpu
            row[f"{method}_integrate"] = ms
            row[f"{method}_denoise_amortised"] = denoise_ms
        results["ms_per_frame"][str(n)] = row["hash"]
        results["ms_per_frame_bruteforce"][str(n)] = row["kdtree"]
        results["cpu_ms_per_frame"][str(n)] = row["hash_cpu"]
        results["detail"][str(n)] = row
    results["speedup_vs_bruteforce"] = {
        k: results["ms_per_frame_bruteforce"][k] / max(v, 1e-9)
        for k, v in results["ms_per_frame"].items()
    }
    results["frames_timed"] = n_frames * repeats
    results["detections_per_frame"] = float(np.mean([len(d) for d in dets]))
    return results


def _time_frames(
    cfg: Config,
    base: ObjectMap,
    frames: Sequence[RGBDFrame],
    dets: Sequence[list[Detection]],
    repeats: int,
) -> tuple[float, float]:
    """(wall, process CPU) ms per frame."""
    total = cpu = 0.0
    count = 0
    # a running mapper keeps the boxes of the objects a frame did not touch; each timed frame
    # starts from a fresh copy of the map, so it gets those boxes as the steady state has them
    extents = {o.id: voxel_extent(o.voxels) for o in base if len(o.voxels)}
    for _ in range(repeats):
        for f, d in zip(frames, dets, strict=True):
            mapper = Mapper(cfg, _copy_map(base))
            mapper._extents = dict(extents)
            mapper.denoise_every = 1 << 30  # denoising is accounted separately
            t0, c0 = time.perf_counter(), time.process_time()
            mapper.integrate(f, d)
            total += time.perf_counter() - t0
            cpu += time.process_time() - c0
            count += 1
    return total * 1000 / max(count, 1), cpu * 1000 / max(count, 1)
