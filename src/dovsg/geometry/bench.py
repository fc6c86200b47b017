"""Micro-benchmark of the voxel hash (``dovsg bench geometry``); timings, not tests."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from dovsg.geometry.camera import backproject
from dovsg.geometry.voxels import VoxelSet, pack
from dovsg.types import Intrinsics

CPU: dict[str, float] = {}


def _best_of(fn: Callable[[], Any], repeats: int, name: str = "") -> float:
    """Best wall time of ``repeats`` runs; the best process CPU time goes to ``CPU[name]``.

    On a shared machine the CPU time is the steadier number (numpy runs on one core here).
    """
    best, best_cpu = float("inf"), float("inf")
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        fn()
        best = min(best, time.perf_counter() - t)
        best_cpu = min(best_cpu, time.process_time() - c)
    if name:
        CPU[name] = best_cpu
    return best


def run_geometry_bench(
    voxel_size: float, n_voxels: int = 1_000_000, repeats: int = 3
) -> dict[str, Any]:
    """Voxelising a 640x480 frame, union/difference of ``n_voxels`` sets, neighbour queries."""
    rng = np.random.default_rng(0)
    intr = Intrinsics(585.0, 585.0, 320.0, 240.0, 640, 480)
    depth = rng.uniform(0.5, 3.0, size=(480, 640)).astype(np.float32)
    rgb = rng.integers(0, 256, size=(480 * 640, 3), dtype=np.uint8)
    pose = np.eye(4)

    def voxelise_frame() -> VoxelSet:
        pts, flat = backproject(depth, intr, pose=pose)
        return VoxelSet.from_points(pts, rgb[flat], size=voxel_size)

    t_frame = _best_of(voxelise_frame, repeats, "voxelise_frame_cpu_s")
    frame_voxels = len(voxelise_frame())

    # Two n-voxel sets, ~45 % occupied cubes shifted by half their width (half overlap).
    extent = round((n_voxels * 2.2) ** (1 / 3))

    def draw(shift: int) -> VoxelSet:
        ijk = rng.integers(0, extent, size=(int(n_voxels * 1.15), 3))
        ijk[:, 0] += shift
        keys = rng.permutation(np.unique(pack(ijk)))[:n_voxels]
        cols = rng.random((keys.size, 3))
        return VoxelSet.from_keys(keys, cols, size=voxel_size)

    a, b = draw(0), draw(extent // 2)
    t_union = _best_of(lambda: a.union(b), repeats, "union_cpu_s")
    t_diff = _best_of(lambda: a.difference(b), repeats, "difference_cpu_s")
    t_member = _best_of(lambda: b.contains_keys(a.keys), repeats, "membership_cpu_s")
    t_nb = _best_of(lambda: a.has_neighbour(b), repeats, "neighbour27_cpu_s")
    return {
        "voxel_size_m": voxel_size,
        "frame_points": 640 * 480,
        "frame_voxels": frame_voxels,
        "voxelise_frame_s": t_frame,
        "voxelise_points_per_s": 640 * 480 / t_frame,
        "set_voxels": [len(a), len(b)],
        "union_s": t_union,
        "union_voxels": len(a.union(b)),
        "difference_s": t_diff,
        "membership_s": t_member,
        "membership_queries_per_s": len(a) / t_member,
        "neighbour27_s": t_nb,
        "neighbour27_queries_per_s": len(a) / t_nb,
        "neighbour27_queries_per_cpu_s": len(a) / CPU["neighbour27_cpu_s"],
        **CPU,
        "repeats": repeats,
    }
