"""``dovsg sim show``: a picture of a run a person can look at.

Top: a bird's-eye render of the world with every furniture and object label at its
ground-truth centroid. Bottom: a few frames of the scan (or of a change's observations).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from dovsg.config import Config
from dovsg.geometry.camera import project
from dovsg.geometry.transforms import look_at
from dovsg.sim.render import render
from dovsg.sim.scan import load_world
from dovsg.sim.spec import SimError
from dovsg.sim.world import SimWorld
from dovsg.types import Intrinsics


def _top_view(world: SimWorld, size: int, cfg: Config) -> tuple[np.ndarray, Intrinsics, np.ndarray]:
    room = world.spec.room
    fov = np.deg2rad(50.0)
    height = max(room.width, room.depth) / 2 / np.tan(fov / 2) + 0.6
    intr = Intrinsics(
        size / 2 / np.tan(fov / 2),
        size / 2 / np.tan(fov / 2),
        size / 2 - 0.5,
        size / 2 - 0.5,
        size,
        size,
    )
    pose = look_at(np.array([0.0, -1e-3, height]), np.zeros(3), up=(0.0, 1.0, 0.0))
    view = render(world, pose, intr, 0.05, height + 5.0)
    return view.rgb, intr, pose


def show_run(
    run: str | Path,
    out: str | Path | None = None,
    cfg: Config | None = None,
    change: int | None = None,
) -> Path:
    """Write the picture of a run (default ``RUN/show.png``; of change N with ``change``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dovsg.io import open_dataset

    cfg = cfg or Config()
    run = Path(run)
    base = run / "changes" / str(change) if change is not None else run / "gt"
    world_path, graph_path = base / "world.json", base / "scene_graph.json"
    if not world_path.is_file() or not graph_path.is_file():
        raise SimError(f"{base}: no world.json / scene_graph.json (is {run} a simulator run?)")
    graph = json.loads(graph_path.read_text(encoding="utf-8"))
    with SimWorld(load_world(world_path)) as world:
        top, intr, pose = _top_view(world, 720, cfg)
    views_dir = run
    if change is not None:
        obs = sorted((base / "obs").glob("stop-*"))
        views_dir = obs[0] if obs else run
    scan = open_dataset(views_dir)
    picks = np.linspace(0, len(scan) - 1, min(3, len(scan))).round().astype(int)
    fig = plt.figure(figsize=(12, 13))
    ax = fig.add_axes((0.02, 0.3, 0.96, 0.68))
    ax.imshow(top)
    ax.set_axis_off()
    nodes = [n for n in graph["nodes"] if "centroid" in n and not n.get("is_part")]
    pts = np.array([n["centroid"] for n in nodes])
    uv, _, ok = project(pts, intr, pose)
    for n, (u, v), good in zip(nodes, uv, ok, strict=True):
        if not good:
            continue
        big = n["key"].split("/")[0] in {f.key for f in world.spec.furniture}
        ax.plot(u, v, "o", ms=3, color="black" if big else "red")
        ax.annotate(
            n["label"],
            (u, v),
            xytext=(3, 3),
            textcoords="offset points",
            fontsize=9 if big else 7,
            weight="bold" if big else "normal",
            color="navy" if big else "darkred",
            bbox={"boxstyle": "round,pad=0.1", "fc": "white", "alpha": 0.6, "lw": 0},
        )
    room = world.spec.room
    ax.set_title(
        f"{room.kind} (seed {room.seed}, {room.width:.1f} x {room.depth:.1f} m)"
        + (f", after change {change}" if change is not None else "")
    )
    for j, idx in enumerate(picks):
        a = fig.add_axes((0.02 + j * 0.33, 0.02, 0.3, 0.26))
        a.imshow(scan.frame(int(idx)).rgb)
        a.set_title(f"view {idx}", fontsize=9)
        a.set_axis_off()
    target = (
        Path(out)
        if out is not None
        else run / ("show.png" if change is None else f"show-change-{change}.png")
    )
    target.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(target, dpi=80)
    plt.close(fig)
    return target
