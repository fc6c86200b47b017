from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dovsg.graph import build_graph
from dovsg.graph.layouts import kitchen
from dovsg.mapping.objects import MapObject, ObjectMap
from dovsg.memory import (
    CorruptStoreError,
    Keyframe,
    MemoryStore,
    NewerSchemaError,
    Snapshot,
    StoreError,
    load_memory,
    save_memory,
)
from dovsg.types import Intrinsics

INTR = Intrinsics(50.0, 50.0, 15.5, 11.5, 32, 24)


def object_map(seed: int = 0) -> ObjectMap:
    rng = np.random.default_rng(seed)
    om = ObjectMap()
    for obj in kitchen().objects.values():
        obj.visual_feature = rng.normal(size=8).astype(np.float32)
        obj.text_feature = None if obj.label == "lamp" else rng.normal(size=4).astype(np.float32)
        obj.n_detections = int(rng.integers(1, 9))
        obj.label_votes = {obj.label: 2.5, "thing": 0.5}
        obj.meta = {"first_seen": 3}
        om.add(obj)
    return om


def keyframe(i: int) -> Keyframe:
    rng = np.random.default_rng(i)
    pose = np.eye(4)
    pose[:3, 3] = [i, 0, 1.5]
    return Keyframe(
        f"kf{i}",
        rng.integers(0, 255, (24, 32, 3), dtype=np.uint8),
        rng.random((24, 32), dtype=np.float32),
        pose,
        INTR,
        {"observation_id": f"stop-{i}"},
    )


def assert_same_objects(a: ObjectMap, b: ObjectMap) -> None:
    assert a.ids() == b.ids() and a.next_index == b.next_index
    for x, y in zip(a, b, strict=True):
        assert (x.label, x.n_detections, x.is_part, x.label_votes, x.meta) == (
            y.label,
            y.n_detections,
            y.is_part,
            y.label_votes,
            y.meta,
        )
        assert x.voxels.equals(y.voxels)
        for f in ("visual_feature", "text_feature"):
            fx, fy = getattr(x, f), getattr(y, f)
            assert (fx is None and fy is None) or np.array_equal(fx, fy)


def test_round_trip_every_component(tmp_path: Path) -> None:
    om = object_map()
    graph = build_graph(om, version=1)
    extras: dict[str, tuple[dict[str, Any], dict[str, Any]]] = {
        "reloc": (
            {"poses": np.eye(4)[None], "kp_xyz": np.ones((5, 3), np.float32)},
            {"ids": ["kf0"]},
        )
    }
    v = save_memory(
        tmp_path / "m",
        om,
        graph,
        keyframes=[keyframe(0), keyframe(1)],
        extras=extras,
        config={"graph": {"a": 1}},
    )
    assert v == 1
    snap = load_memory(tmp_path / "m")
    assert snap.version == 1
    assert_same_objects(om, snap.objects)
    assert snap.graph.edges == graph.edges and snap.graph.nodes == graph.nodes
    assert [k.id for k in snap.keyframes] == ["kf0", "kf1"]
    k0 = keyframe(0)
    assert np.array_equal(snap.keyframes[0].rgb, k0.rgb) and np.array_equal(
        snap.keyframes[0].depth, k0.depth
    )
    assert np.array_equal(snap.keyframes[0].pose, k0.pose) and snap.keyframes[0].intrinsics == INTR
    assert snap.keyframes[0].meta == {"observation_id": "stop-0"}
    assert np.array_equal(snap.extras["reloc"][0]["kp_xyz"], np.ones((5, 3))) and snap.extras[
        "reloc"
    ][1] == {"ids": ["kf0"]}
    assert snap.config == {"graph": {"a": 1}}
    # the planner's label reader finds the graph copy of the newest version
    assert (tmp_path / "m" / "versions" / "000001" / "scene_graph.json").is_file()
    # no pickles: every npz loads with allow_pickle=False
    for p in (tmp_path / "m" / "blobs").rglob("*.npz"):
        np.load(p, allow_pickle=False)


