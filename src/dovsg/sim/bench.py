"""``dovsg bench sim``: rendering speed and room generation time."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from dovsg.config import Config
from dovsg.eval.benchio import bench_document, markdown_table, peak_rss_mb, write_bench
from dovsg.sim.noise import noisy_depth
from dovsg.sim.render import render
from dovsg.sim.scan import generate_settled
from dovsg.sim.trajectory import handheld_trajectory, scan_intrinsics


def run_bench(cfg: Config, out: Path, *, frames: int = 20, room: str = "kitchen") -> dict[str, Any]:
    t0 = time.perf_counter()
    world = generate_settled(room, 0, cfg)
    room_seconds = time.perf_counter() - t0
    results: dict[str, Any] = {
        "room": room,
        "frames": frames,
        "room_seconds": round(room_seconds, 3),
    }
    rows = [["room generation + settling (s)", round(room_seconds, 3)]]
    with world:
        poses = handheld_trajectory(world.spec.room, frames, cfg.sim, 0)
        for w, h in ((320, 240), (640, 480)):
            intr = scan_intrinsics(cfg.sim, w, h)
            render(world, poses[0], intr, cfg.sim.near_m, cfg.sim.far_m)  # warm-up
            t = time.perf_counter()
            for i, pose in enumerate(poses):
                view = render(world, pose, intr, cfg.sim.near_m, cfg.sim.far_m)
                noisy_depth(view.depth, intr.fx, cfg.sim, np.random.default_rng(i))
            fps = frames / (time.perf_counter() - t)
            results[f"fps_{w}x{h}"] = round(fps, 2)
            rows.append([f"frames/s at {w}x{h} (rgb + depth + masks + noise)", round(fps, 2)])
    results["peak_rss_mb"] = round(peak_rss_mb(), 1)
    doc = bench_document("sim", results, cfg)
    write_bench(out, doc, "# dovsg bench sim\n\n" + markdown_table(["measure", "value"], rows))
    return doc
