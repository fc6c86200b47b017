"""Graph-building speed for ``dovsg bench relations``: full build against the local update on
tiled kitchens of 50 / 200 / 1000 objects (each local update is checked against a rebuild)."""

from __future__ import annotations

import logging
import time
from typing import Any

import numpy as np

from dovsg.config import Config
from dovsg.graph import build_graph, update_graph
from dovsg.graph.layouts import kitchen
from dovsg.mapping.objects import MapObject

log = logging.getLogger(__name__)


def tiled(n: int, voxel: float) -> dict[str, MapObject]:
    """``n`` objects from kitchens laid out on a 4 m grid."""
    objs: dict[str, MapObject] = {}
    k = 0
    while len(objs) < n:
        layout = kitchen(voxel, origin=(4.0 * (k % 8), 4.0 * (k // 8)), prefix=f"k{k}_")
        for oid, o in layout.objects.items():
            if len(objs) < n:
                objs[oid] = o
        k += 1
    return objs


def measure_speed(
    cfg: Config, sizes: list[int], seed: int, changes: int = 5
) -> list[dict[str, Any]]:
    rng = np.random.default_rng(seed)
    voxel = 0.02  # 2 cm keeps 1000 objects within this machine's memory and time budget
    rows = []
    for n in sizes:
        objs = tiled(n, voxel)
        t = time.perf_counter()
        graph = build_graph(objs, cfg)
        full_s = time.perf_counter() - t
        small = [i for i in objs if i.split("_", 1)[1] in ("mug", "cup", "pen", "apple", "glass")]
        local, rebuild = [], []
        for c in range(changes):
            oid = str(rng.choice(small))
            move = np.eye(4)
            move[:2, 3] = rng.uniform(-0.08, 0.08, size=2)
            old = objs[oid]
            objs[oid] = MapObject(oid, old.label, old.voxels.transformed(move), is_part=old.is_part)
            t = time.perf_counter()
            graph = update_graph(graph, objs, [oid], cfg, version=c + 1)
            local.append(time.perf_counter() - t)
            t = time.perf_counter()
            full = build_graph(objs, cfg)
            rebuild.append(time.perf_counter() - t)
            if full.edge_set() != graph.edge_set():
                raise AssertionError(f"local update differs from a rebuild at n={n}")
        rows.append(
            {
                "objects": n,
                "voxels": int(sum(len(o.voxels) for o in objs.values())),
                "full_build_s": round(full_s, 4),
                "local_update_s": round(float(np.median(local)), 4),
                "rebuild_after_change_s": round(float(np.median(rebuild)), 4),
                "speedup": round(float(np.median(rebuild) / max(np.median(local), 1e-9)), 1),
            }
        )
        log.info("relations bench speed: %s", rows[-1])
    return rows


__all__ = ["measure_speed", "tiled"]