def test_versions_history_and_shared_blobs(tmp_path: Path) -> None:
    store = MemoryStore.create(tmp_path / "m")
    om = object_map()
    kfs = [keyframe(i) for i in range(3)]
    store.commit(Snapshot(om, build_graph(om), kfs), "initial map")
    n_blobs = len(list((tmp_path / "m" / "blobs").rglob("*.*")))
    # the mug moves onto the tray area, the lamp is removed, a ball appears
    om2 = object_map()
    t = np.eye(4)
    t[:3, 3] = [0.35, -0.1, 0.02]
    mug = om2["mug"]
    om2.objects["mug"] = MapObject(
        "mug",
        "mug",
        mug.voxels.transformed(t),
        mug.visual_feature,
        n_detections=mug.n_detections,
        label_votes=mug.label_votes,
        meta=mug.meta,
    )
    om2.remove("lamp")
    om2.add(MapObject(om2.new_id(), "ball", kitchen().objects["apple"].voxels))
    v2 = store.commit(
        Snapshot(om2, build_graph(om2), [*kfs, keyframe(3)]), "scene change", report={"changes": []}
    )
    assert v2 == 2
    # unchanged keyframes are not stored again: one new keyframe blob + objects/graph/config
    assert len(list((tmp_path / "m" / "blobs").rglob("*.*"))) <= n_blobs + 5
    hist = store.history()
    assert [h.version for h in hist] == [1, 2] and hist[1].parent == 1
    assert hist[0].message == "initial map" and hist[1].report == {"changes": []}
    ch = hist[1].changes["objects"]
    assert ch["removed"] == [{"id": "lamp", "label": "lamp"}]
    assert ch["added"] == [{"id": "o0", "label": "ball"}]
    assert [c["id"] for c in ch["changed"]] == ["mug"] and ch["changed"][0][
        "moved_m"
    ] == pytest.approx(0.3645, abs=0.006)
    assert hist[1].counts["objects_changed"] == 1 and hist[1].counts["keyframes"] == 4
    # any version loads
    assert "lamp" in store.load(1).objects and "lamp" not in store.load(2).objects
    assert len(store.load(1).keyframes) == 3 and store.load(2, keyframes=False).keyframes == []
    with pytest.raises(StoreError, match=r"no version 7 \(versions: 1..2\)"):
        store.load(7)


