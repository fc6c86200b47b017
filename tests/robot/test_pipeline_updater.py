"""The executor's adapter over the real memory update, on the ray-cast fixture room: held
objects leave the map at a Pick up and return (same id, moved) at a Place; the relocalised
base pose comes back; a refused update keeps the memory and the odometry."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dovsg import fixtures
from dovsg.change.held import held_objects
from dovsg.config import Config
from dovsg.graph import build_graph
from dovsg.io.native import NativeScanWriter
from dovsg.mapping.mapper import Mapper
from dovsg.memory import Keyframe, MemoryStore, load_memory, save_memory
from dovsg.perception.oracle import OraclePerception
from dovsg.perception.text import HashingTextEncoder
from dovsg.robot.memory_link import ARRIVED, PICKED, PLACED, SkillEvent
from dovsg.robot.pipeline_updater import PipelineUpdater, load_store_memory
from dovsg.robot.protocol import Observation
from dovsg.slam.reloc import FailureReason, RelocResult
from dovsg.types import RGBDFrame

W, H = 128, 96
INSTANCES = {i: {"label": n} for i, n in fixtures.LABELS.items() if i >= 3}
STOP = [fixtures.orbit_poses(12)[k] for k in (0, 1, 2)]
BASE = np.array([[1, 0, 0, 0.5], [0, 1, 0, 0.2], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _cfg() -> Config:
    cfg = Config()
    cfg.perception.text_encoder = "hashing"
    cfg.perception.oracle_miss_rate = 0.0
    cfg.perception.oracle_fragment_rate = 0.0
    cfg.perception.oracle_label_swap_rate = 0.0
    cfg.scan.depth_max_m = 4.0
    cfg.perception.max_mask_fraction = 0.8
    return cfg


class KnownPoses:
    """A relocaliser double: the views' true poses and a fixed base pose, or a failure."""

    def __init__(self, fail: bool = False) -> None:
        self.fail = fail

    def relocalise(self, views, prior=None) -> RelocResult:
        if self.fail:
            return RelocResult.failed(FailureReason.TOO_FEW_MATCHES, "no matches (test)")
        return RelocResult(BASE, tuple(STOP[: len(views)]))


def _render(mp: pytest.MonkeyPatch, solids: tuple, poses: list, tag: str):
    mp.setattr(fixtures, "SOLIDS", solids)
    intr = fixtures.default_intrinsics(W, H)
    out = []
    for k, pose in enumerate(poses):
        rgb, depth, inst = fixtures.render(pose, intr)
        out.append(
            (RGBDFrame(rgb, depth, intr, pose, f"{tag}{k:03d}", k, observation_id=tag), inst)
        )
    return out


@pytest.fixture(scope="module")
def scanned():
    mp = pytest.MonkeyPatch()
    try:
        views = _render(mp, fixtures.SOLIDS, fixtures.orbit_poses(12), "scan")
    finally:
        mp.undo()
    cfg = _cfg()
    masks = [m for _, m in views]
    oracle = OraclePerception(INSTANCES, lambda i: masks[i], cfg.perception, HashingTextEncoder())
    mapper = Mapper(cfg, expected_frames=len(views))
    for f, _ in views:
        mapper.integrate(f, oracle.frame(f))
    objects, _ = mapper.finalize()
    return objects, [f for f, _ in views]


def _store(tmp_path: Path, scanned) -> Path:
    objects, frames = scanned
    mem = tmp_path / "mem"
    graph = build_graph(objects, _cfg(), version=1)
    save_memory(mem, objects, graph, keyframes=[Keyframe.from_frame(f) for f in frames[::3]])
    return mem


def _observe(tmp_path: Path, mp: pytest.MonkeyPatch, solids: tuple, name: str) -> Observation:
    views = _render(mp, solids, STOP, name)
    out = tmp_path / name
    with NativeScanWriter(out, meta={"source": "test"}) as w:
        for v, m in views:
            w.add(v.with_pose(None), m)
        w.set_gt_instances(INSTANCES)
    return Observation(out, name, [v.with_pose(None) for v, _ in views])


def test_pick_keeps_the_object_aside_and_place_returns_it_moved(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, scanned
) -> None:
    mem = _store(tmp_path, scanned)
    cfg = _cfg()
    box_id = next(o.id for o in load_store_memory(mem).objects if o.label == "box")
    table, box, cabinet = fixtures.SOLIDS
    upd = PipelineUpdater(mem, cfg, relocaliser=KnownPoses())
    memory = load_store_memory(mem)
    # the robot picked the box: the stop's views no longer show it
    upd.skill_event(SkillEvent(PICKED, box_id))
    out = upd(memory, _observe(tmp_path, monkeypatch, (table, cabinet), "obs1"))
    assert out.base_to_world is not None and np.allclose(out.base_to_world, BASE)
    assert out.info["applied"] and out.info["event"] == PICKED
    assert box_id not in {o.id for o in out.memory.objects}
    assert box_id in held_objects(load_memory(mem, keyframes=False))
    versions = MemoryStore(mem).versions()
    assert versions == [1, 2, 3]  # the pick-up version, then the update's
    # the box is in the gripper, not gone: the update while it is carried does not report it
    carried = MemoryStore(mem).info(3).report or {}
    assert box_id not in {c["object"] for c in carried.get("changes", [])}
    # placed 0.3 m along -x: back in the map with its id, where the views now see it
    shift = np.eye(4)
    shift[0, 3] = -0.3
    moved = fixtures.Box("box", 4, (1.5, 1.3, 0.75), (1.8, 1.6, 0.95), box.colour)
    upd.skill_event(SkillEvent(PLACED, box_id, shift))
    out = upd(out.memory, _observe(tmp_path, monkeypatch, (table, moved, cabinet), "obs2"))
    placed = {o.id: o for o in out.memory.objects}
    assert box_id in placed and out.memory.version == 5
    c = placed[box_id].centroid()
    assert 1.45 <= c[0] <= 1.85 and 1.25 <= c[1] <= 1.65
    assert not held_objects(load_memory(mem, keyframes=False))
    assert [h["event"] for h in upd.history] == [PICKED, PLACED]


def test_a_refused_update_keeps_the_memory_and_gives_no_pose(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, scanned
) -> None:
    mem = _store(tmp_path, scanned)
    upd = PipelineUpdater(mem, _cfg(), relocaliser=KnownPoses(fail=True))
    memory = load_store_memory(mem)
    upd.skill_event(SkillEvent(ARRIVED))
    out = upd(memory, _observe(tmp_path, monkeypatch, fixtures.SOLIDS, "obs1"))
    assert out.base_to_world is None and out.memory is memory
    assert out.info["applied"] is False and "relocalisation failed" in out.info["refused"]
    assert MemoryStore(mem).versions() == [1]
