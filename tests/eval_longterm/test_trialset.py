"""Trial keys, ordering, options, and the executable-trial filter's bookkeeping."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dovsg.eval.longterm.trialset import (
    LongtermError,
    Paths,
    TrialKey,
    known_in_map,
    parse_levels,
    read_trial,
    room_list,
    trial_keys,
)


def test_trial_id_round_trip_and_paths(tmp_path: Path) -> None:
    key = TrialKey(3, "living_room", 7, "positional")
    assert key.id == "living_room-s7/positional-3"
    assert TrialKey.parse(key.id) == key
    paths = Paths(tmp_path)
    assert paths.log(key, "dovsg") == tmp_path / "logs/living_room-s7/positional-3/dovsg.json"
    assert paths.trial(key) == tmp_path / "rooms/living_room-s7/lt-trials/positional-3"
    with pytest.raises(LongtermError, match="malformed"):
        TrialKey.parse("kitchen/minor")


def test_keys_are_index_major_and_seeded() -> None:
    keys = trial_keys(["kitchen", "office"], ["minor", "positional"], 2, 0)
    assert len(keys) == 8
    # every (room, level) gets its trial 0 before any trial 1: a budget cut covers all levels
    assert [k.index for k in keys[:4]] == [0, 0, 0, 0]
    assert {(k.room, k.level) for k in keys[:4]} == {
        (r, lv) for r in ("kitchen", "office") for lv in ("minor", "positional")
    }
    assert trial_keys(["kitchen"], ["minor"], 1, 0) == [TrialKey(0, "kitchen", 0, "minor")]
    with pytest.raises(LongtermError):
        trial_keys(["kitchen"], ["minor"], 0, 0)


def test_options_are_checked() -> None:
    assert room_list(2) == ["kitchen", "living_room"]
    with pytest.raises(LongtermError, match="--rooms"):
        room_list(5)
    assert parse_levels("minor, positional,minor") == ["minor", "positional"]
    with pytest.raises(LongtermError, match="unknown"):
        parse_levels("minor,huge")


def test_read_trial_needs_a_start_pose(tmp_path: Path) -> None:
    p = tmp_path / "trial.json"
    p.write_text(json.dumps({"schema": "dovsg.sim_trial", "level": "minor"}))
    with pytest.raises(LongtermError, match="start pose"):
        read_trial(p)
    p.write_text("{")
    with pytest.raises(LongtermError, match="unreadable"):
        read_trial(p)


def test_known_in_map_filter(tmp_path: Path) -> None:
    from dovsg.geometry.voxels import VoxelSet
    from dovsg.graph import build_graph
    from dovsg.mapping.objects import MapObject, ObjectMap
    from dovsg.memory import save_memory

    objs = ObjectMap()
    cup = np.array([[1.0, 1.0, 0.8], [1.02, 1.0, 0.82]])
    table = np.array([[1.0, 1.0, 0.75], [1.4, 1.3, 0.75], [0.6, 0.7, 0.75]])
    for label, pts in (("cup", cup), ("table", table)):
        oid = objs.new_id()
        objs.add(MapObject(oid, label, VoxelSet.from_points(pts, size=0.01)))
    save_memory(tmp_path / "m.mem", objs, build_graph(objs), config={}, message="t")
    run = tmp_path / "run"
    (run / "gt").mkdir(parents=True)
    nodes = [
        {"id": "floor", "label": "floor"},
        {
            "id": "body:1",
            "label": "cup",
            "bbox_min": [0.97, 0.97, 0.76],
            "bbox_max": [1.05, 1.03, 0.85],
        },
        {
            "id": "body:2",
            "label": "table",
            "bbox_min": [0.5, 0.6, 0.0],
            "bbox_max": [1.5, 1.4, 0.76],
        },
        {"id": "body:3", "label": "mug", "bbox_min": [3.0, 3.0, 0.0], "bbox_max": [3.1, 3.1, 0.1]},
    ]
    (run / "gt" / "scene_graph.json").write_text(json.dumps({"nodes": nodes, "edges": []}))
    known = known_in_map(tmp_path / "m.mem", run)
    assert known("body:1") and known("body:2")
    assert not known("body:3")  # no mug in the map
    assert not known("body:99")  # not an instance
