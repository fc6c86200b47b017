"""The first memory version from a scan: objects, full scene graph, keyframes, reloc database."""

from __future__ import annotations

from collections.abc import Sequence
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
) -> tuple[int, dict[str, Any]]:
    """Map the scan (every ``scan.keyframe_stride``-th frame by default) and store version 1.

    The mapped frames become the keyframes; their relocalisation database is stored as the
    ``reloc`` extra so that updates need not rebuild it. Returns (version, mapping summary).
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
    perceive = build_perception(perception, reader, cfg)
    frames, transform = load_frames(reader, idx, cfg)
    _, objects, _, seconds, n_det = map_frames(frames, perceive, cfg)
    graph = build_graph(objects, cfg, version=1)
    db = KeyframeDatabase.build(frames, cfg.reloc)
    version = save_memory(
        memory,
        objects,
        graph,
        keyframes=[Keyframe.from_frame(f) for f in frames],
        extras={RELOC_EXTRA: db.to_arrays()},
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
    }
    return version, summary
