"""The scene graph drawn as a tree: floor at the top, relations on the edges."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from dovsg.graph.scene_graph import SceneGraph
from dovsg.types import FLOOR_ID

RELATION_COLOURS = {"on": "tab:blue", "belong": "tab:green", "inside": "tab:orange"}


def tree_layout(graph: SceneGraph) -> dict[str, tuple[float, float]]:
    """Leaves spread evenly along x; each parent centred over its children; depth down y."""
    children = graph.children_index()
    pos: dict[str, tuple[float, float]] = {}
    next_leaf = [0.0]

    def place(nid: str, depth: int) -> float:
        kids = children.get(nid, [])
        if not kids:
            x = next_leaf[0]
            next_leaf[0] += 1.0
        else:
            xs = [place(k, depth + 1) for k in kids]
            x = (min(xs) + max(xs)) / 2
        pos[nid] = (x, -float(depth))
        return x

    place(FLOOR_ID, 0)
    return pos


def plot_graph(
    graph: SceneGraph, out: str | Path, *, title: str = "scene graph", highlight: Iterable[str] = ()
) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    marked = set(highlight)
    pos = tree_layout(graph)
    width = max(6.0, 0.45 * max(1, sum(1 for _ in pos)) ** 0.9)
    depth = 1 + max((-y for _, y in pos.values()), default=0)
    fig, ax = plt.subplots(figsize=(min(width, 40), 1.4 * depth + 1), dpi=100)
    for child, edge in graph.edges.items():
        (x0, y0), (x1, y1) = pos[edge.parent], pos[child]
        colour = RELATION_COLOURS.get(edge.relation.value, "grey")
        ax.plot([x0, x1], [y0, y1], "-", color=colour, lw=1)
        ax.text((x0 + x1) / 2, (y0 + y1) / 2, edge.relation.value, fontsize=5, color=colour)
    for nid, (x, y) in pos.items():
        node = graph.nodes[nid]
        hot = nid in marked
        ax.text(
            x,
            y,
            node.label if nid == FLOOR_ID else f"{node.label}\n{nid}",
            fontsize=6,
            ha="center",
            va="center",
            rotation=0 if nid == FLOOR_ID else 60,
            bbox={
                "boxstyle": "round",
                "fc": "mistyrose" if hot else "white",
                "ec": "red" if hot else "grey",
            },
        )
    ax.set_axis_off()
    ax.set_title(title)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return out
