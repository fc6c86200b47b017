"""Scanning a world into dovsg's native scan folder, with the ground-truth sidecar.

Run folder of ``dovsg sim scan`` (it is itself a native scan, so ``open_dataset(RUN)`` works):

    RUN/scan.json, color/, depth/      the hand-held scan (noisy depth by default)
    RUN/gt/instances.json, gt/masks/   instance ids per pixel and what each id is
    RUN/gt/world.json                  the settled world (reloads it exactly)
    RUN/gt/scene_graph.json            the ground-truth scene graph
    RUN/gt/visibility.json             pixels of each instance per frame
    RUN/sim.json                       how the run was made (room, seed, size, frames)
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import Config
from dovsg.fsutil import atomic_write_json
from dovsg.io.native import NativeScanWriter
from dovsg.sim.gt_graph import ground_truth_graph
from dovsg.sim.noise import noisy_depth
from dovsg.sim.render import render
from dovsg.sim.rooms import generate_room
from dovsg.sim.spec import SimError, WorldSpec
from dovsg.sim.trajectory import handheld_trajectory, scan_intrinsics
from dovsg.sim.world import SimWorld
from dovsg.types import Intrinsics, RGBDFrame

SIM_MANIFEST = "sim.json"


def min_visible_pixels(cfg: Config, intr: Intrinsics) -> int:
    return max(4, round(cfg.sim.visible_min_pixels * intr.width * intr.height / (640 * 480)))


def write_views(
    world: SimWorld,
    out: Path,
    poses: Sequence[NDArray[np.float64]],
    intr: Intrinsics,
    cfg: Config,
    seed: int,
    *,
    noise: bool,
    extras: Sequence[dict[str, Any]] | None = None,
    meta: dict[str, Any] | None = None,
) -> dict[int, dict[int, int]]:
    """Render ``poses`` into a native scan folder at ``out``; returns pixels[instance][frame].

    ``extras`` (one dict per pose) may carry ``observation_id``, ``camera_to_base`` and
    ``base_pose_guess`` for robot observation folders.
    """
    s = cfg.sim
    pixels: dict[int, dict[int, int]] = {}
    with NativeScanWriter(out, meta=dict(meta or {})) as writer:
        for i, pose in enumerate(poses):
            view = render(world, pose, intr, s.near_m, s.far_m)
            depth = view.depth
            if noise:
                depth = noisy_depth(depth, intr.fx, s, np.random.default_rng([seed, i, 99]))
            extra = dict(extras[i]) if extras else {}
            frame = RGBDFrame(
                view.rgb, depth, intr, pose, f"{i:06d}", i, timestamp=i / 30.0, **extra
            )
            writer.add(frame, gt_mask=view.instances)
            ids, counts = np.unique(view.instances, return_counts=True)
            for k, n in zip(ids.tolist(), counts.tolist(), strict=True):
                if k:
                    pixels.setdefault(k, {})[i] = n
        writer.set_gt_instances(world.instance_records())
    atomic_write_json(out / "gt" / "world.json", world.spec.to_dict())
    atomic_write_json(
        out / "gt" / "visibility.json",
        {
            "min_pixels": min_visible_pixels(cfg, intr),
            "pixels": {
                str(k): {str(f): n for f, n in v.items()} for k, v in sorted(pixels.items())
            },
        },
    )
    return pixels


def generate_settled(room: str, seed: int, cfg: Config, area_m2: float | None = None) -> SimWorld:
    """Generate a room and let physics settle (objects come to rest on their supports)."""
    world = SimWorld(generate_room(room, seed, cfg.sim, area_m2))
    world.settle(cfg.sim.settle_steps)
    return world


def scan_room(
    room: str,
    seed: int,
    out: str | Path,
    cfg: Config,
    *,
    frames: int | None = None,
    width: int | None = None,
    height: int | None = None,
    area_m2: float | None = None,
    noise: bool | None = None,
) -> Path:
    """Generate, settle and scan a room into the run folder ``out``; returns it."""
    out = Path(out)
    if (out / "scan.json").exists():
        raise SimError(f"{out}: already holds a scan; choose a new run folder")
    n = cfg.sim.frames if frames is None else frames
    intr = scan_intrinsics(cfg.sim, width, height)
    use_noise = cfg.sim.depth_noise if noise is None else noise
    with generate_settled(room, seed, cfg, area_m2) as world:
        poses = handheld_trajectory(world.spec.room, n, cfg.sim, seed)
        meta = {"source": "dovsg.sim", "room": room, "seed": seed}
        write_views(world, out, poses, intr, cfg, seed, noise=use_noise, meta=meta)
        graph = ground_truth_graph(world, cfg.classes, cfg.graph.inside_ratio)
        atomic_write_json(out / "gt" / "scene_graph.json", graph)
    manifest = {
        "schema": "dovsg.sim_run",
        "version": 1,
        "room": room,
        "seed": seed,
        "frames": n,
        "width": intr.width,
        "height": intr.height,
        "area_m2": area_m2 if area_m2 is not None else cfg.sim.area_m2,
        "depth_noise": use_noise,
    }
    atomic_write_json(out / SIM_MANIFEST, manifest)
    return out


def load_world(path: str | Path) -> WorldSpec:
    path = Path(path)
    try:
        return WorldSpec.from_dict(json.loads(path.read_text(encoding="utf-8")))
    except (OSError, json.JSONDecodeError) as exc:
        raise SimError(f"{path}: cannot read the world ({exc})") from None
    except SimError as exc:
        raise SimError(f"{path}: {exc}") from None


def read_manifest(run: str | Path) -> dict[str, Any]:
    path = Path(run) / SIM_MANIFEST
    if not path.is_file():
        raise SimError(
            f"{run}: not a simulator run (no {SIM_MANIFEST}); make one with `dovsg sim scan`"
        )
    data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    return data
