"""Scene changes as run folders: the newest world state of a run, one change of a level applied
to it (:mod:`dovsg.sim.change_levels`), the robot's observations of it, and the change files.

Change folder (formats.md): ``RUN/changes/N/{world.json, change.json, scene_graph.json, obs/}``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dovsg.config import Config
from dovsg.fsutil import atomic_write_json
from dovsg.sim.change_context import (
    LEVELS,
    Context,
    free_stops,
    instance_centre,
    make_context,
    scan_viewpoints,
    visible_from_stops,
)
from dovsg.sim.change_levels import apply_level
from dovsg.sim.gt_graph import ground_truth_graph, parent_map
from dovsg.sim.scan import load_world, write_views
from dovsg.sim.spec import SimError
from dovsg.sim.world import SimWorld


def latest_world(run: Path) -> tuple[Path, int]:
    """Path of the newest world state of a run and the index the next change gets."""
    done = sorted(
        int(p.name)
        for p in (run / "changes").glob("*")
        if p.name.isdigit() and (p / "world.json").is_file()
    )
    if done:
        return run / "changes" / str(done[-1]) / "world.json", done[-1] + 1
    return run / "gt" / "world.json", 1


def write_observations(ctx: Context, out: Path, seed: int) -> list[str]:
    """One observation folder per stop, as the robot would capture it on arrival."""
    names = []
    s = ctx.cfg.sim
    robot_intr = (
        ctx.robot.camera
        if (ctx.robot.camera.width, ctx.robot.camera.height) == (ctx.intr.width, ctx.intr.height)
        else ctx.robot.camera.scaled(ctx.intr.width, ctx.intr.height)
    )
    for k, base in enumerate(ctx.stops):
        rng = np.random.default_rng([seed, k, 7])
        guess = base.copy()
        a = np.deg2rad(rng.normal(0, s.robot_base_noise_deg))
        rot = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
        guess[:3, :3] = rot @ guess[:3, :3]
        guess[:2, 3] += rng.normal(0, s.robot_base_noise_m, 2)
        cams = ctx.robot.cameras_at(base)
        extras = [
            {
                "observation_id": f"stop-{k}",
                "camera_to_base": ctx.robot.observation_poses[n],
                "base_pose_guess": guess,
            }
            for n, _ in cams
        ]
        name = f"stop-{k}"
        write_views(
            ctx.world,
            out / name,
            [c for _, c in cams],
            robot_intr,
            ctx.cfg,
            seed + k,
            noise=s.depth_noise,
            extras=extras,
            meta={"source": "dovsg.sim", "stop": k},
        )
        names.append(name)
    return names


def fill_parents(
    entries: list[dict[str, Any]], before: dict[str, Any], after: dict[str, Any]
) -> None:
    pb, pa = parent_map(before), parent_map(after)
    for e in entries:
        e["old_parent"] = pb.get(e["object"], (None, None))[0]
        e["new_parent"] = pa.get(e["object"], (None, None))[0]
        e["old_relation"] = pb.get(e["object"], (None, None))[1]
        e["new_relation"] = pa.get(e["object"], (None, None))[1]


def apply_change(run: str | Path, level: str, seed: int, cfg: Config) -> Path:
    """Apply one change of ``level`` to the newest state of ``run``; returns the change folder."""
    run = Path(run)
    if level not in LEVELS:
        raise SimError(f"unknown change level {level!r} (known: {', '.join(LEVELS)})")
    if not (run / "gt" / "world.json").is_file():
        raise SimError(
            f"{run}: not a simulator run (no gt/world.json); make one with `dovsg sim scan`"
        )
    source, n = latest_world(run)
    out = run / "changes" / str(n)
    with SimWorld(load_world(source)) as world:
        ctx = make_context(world, run, cfg, np.random.default_rng([seed, LEVELS.index(level), n]))
        before = ground_truth_graph(world, cfg.classes, cfg.graph.inside_ratio)
        entries = apply_level(ctx, level)
        after = ground_truth_graph(world, cfg.classes, cfg.graph.inside_ratio)
        fill_parents(entries, before, after)
        obs = write_observations(ctx, out / "obs", seed)
        atomic_write_json(out / "scene_graph.json", after)
        atomic_write_json(out / "world.json", world.spec.to_dict())
    write_change_files(
        out,
        entries,
        {
            "index": n,
            "level": level,
            "seed": seed,
            "from": str(source.relative_to(run)),
            "observations": obs,
        },
    )
    return out


def write_change_files(out: Path, entries: list[dict[str, Any]], info: dict[str, Any]) -> None:
    """change.json is the list of formats.md; info.json says how the change was made."""
    atomic_write_json(
        out / "info.json",
        {
            "schema": "dovsg.sim_change",
            "version": 1,
            **info,
            "observations": [f"obs/{o}" for o in info.get("observations", [])],
        },
    )
    atomic_write_json(out / "change.json", entries)


__all__ = [
    "LEVELS",
    "Context",
    "apply_change",
    "apply_level",
    "fill_parents",
    "free_stops",
    "instance_centre",
    "latest_world",
    "make_context",
    "scan_viewpoints",
    "visible_from_stops",
    "write_change_files",
    "write_observations",
]
