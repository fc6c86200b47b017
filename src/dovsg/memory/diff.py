"""What changed between two versions: objects added, removed or changed, and edge changes.

Works on the JSON side of a version only (object summaries and the graph), so ``history`` and
``diff`` never read voxel arrays.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dovsg.graph.scene_graph import SceneGraph


def diff_versions(
    old_objects: list[dict[str, Any]] | None,
    old_graph: SceneGraph | None,
    new_objects: list[dict[str, Any]],
    new_graph: SceneGraph,
) -> dict[str, Any]:
    """``{"objects": {"added", "removed", "changed"}, "edges": {"added", "removed", "changed"}}``.

    Object records are the ``objects`` list of an objects document (id, label, summary).
    """
    old = {r["id"]: r for r in old_objects or []}
    new = {r["id"]: r for r in new_objects}
    changed = []
    for oid in sorted(set(old) & set(new)):
        a, b = old[oid], new[oid]
        what = []
        if a["label"] != b["label"]:
            what.append("label")
        sa, sb = a.get("summary", {}), b.get("summary", {})
        if sa.get("voxel_digest") != sb.get("voxel_digest"):
            what.append("voxels")
        if sa.get("n_detections") != sb.get("n_detections"):
            what.append("detections")
        if what:
            rec: dict[str, Any] = {"id": oid, "label": b["label"], "what": what}
            if a["label"] != b["label"]:
                rec["old_label"] = a["label"]
            if sa.get("centroid") and sb.get("centroid"):
                rec["moved_m"] = float(np.linalg.norm(np.subtract(sb["centroid"], sa["centroid"])))
                rec["voxels"] = [sa.get("n_voxels"), sb.get("n_voxels")]
            changed.append(rec)
    objects = {
        "added": [{"id": i, "label": new[i]["label"]} for i in sorted(set(new) - set(old))],
        "removed": [{"id": i, "label": old[i]["label"]} for i in sorted(set(old) - set(new))],
        "changed": changed,
    }
    old_edges = {} if old_graph is None else old_graph.edges
    e_added, e_removed, e_changed = [], [], []
    for child in sorted(set(old_edges) | set(new_graph.edges)):
        a_e, b_e = old_edges.get(child), new_graph.edges.get(child)
        if a_e is None and b_e is not None:
            e_added.append({"child": child, "parent": b_e.parent, "relation": b_e.relation.value})
        elif b_e is None and a_e is not None:
            e_removed.append({"child": child, "parent": a_e.parent, "relation": a_e.relation.value})
        elif (
            a_e is not None
            and b_e is not None
            and (a_e.parent, a_e.relation) != (b_e.parent, b_e.relation)
        ):
            e_changed.append(
                {
                    "child": child,
                    "old_parent": a_e.parent,
                    "new_parent": b_e.parent,
                    "old_relation": a_e.relation.value,
                    "new_relation": b_e.relation.value,
                }
            )
    edges = {"added": e_added, "removed": e_removed, "changed": e_changed}
    return {"objects": objects, "edges": edges}


def diff_counts(diff: dict[str, Any]) -> dict[str, int]:
    """One-line summary numbers of a diff (for ``history``)."""
    o, e = diff["objects"], diff["edges"]
    return {
        "objects_added": len(o["added"]),
        "objects_removed": len(o["removed"]),
        "objects_changed": len(o["changed"]),
        "edges_changed": len(e["added"]) + len(e["removed"]) + len(e["changed"]),
    }
