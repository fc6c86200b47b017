from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from dovsg.io import open_dataset
from dovsg.sim.changes import apply_change
from dovsg.sim.render import render
from dovsg.sim.scan import load_world
from dovsg.sim.spec import SimError
from dovsg.sim.world import SimWorld
from dovsg.types import Intrinsics


def _state(path):
    """key -> pose (objects) and (furniture, part) -> joint value of a world.json."""
    world = json.loads(path.read_text())
    objects = {o["key"]: np.array(o["position"] + o["orientation"]) for o in world["objects"]}
    joints = {(f["key"], k): v for f in world["furniture"] for k, v in f["joints"].items()}
    return objects, joints


def _seen_initially(run):
    vis = json.loads((run / "gt" / "visibility.json").read_text())
    return {int(k) for k, v in vis["pixels"].items() if max(v.values()) >= vis["min_pixels"]}


@pytest.fixture
def run(kitchen_run, tmp_path):
    copy = tmp_path / "run"
    shutil.copytree(kitchen_run, copy)
    return copy


def _apply(run, level, seed, cfg):
    folder = apply_change(run, level, seed, cfg)
    entries = json.loads((folder / "change.json").read_text())
    before_obj, before_j = _state(run / "gt" / "world.json")
    after_obj, after_j = _state(folder / "world.json")
    moved = {k for k in before_obj if np.abs(before_obj[k] - after_obj[k]).max() > 1e-6}
    added = set(after_obj) - set(before_obj)
    changed_joints = {k for k in before_j if abs(before_j[k] - after_j.get(k, 0.0)) > 1e-9}
    changed_joints |= {k for k in after_j if k not in before_j and after_j[k] != 0.0}
    return folder, entries, moved, added, changed_joints


def _pixels_from_scan_frames(run, world_path, gt_id, frames, sim_cfg):
    """Pixels of instance ``gt_id`` in the given scan frames, rendered in world ``world_path``."""
    index = json.loads((run / "scan.json").read_text())
    intr = Intrinsics.from_dict(index["intrinsics"])
    with SimWorld(load_world(world_path)) as world:
        inst = next(i for i in world.instances if i.gt_id == gt_id)
        out = []
        for f in frames:
            pose = np.asarray(index["frames"][f]["camera_to_world"])
            view = render(world, pose, intr, sim_cfg.sim.near_m, sim_cfg.sim.far_m)
            out.append(int((view.instances == inst.instance_id).sum()))
        return out


def _best_frames(run, key, k):
    instances = json.loads((run / "gt" / "instances.json").read_text())["instances"]
    iid = next(i for i, v in instances.items() if v["key"] == key)
    vis = json.loads((run / "gt" / "visibility.json").read_text())
    px = vis["pixels"][iid]
    return [int(f) for f, _ in sorted(px.items(), key=lambda kv: -kv[1])[:k]], vis["min_pixels"]


def _check_observations(folder):
    info = json.loads((folder / "info.json").read_text())
    assert info["observations"]
    for rel in info["observations"]:
        obs = open_dataset(folder / rel)
        f = obs.frame(0)
        assert f.observation_id is not None and f.camera_to_base is not None
        assert f.base_pose_guess is not None and obs.has_ground_truth


def test_minor_moves_one_object_a_little_on_the_same_support(run, sim_cfg):
    folder, entries, moved, added, joints = _apply(run, "minor", 0, sim_cfg)
    assert len(entries) == 1 and not added and not joints
    (e,) = entries
    assert e["kind"] == "moved" and e["level"] == "minor"
    assert moved == {e["key"]}
    assert e["old_parent"] == e["new_parent"] and e["old_relation"] == "on"
    shift = np.hypot(*(np.asarray(e["new_pose"])[:2, 3] - np.asarray(e["old_pose"])[:2, 3]))
    assert sim_cfg.sim.minor_min_m <= shift <= sim_cfg.sim.minor_max_m
    frames, min_px = _best_frames(run, e["key"], 1)
    (after,) = _pixels_from_scan_frames(run, folder / "world.json", e["object"], frames, sim_cfg)
    assert after >= min_px  # still visible from the viewpoint that saw it best
    _check_observations(folder)


def test_positional_moves_one_object_far_to_another_support(run, sim_cfg):
    folder, entries, moved, added, joints = _apply(run, "positional", 0, sim_cfg)
    assert len(entries) == 1 and not added and not joints
    (e,) = entries
    assert e["kind"] == "moved" and moved == {e["key"]}
    assert e["old_parent"] != e["new_parent"]
    shift = np.hypot(*(np.asarray(e["new_pose"])[:2, 3] - np.asarray(e["old_pose"])[:2, 3]))
    assert shift >= sim_cfg.sim.positional_min_m
    frames, min_px = _best_frames(run, e["key"], 3)
    before = _pixels_from_scan_frames(run, run / "gt" / "world.json", e["object"], frames, sim_cfg)
    after = _pixels_from_scan_frames(run, folder / "world.json", e["object"], frames, sim_cfg)
    assert max(before) >= min_px and max(after) < min_px  # gone from where it was seen
    graph = json.loads((folder / "scene_graph.json").read_text())
    assert {"child": e["object"], "parent": e["new_parent"]}.items() <= next(
        x for x in graph["edges"] if x["child"] == e["object"]
    ).items()
    _check_observations(folder)


@pytest.mark.parametrize(("seed", "opens"), [(0, False), (2, True)])  # both ways, deterministic
def test_appearance_reveals_a_hidden_object_and_lists_every_side_effect(run, sim_cfg, seed, opens):
    folder, entries, moved, added, joints = _apply(run, "appearance", seed, sim_cfg)
    assert bool(joints) == opens
    appeared = [e for e in entries if e["kind"] == "appeared"]
    assert appeared
    seen = _seen_initially(run)
    instances = json.loads((run / "gt" / "instances.json").read_text())["instances"]
    seen_ids = {instances[str(i)]["id"] for i in seen if str(i) in instances}
    assert not any(e["object"] in seen_ids for e in appeared)
    listed_objects = {e["key"] for e in entries if "/" not in e["key"]}
    assert moved | added == listed_objects - ({e["key"] for e in appeared} - moved - added)
    if added:  # a new object was placed
        assert len(entries) == 1 and not joints and added == {appeared[0]["key"]}
    else:  # a drawer or door opened: it and its handle moved, nothing else changed
        parts = {e["label"] for e in entries if "/" in e["key"]}
        assert "handle" in parts and parts & {"drawer", "door"} and len(joints) == 1
    _check_observations(folder)


def test_changes_accumulate_and_bad_levels_are_refused(run, sim_cfg):
    first = apply_change(run, "minor", 3, sim_cfg)
    second = apply_change(run, "minor", 4, sim_cfg)
    assert first.name == "1" and second.name == "2"
    info = json.loads((second / "info.json").read_text())
    assert info["from"] == "changes/1/world.json"
    with pytest.raises(SimError, match="unknown change level"):
        apply_change(run, "teleport", 0, sim_cfg)
