"""The first memory version from a scan: objects, full scene graph, keyframes, reloc database."""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from dovsg.config import Config
from dovsg.io.base import DatasetReader


def init_memory(
    reader: DatasetReader,
    memory: str | Path,
    cfg: Config,
    perception: str = "oracle",
    indices: Sequence[int] | None = None,
    reloc_index: bool = True,
) -> tuple[int, dict[str, Any]]:
    """Map the scan (every ``scan.keyframe_stride``-th frame by default) and store version 1.

    The mapped frames become the keyframes; their relocalisation database is stored as the
    ``reloc`` extra so that updates need not rebuild it (``reloc_index=False`` leaves it out:
    a memory only ever used with known poses; :func:`relocaliser_for` builds it from the
    keyframes if it is needed after all). Returns (version, mapping summary); the summary's
    ``stage_s`` / ``stage_cpu_s`` give each stage's wall and CPU seconds (frames, mapping,
    graph, reloc_index, store).
    """
    from dovsg.change.observations import RELOC_EXTRA
    from dovsg.graph import build_graph
    from dovsg.mapping.run import build_perception, load_frames, map_frames
    from dovsg.memory import save_memory
    from dovsg.memory.codec import Keyframe
    from dovsg.slam.reloc import KeyframeDatabase

    idx = (
        list(indices)
        if indices is not None
        else list(range(0, len(reader), cfg.scan.keyframe_stride))
    )
    wall: dict[str, float] = {}
    cpu: dict[str, float] = {}
    perceive = build_perception(perception, reader, cfg)
    with _stage("frames", wall, cpu):
        frames, transform = load_frames(reader, idx, cfg)
    with _stage("mapping", wall, cpu):
        _, objects, _, seconds, n_det = map_frames(frames, perceive, cfg)
    with _stage("graph", wall, cpu):
        graph = build_graph(objects, cfg, version=1)
    extras = {}
    if reloc_index:
        with _stage("reloc_index", wall, cpu):
            extras[RELOC_EXTRA] = KeyframeDatabase.build(frames, cfg.reloc).to_arrays()
    with _stage("store", wall, cpu):
        version = save_memory(
            memory,
            objects,
            graph,
            keyframes=[Keyframe.from_frame(f) for f in frames],
            extras=extras,
            config=cfg.to_dict(),
            message=f"initial map of {reader.root}",
            report={"frames": len(frames), "detections": n_det, "objects": len(objects)},
        )
    summary = {
        "frames": len(frames),
        "detections": n_det,
        "objects": len(objects),
        "edges": len(graph.edges),
        "floor_aligned": transform is not None,
        "seconds": seconds,
        "stage_s": wall,
        "stage_cpu_s": cpu,
    }
    return version, summary


@contextmanager
def _stage(name: str, wall: dict[str, float], cpu: dict[str, float]) -> Iterator[None]:
    t0, c0 = time.perf_counter(), time.process_time()
    yield
    wall[name] = round(time.perf_counter() - t0, 3)
    cpu[name] = round(time.process_time() - c0, 3)
