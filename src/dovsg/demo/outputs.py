"""What the demo leaves to look at: the top view and scene-graph pictures, the rerun recording
and the Markdown summary of the report."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dovsg.config import Config


def pictures(
    run: Path, store: Any, scenario: Any, execution: Any, changed: set[str], cfg: Config
) -> dict[str, str]:
    from dovsg.viz.graph_plot import plot_graph
    from dovsg.viz.topview import plot_top_view

    first = store.load(1, keyframes=False)
    last = store.load(keyframes=False)
    arrows = []
    if scenario is not None:
        for e in scenario.applied:
            if e.get("old_pose") is not None and e.get("new_pose") is not None:
                a, b = np.asarray(e["old_pose"])[:3, 3], np.asarray(e["new_pose"])[:3, 3]
                arrows.append((a[:2].tolist(), b[:2].tolist(), f"{e['label']} ({e['level']})"))
    out = {
        "top_view": plot_top_view(
            last.objects,
            run / "top_view.png",
            title=f"memory v{last.version}: robot path, observation stops, changes",
            highlight=changed,
            path_xy=execution.path_xy,
            stops_xy=execution.stops_xy,
            arrows=arrows,
        ).name,
        "changes": plot_top_view(
            first.objects,
            run / "changes.png",
            title="memory v1 with the simulator's changes (blue) and the detected (red)",
            highlight=changed,
            arrows=arrows,
        ).name,
        "graph_before": plot_graph(
            first.graph, run / "graph_before.png", title="scene graph v1", highlight=changed
        ).name,
        "graph_after": plot_graph(
            last.graph,
            run / "graph_after.png",
            title=f"scene graph v{last.version}",
            highlight=changed,
        ).name,
    }
    return out


def recording(
    run: Path,
    store: Any,
    execution: Any,
    scenario: Any,
    reports: list[dict[str, Any] | None],
) -> Path:
    from dovsg.viz.recording import VersionView, write_recording

    last = store.load()
    frames = [k.to_frame(i) for i, k in enumerate(last.keyframes)]
    views = []
    for v, rep in zip(store.versions(), reports, strict=True):
        snap = store.load(v, keyframes=False)
        hot = {c["object"] for c in (rep or {}).get("changes", [])}
        views.append(VersionView(v, list(snap.objects), snap.graph, hot))
    path = None if execution.path_xy is None else lift_xy(execution.path_xy, 0.05)
    stops = None if execution.stops_xy is None else lift_xy(execution.stops_xy, 0.05)
    return write_recording(
        run / "recording.rrd", frames, views, path_xyz=path, stops_xyz=stops, application_id="dovsg"
    )


def lift_xy(xy: Any, z: float) -> np.ndarray:
    a = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    return np.c_[a, np.full(len(a), z)]


def markdown_summary(doc: dict[str, Any]) -> str:
    tasks = doc.get("tasks", [])
    done = sum(1 for t in tasks if t["ok"])
    score = doc["changes"].get("score")
    det = f"{len(score['detected'])}/{len(score['truth'])}" if score else "not scored"
    ran = any(t["ok"] is not None for t in tasks)
    head = f"{done} of {len(tasks)} tasks succeeded" if ran else "the tasks were not executed"
    return (
        f"{head}; scene changes detected {det}; memory versions {len(doc['memory']['versions'])}."
    )