def test_corrupt_files_are_rejected_clearly(tmp_path: Path) -> None:
    om = object_map()
    save_memory(tmp_path / "m", om, build_graph(om), keyframes=[keyframe(0)])
    store = MemoryStore(tmp_path / "m")
    manifest = tmp_path / "m" / "versions" / "000001" / "manifest.json"
    blob = tmp_path / "m" / json.loads(manifest.read_text())["components"]["objects"]["arrays"]
    data = bytearray(blob.read_bytes())
    data[len(data) // 2] ^= 0xFF
    blob.write_bytes(bytes(data))
    with pytest.raises(CorruptStoreError, match=r"corrupt.*checksum"):
        store.load()
    blob.unlink()
    with pytest.raises(CorruptStoreError, match="missing"):
        store.load()
    manifest.write_text('{"schema": "dovsg.memory.version", "schema_')
    with pytest.raises(CorruptStoreError, match=r"manifest.json: corrupt JSON"):
        store.load(1)
    with pytest.raises(StoreError, match="not a dovsg memory"):
        MemoryStore(tmp_path)


def test_newer_schema_is_rejected(tmp_path: Path) -> None:
    om = object_map()
    save_memory(tmp_path / "m", om, build_graph(om))
    meta = tmp_path / "m" / "memory.json"
    doc = json.loads(meta.read_text())
    doc["schema_version"] = 99
    meta.write_text(json.dumps(doc))
    with pytest.raises(NewerSchemaError, match=r"schema_version 99.*upgrade dovsg"):
        MemoryStore(tmp_path / "m")


def test_unjsonable_meta_is_refused(tmp_path: Path) -> None:
    om = object_map()
    om["mug"].meta = {"bad": object()}
    with pytest.raises(StoreError, match="mug meta is not JSON"):
        save_memory(tmp_path / "m", om, build_graph(om))


_WRITER = """
import sys, numpy as np
from dovsg.memory import Keyframe, MemoryStore, Snapshot
from dovsg.graph import build_graph
from dovsg.graph.layouts import kitchen
from dovsg.mapping.objects import ObjectMap
from dovsg.types import Intrinsics
store = MemoryStore(sys.argv[1])
om = ObjectMap()
for o in kitchen().objects.values():
    om.add(o)
rng = np.random.default_rng(int(sys.argv[2]))
intr = Intrinsics(300.0, 300.0, 159.5, 119.5, 320, 240)
kfs = [Keyframe(f"big{i}", rng.integers(0, 255, (240, 320, 3), dtype=np.uint8),
                rng.random((240, 320), dtype=np.float32), np.eye(4), intr) for i in range(60)]
print("writing", flush=True)
store.commit(Snapshot(om, build_graph(om), kfs), "big update")
print("done", flush=True)
"""


def test_writer_killed_mid_save_leaves_previous_version_loadable(tmp_path: Path) -> None:
    root = tmp_path / "m"
    om = object_map()
    save_memory(root, om, build_graph(om), keyframes=[keyframe(0)], message="v1")
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2] / "src")}
    killed_mid_save = 0
    last_mid_save = False
    for attempt, delay in enumerate((0.0, 0.05, 0.15)):
        before = MemoryStore(root).versions()
        proc = subprocess.Popen(
            [sys.executable, "-c", _WRITER, str(root), str(attempt)],
            env=env,
            stdout=subprocess.PIPE,
            text=True,
        )
        assert proc.stdout is not None and proc.stdout.readline().strip() == "writing"
        deadline = time.monotonic() + 30
        while (
            not any((root / "tmp").glob("*"))
            and time.monotonic() < deadline
            and proc.poll() is None
        ):
            time.sleep(0.002)
        time.sleep(delay)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        after = MemoryStore(root).versions()
        last_mid_save = after == before
        if last_mid_save:
            killed_mid_save += 1
        else:  # the kill came after publishing: the new version must be whole
            assert after == [*before, before[-1] + 1]
            assert len(MemoryStore(root).load().keyframes) == 60
        snap = MemoryStore(root).load(1)
        assert_same_objects(om, snap.objects)
        assert [k.id for k in snap.keyframes] == ["kf0"]
    assert killed_mid_save >= 1
    # a writer killed mid-save may leave debris in tmp/ (none if it died before writing: the
    # next writer sweeps stale debris first, so its presence here is a race); the next commit
    # must leave tmp/ empty
    store = MemoryStore(root)
    v = store.commit(Snapshot(om, build_graph(om)), "after the crash")
    assert v == store.versions()[-1] and not any((root / "tmp").iterdir())  # ... swept by the next


def test_write_map_builds_the_graph_and_versions(tmp_path: Path) -> None:
    from dovsg.config import Config
    from dovsg.memory import write_map

    om = object_map()
    cfg = Config()
    assert write_map(tmp_path / "m", om, cfg, report={"frames": 3}, message="dovsg map scan") == 1
    assert write_map(tmp_path / "m", om, cfg) == 2
    snap = load_memory(tmp_path / "m", 2)
    assert snap.graph.parent("mug") == "table" and snap.graph.edges["mug"].version == 2
    assert snap.config["graph"]["footprint_cover"] == cfg.graph.footprint_cover
    info = MemoryStore(tmp_path / "m").info(1)
    assert info.report == {"frames": 3} and info.message == "dovsg map scan"
    assert MemoryStore(tmp_path / "m").info(2).counts["objects_changed"] == 0
