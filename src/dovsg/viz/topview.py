"""A top view (XY) of the object map: each object's voxels in its own colour, labelled."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from dovsg.mapping.objects import ObjectMap
from dovsg.memory.export import object_colour

Arrow = tuple[Sequence[float], Sequence[float], str]


def plot_top_view(
    objects: ObjectMap,
    out: str | Path,
    *,
    title: str = "object map (top view)",
    highlight: Iterable[str] = (),
    path_xy: Sequence[NDArray[np.float64]] | None = None,
    stops_xy: Sequence[NDArray[np.float64]] | None = None,
    arrows: Sequence[Arrow] = (),
) -> Path:
    """Write a PNG; ``highlight`` ids get a red outline, ``path_xy`` a robot path line,
    ``stops_xy`` triangles (where the robot observed) and ``arrows`` (from, to, text) blue
    arrows (e.g. the simulator's ground-truth moves)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    marked = set(highlight)
    fig, ax = plt.subplots(figsize=(8, 8), dpi=110)
    # tall things first, so small objects on top of furniture stay visible
    for obj in sorted(objects, key=lambda o: -len(o.voxels)):
        c = obj.voxels.centres()
        colour = object_colour(obj.id) / 255.0
        ax.scatter(c[:, 0], c[:, 1], s=0.5, color=colour, marker="s", linewidths=0)
        lo, hi = obj.bbox()
        cx, cy = obj.centroid()[:2]
        if obj.id in marked:
            ax.add_patch(
                Rectangle((lo[0], lo[1]), hi[0] - lo[0], hi[1] - lo[1], fill=False, lw=2, ec="red")
            )
        if len(obj.voxels) >= 30 or obj.id in marked:
            ax.text(cx, cy, f"{obj.label}\n{obj.id}", fontsize=6, ha="center", va="center")
    if path_xy is not None and len(path_xy):
        p = np.asarray(path_xy)
        ax.plot(p[:, 0], p[:, 1], "-", color="black", lw=1.5, label="robot path")
    if stops_xy is not None and len(stops_xy):
        q = np.asarray(stops_xy)
        ax.plot(q[:, 0], q[:, 1], "^", color="black", ms=7, label="observation stops")
    for start, end, text in arrows:
        ax.annotate(
            "",
            xy=(end[0], end[1]),
            xytext=(start[0], start[1]),
            arrowprops={"arrowstyle": "->", "color": "tab:blue", "lw": 2},
        )
        ax.text(end[0], end[1], text, fontsize=7, color="tab:blue", ha="left", va="bottom")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper right", fontsize=7)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return out
