"""The demo's scores and report rows: map quality against the simulator's instances, change
detection as ``dovsg bench changes`` counts it, and the rows of the memory's history."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dovsg.config import Config


def map_quality(reader: Any, indices: list[int], store: Any, cfg: Config) -> dict[str, Any]:
    from dovsg.eval.mapping_quality import ground_truth_instances, score_map

    views = ((reader.frame(i), reader.gt_instance_mask(i)) for i in indices)
    truth = ground_truth_instances(views, reader.gt_instances, cfg)
    return score_map(store.load(1, keyframes=False).objects, truth).as_dict()


def applied_row(e: dict[str, Any]) -> dict[str, Any]:
    keep = ("object", "label", "kind", "level", "old_parent", "new_parent", "distance_m")
    row = {k: e.get(k) for k in keep if k in e}
    for k in ("old_pose", "new_pose"):
        if e.get(k) is not None:
            row[k.replace("pose", "xyz")] = np.round(np.asarray(e[k])[:3, 3], 3).tolist()
    return row


def picked(episode: dict[str, Any] | None) -> dict[str, int]:
    """Memory id -> the memory version its pick-up wrote, for each object a Pick up of the
    episode took hold of."""
    out: dict[str, int] = {}
    for sub in (episode or {}).get("subtasks", []):
        if sub.get("action") != "Pick up":
            continue
        for a in sub.get("attempts", []):
            upd = a.get("detail", {}).get("memory_update") or {}
            version = upd.get("held_version") or upd.get("version")
            if a.get("ok") and a.get("target_id") and version is not None:
                out.setdefault(str(a["target_id"]), int(version))
    return out


def by_robot(own: dict[str, int], obj: str, version: int | None) -> bool:
    return obj in own and version is not None and int(version) >= own[obj]


def name_parents(rows: list[dict[str, Any]], names: dict[str, str]) -> list[dict[str, Any]]:
    """Change rows with ``old_parent_label`` / ``new_parent_label`` where the id is known."""
    for row in rows:
        for side in ("old", "new"):
            label = names.get(str(row.get(f"{side}_parent")))
            if label is not None:
                row[f"{side}_parent_label"] = label
    return rows


def gt_labels(sim_dir: Path, scenario: Any) -> dict[str, str]:
    """The simulator's node ids -> labels, before and after the changes."""
    from dovsg.demo.scenario import read_json

    out: dict[str, str] = {}
    for path in (sim_dir / "gt" / "scene_graph.json", scenario.change_dir / "scene_graph.json"):
        if path.is_file():
            out.update({str(n["id"]): str(n["label"]) for n in read_json(path).get("nodes", [])})
    return out


def name_map_parents(rows: list[dict[str, Any]], store: Any) -> list[dict[str, Any]]:
    """Detected change rows with their parents' labels as the memory had them: the old
    parent's in the version before the change, the new parent's in the version with it."""
    labels: dict[int, dict[str, str]] = {}

    def names(version: int) -> dict[str, str]:
        if version not in labels:
            labels[version] = {o.id: o.label for o in store.load(version, keyframes=False).objects}
        return labels[version]

    for row in rows:
        v = row.get("version")
        if v is None:
            continue
        for side, at in (("old", int(v) - 1), ("new", int(v))):
            label = names(at).get(str(row.get(f"{side}_parent"))) if at >= 1 else None
            if label is not None:
                row[f"{side}_parent_label"] = label
    return rows


def version_row(h: Any) -> dict[str, Any]:
    rep = h.report or {}
    return {
        "version": h.version,
        "created": h.created,
        "message": h.message,
        "objects": h.counts.get("objects"),
        "edges": h.counts.get("edges"),
        "keyframes": h.counts.get("keyframes"),
        "changes": len(rep.get("changes", [])) if h.version > 1 else 0,
    }


def observed_folders(robot_dir: Path) -> list[Path]:
    """The executor's observation folders (each a scan folder with ground-truth masks)."""
    if not robot_dir.is_dir():
        return []
    return [p for p in sorted(robot_dir.glob("obs_*")) if (p / "scan.json").is_file()]


def score_changes(
    reader: Any,
    indices: list[int],
    scenario: Any,
    observed: list[Path],
    store: Any,
    reports: list[dict[str, Any]],
    cfg: Config,
    own: dict[str, int] | None = None,
) -> dict[str, Any]:
    """Detected / missed / false as ``dovsg bench changes`` counts them (over all updates);
    the objects after are matched to the instances the ``observed`` folders saw. Changes of
    an object in ``own`` from the version its pick-up wrote on (the update takes a held
    object out of the map, then puts it where it was placed) are not scored."""
    from dovsg.eval.change_detection import match_objects, reader_instance_voxels, score_update
    from dovsg.io import open_dataset

    size = cfg.voxel.size_m
    before = reader_instance_voxels(reader, indices, size)
    after: dict[str, Any] = {}
    for obs in observed:
        r = open_dataset(obs)
        for name, vs in reader_instance_voxels(r, range(len(r)), size).items():
            after[name] = vs if name not in after else after[name].union(vs)
    old_match = match_objects(store.load(1, keyframes=False).objects, before)
    new_match = match_objects(store.load(keyframes=False).objects, after)
    reported = [
        c
        for rep in reports
        for c in rep.get("changes", [])
        if not by_robot(own or {}, c["object"], rep.get("version_to"))
    ]
    return score_update(reported, scenario.applied, old_match, new_match).to_dict()
