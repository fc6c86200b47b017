from __future__ import annotations

import json
from collections import Counter

import numpy as np
import pytest

from dovsg.geometry.camera import backproject
from dovsg.io import open_dataset
from dovsg.sim.rooms import ROOM_TYPES
from dovsg.sim.scan import scan_room


@pytest.fixture(scope="module")
def runs(tmp_path_factory, sim_cfg):
    root = tmp_path_factory.mktemp("rooms")
    return {
        k: scan_room(k, 0, root / k, sim_cfg, frames=3, width=96, height=72) for k in ROOM_TYPES
    }


@pytest.mark.parametrize("room", ROOM_TYPES)
def test_each_room_scans_and_loads_through_the_readers(runs, room):
    scan = open_dataset(runs[room])
    assert len(scan) == 3 and scan.has_poses and scan.has_ground_truth
    frame = scan.frame(1)
    assert frame.rgb.shape == (72, 96, 3) and frame.depth.dtype == np.float32
    valid = frame.valid_depth
    assert 0.5 < valid.mean() < 1.0  # noise drops some pixels, most have depth
    mask = scan.gt_instance_mask(1)
    instances = scan.gt_instances
    assert set(np.unique(mask)) - {0} <= set(instances)
    floor_id = next(k for k, v in instances.items() if v["label"] == "floor")
    pts, _ = backproject(frame.depth, frame.intrinsics, mask == floor_id, frame.pose)
    assert len(pts) > 50 and abs(np.median(pts[:, 2])) < 0.01  # noisy depth, floor at z = 0


def test_ground_truth_graphs_are_trees_with_all_three_relations(runs, sim_cfg):
    relations: Counter[str] = Counter()
    for run in runs.values():
        graph = json.loads((run / "gt" / "scene_graph.json").read_text())
        ids = {n["id"] for n in graph["nodes"]}
        children = Counter(e["child"] for e in graph["edges"])
        assert set(children) == ids - {"floor"} and max(children.values()) == 1
        assert all(e["parent"] in ids for e in graph["edges"])
        labels = {n["id"]: n["label"] for n in graph["nodes"]}
        for e in graph["edges"]:
            relations[e["relation"]] += 1
            if e["relation"] == "belong":
                assert labels[e["child"]] in sim_cfg.classes.parts
            if e["relation"] == "inside":
                assert labels[e["parent"]] in sim_cfg.classes.containers
        handles = [e for e in graph["edges"] if labels[e["child"]] == "handle"]
        assert all(labels[e["parent"]] in {"drawer", "door"} for e in handles)
    assert relations["on"] and relations["inside"] and relations["belong"]


def test_a_second_scan_into_the_same_folder_is_refused(runs, sim_cfg):
    from dovsg.sim.spec import SimError

    with pytest.raises(SimError, match="already holds a scan"):
        scan_room("kitchen", 0, runs["kitchen"], sim_cfg, frames=1, width=32, height=24)
