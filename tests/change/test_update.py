"""The local update on the ray-cast fixture: moved/removed/appeared, refusal, held objects."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

from dovsg import fixtures
from dovsg.change.held import HELD_EXTRA, HeldObjectError, pick_up, place
from dovsg.change.report import report_text
from dovsg.change.update import UpdateRefused, update_memory, update_objects
from dovsg.config import Config
from dovsg.graph import build_graph
from dovsg.io.native import NativeScanWriter
from dovsg.mapping.mapper import Mapper
from dovsg.memory import Keyframe, MemoryStore, load_memory, save_memory
from dovsg.perception.oracle import OraclePerception
from dovsg.perception.text import HashingTextEncoder
from dovsg.slam.reloc import FailureReason, RelocResult
from dovsg.types import RGBDFrame

W, H = 128, 96
INSTANCES = {i: {"label": n} for i, n in fixtures.LABELS.items() if i >= 3} | {
    6: {"label": "crate"},
    7: {"label": "low shelf"},
}


def _cfg() -> Config:
    cfg = Config()
    cfg.perception.text_encoder = "hashing"
    cfg.perception.oracle_miss_rate = 0.0
    cfg.perception.oracle_fragment_rate = 0.0
    cfg.perception.oracle_label_swap_rate = 0.0
    cfg.scan.depth_max_m = 4.0  # the fixture room is 4 m wide
    cfg.perception.max_mask_fraction = 0.8  # the table fills the small images
    return cfg


def _render(monkeypatch: pytest.MonkeyPatch, solids: tuple, poses: list, tag: str):
    monkeypatch.setattr(fixtures, "SOLIDS", solids)
    intr = fixtures.default_intrinsics(W, H)
    frames, masks = [], []
    for k, pose in enumerate(poses):
        rgb, depth, inst = fixtures.render(pose, intr)
        frames.append(RGBDFrame(rgb, depth, intr, pose, f"{tag}{k:03d}", k, observation_id=tag))
        masks.append(inst)
    return frames, masks


def _oracle(masks: list, cfg: Config) -> OraclePerception:
    return OraclePerception(INSTANCES, lambda i: masks[i], cfg.perception, HashingTextEncoder())


@pytest.fixture(scope="module")
def initial():
    """A memory-sized map of the fixture room from 12 orbit frames."""
    mp = pytest.MonkeyPatch()
    cfg = _cfg()
    try:
        frames, masks = _render(mp, fixtures.SOLIDS, fixtures.orbit_poses(12), "scan")
    finally:
        mp.undo()
    oracle = _oracle(masks, cfg)
    mapper = Mapper(cfg, expected_frames=len(frames))
    for f in frames:
        mapper.integrate(f, oracle.frame(f))
    objects, _ = mapper.finalize()
    return objects, build_graph(objects, cfg, version=1), frames


def _ids(objects) -> dict[str, str]:
    return {o.label: o.id for o in objects}


VIEW_POSES = [fixtures.orbit_poses(12)[k] for k in (0, 1, 2)]


def _update(monkeypatch, initial, solids):
    objects, _, frames = initial
    cfg = _cfg()
    views, masks = _render(monkeypatch, solids, VIEW_POSES, "stop")
    return update_objects(objects, views, _oracle(masks, cfg).frame, cfg, keyframes=frames)


def test_initial_map_has_the_three_solids(initial) -> None:
    assert set(_ids(initial[0])) >= {"table", "box", "cabinet"}


def test_moved_box_keeps_its_id(monkeypatch: pytest.MonkeyPatch, initial) -> None:
    table, box, cabinet = fixtures.SOLIDS
    moved = fixtures.Box("box", 4, (1.45, 1.6, 0.75), (1.75, 1.9, 0.95), box.colour)
    upd = _update(monkeypatch, initial, (table, moved, cabinet))
    ids = _ids(initial[0])
    kinds = {c.object: c.kind for c in upd.changes}
    assert kinds == {ids["box"]: "moved"}
    c = upd.changes[0]
    assert np.linalg.norm(np.subtract(c.new_centroid, c.old_centroid)) > 0.2
    new_centroid = upd.objects[ids["box"]].centroid()
    # the views see the box's near faces only: its centroid lies within the new box
    assert np.all(new_centroid >= np.subtract(moved.lo, 0.02))
    assert np.all(new_centroid <= np.add(moved.hi, 0.02))
    assert ids["box"] in upd.changed_ids  # (re-observed objects are in it too)
    assert len(initial[0][ids["box"]].voxels) > 0  # the input map is untouched


def test_removed_box_is_reported_removed(monkeypatch: pytest.MonkeyPatch, initial) -> None:
    table, _, cabinet = fixtures.SOLIDS
    upd = _update(monkeypatch, initial, (table, cabinet))
    ids = _ids(initial[0])
    assert [(c.object, c.kind) for c in upd.changes] == [(ids["box"], "removed")]
    assert ids["box"] not in upd.objects


def test_new_crate_appeared_where_the_scan_saw_floor(
    monkeypatch: pytest.MonkeyPatch, initial
) -> None:
    crate = fixtures.Box("crate", 6, (2.7, 0.7, 0.0), (2.95, 0.95, 0.3), (20, 200, 20))
    upd = _update(monkeypatch, initial, (*fixtures.SOLIDS, crate))
    appeared = [c for c in upd.changes if c.kind == "appeared"]
    assert [c.label for c in appeared] == ["crate"]
    assert appeared[0].evidence["seen_empty_before"] > 0.5
    assert all(c.kind == "appeared" for c in upd.changes)


def test_thin_thing_laid_on_the_table_appeared(monkeypatch: pytest.MonkeyPatch, initial) -> None:
    # 1.5 cm thick: no stored view saw through its place (the table top lies within the
    # removal's depth gap), but they saw the table's brown where it is green now
    base = fixtures.SOLIDS  # (each render patches fixtures.SOLIDS)
    sheet = fixtures.Box("crate", 6, (1.5, 1.1, 0.75), (1.75, 1.3, 0.765), (20, 200, 20))
    upd = _update(monkeypatch, initial, (*base, sheet))
    new = [c for c in upd.changes if c.label == "crate"]
    assert [c.kind for c in new] == ["appeared"]
    assert new[0].evidence["seen_empty_before"] < 0.3
    assert new[0].evidence["other_surface_before"] >= 0.5
    cfg = _cfg()
    cfg.change.appeared_other_surface_fraction = 1.01  # the rule off: only found
    objects, _, frames = initial
    views, masks = _render(monkeypatch, (*base, sheet), VIEW_POSES, "stop")
    off = update_objects(objects, views, _oracle(masks, cfg).frame, cfg, keyframes=frames)
    assert [c.kind for c in off.changes if c.label == "crate"] == ["found"]

    # under a furniture class's name (perception.large_classes; "low shelf" by its head
    # noun) it is a piece of that furniture newly seen, never "appeared" by this rule
    piece = fixtures.Box("low shelf", 7, sheet.lo, sheet.hi, sheet.colour)
    views, masks = _render(monkeypatch, (*base, piece), VIEW_POSES, "stop")
    named = update_objects(objects, views, _oracle(masks, _cfg()).frame, _cfg(), keyframes=frames)
    assert "appeared" not in {c.kind for c in named.changes}


def test_thin_thing_moved_a_few_centimetres_is_moved(monkeypatch: pytest.MonkeyPatch) -> None:
    # no view sees through a 1.5 cm sheet's old place: they see the table's brown there now
    base = fixtures.SOLIDS
    sheet = fixtures.Box("crate", 6, (1.5, 1.1, 0.75), (1.75, 1.3, 0.765), (20, 200, 20))
    cfg = _cfg()
    frames, masks = _render(monkeypatch, (*base, sheet), fixtures.orbit_poses(12), "scan")
    oracle = _oracle(masks, cfg)
    mapper = Mapper(cfg, expected_frames=len(frames))
    for f in frames:
        mapper.integrate(f, oracle.frame(f))
    objects, _ = mapper.finalize()
    ids = _ids(objects)
    moved = fixtures.Box("crate", 6, (1.5, 1.45, 0.75), (1.75, 1.65, 0.765), sheet.colour)
    views, vmasks = _render(monkeypatch, (*base, moved), VIEW_POSES, "stop")

    def kinds(c: Config) -> dict[str, str]:
        upd = update_objects(objects, views, _oracle(vmasks, c).frame, c, keyframes=frames)
        return {ch.object: ch.kind for ch in upd.changes if ch.label == "crate"}

    assert kinds(cfg) == {ids["crate"]: "moved"}
    # left in place and re-detected as a copy of its own: not taken for a sheet that left
    views_same, masks_same = _render(monkeypatch, (*base, sheet), VIEW_POSES, "stop")
    upd = update_objects(objects, views_same, _oracle(masks_same, cfg).frame, cfg, keyframes=frames)
    assert not [c for c in upd.changes if c.label == "crate" and c.kind != "found"]
    off = _cfg()
    off.change.appeared_other_surface_fraction = 1.01  # the other-surface rules off
    assert kinds(off) != {ids["crate"]: "moved"}


# ---- the memory ------------------------------------------------------------------------
class GivenPoses:
    """A relocaliser double: the views' own (true) poses, or a failure."""

    def __init__(self, poses: list, fail: bool = False) -> None:
        self.poses, self.fail = poses, fail

    def relocalise(self, views, prior=None) -> RelocResult:
        if self.fail:
            return RelocResult.failed(FailureReason.TOO_FEW_MATCHES, "no matches (test)")
        return RelocResult(np.eye(4), tuple(self.poses[: len(views)]))


def _memory(tmp_path: Path, initial) -> Path:
    objects, graph, frames = initial
    mem = tmp_path / "mem"
    save_memory(mem, objects, graph, keyframes=[Keyframe.from_frame(f) for f in frames[::3]])
    return mem


def _observation(tmp_path: Path, monkeypatch, solids) -> Path:
    views, masks = _render(monkeypatch, solids, VIEW_POSES, "stop-0")
    out = tmp_path / "obs" / "stop-0"
    with NativeScanWriter(out, meta={"source": "test"}) as w:
        for v, m in zip(views, masks, strict=True):
            w.add(v.with_pose(None), m)
        w.set_gt_instances(INSTANCES)
    return tmp_path / "obs"


def _digest(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def test_failed_relocalisation_leaves_memory_byte_identical(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, initial
) -> None:
    mem = _memory(tmp_path, initial)
    table, _, cabinet = fixtures.SOLIDS
    obs = _observation(tmp_path, monkeypatch, (table, cabinet))
    before = _digest(mem)
    with pytest.raises(UpdateRefused) as err:
        update_memory(mem, obs, _cfg(), relocaliser=GivenPoses(VIEW_POSES, fail=True))
    assert err.value.report["applied"] is False
    assert err.value.report["relocalisation"]["observations"][0]["failure"]["reason"] == (
        "too_few_matches"
    )
    assert "refused" in report_text(err.value.report)
    assert _digest(mem) == before
    assert MemoryStore(mem).versions() == [1]


def test_update_writes_a_version_with_report_and_keyframes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, initial
) -> None:
    mem = _memory(tmp_path, initial)
    table, _, cabinet = fixtures.SOLIDS
    obs = _observation(tmp_path, monkeypatch, (table, cabinet))
    res = update_memory(mem, obs, _cfg(), relocaliser=GivenPoses(VIEW_POSES))
    ids = _ids(initial[0])
    assert (res.version_from, res.version_to) == (1, 2)
    assert [(c["object"], c["kind"]) for c in res.report["changes"]] == [(ids["box"], "removed")]
    snap = load_memory(mem)
    assert snap.version == 2 and ids["box"] not in snap.objects
    assert ids["box"] not in snap.graph.nodes
    assert len(snap.keyframes) == 4 + 3
    assert MemoryStore(mem).info(2).report["changes"][0]["kind"] == "removed"
    assert ids["box"] in load_memory(mem, 1, keyframes=False).objects  # history keeps it


def test_pick_up_and_place_keep_the_id(tmp_path: Path, initial) -> None:
    mem = _memory(tmp_path, initial)
    cfg = _cfg()
    box = _ids(initial[0])["box"]
    v2 = pick_up(mem, box, cfg)
    snap = load_memory(mem, keyframes=False)
    assert snap.version == v2 and box not in snap.objects and HELD_EXTRA in snap.extras
    assert box not in snap.graph.nodes
    with pytest.raises(HeldObjectError):
        pick_up(mem, box, cfg)
    shift = np.eye(4)
    shift[:3, 3] = [-0.5, 0.0, 0.0]
    place(mem, box, shift, cfg)
    snap = load_memory(mem, keyframes=False)
    assert box in snap.objects and HELD_EXTRA not in snap.extras
    old = initial[0][box]
    assert np.allclose(snap.objects[box].centroid(), old.centroid() - [0.5, 0, 0], atol=0.01)
    assert np.allclose(np.asarray(snap.objects[box].visual_feature), np.asarray(old.visual_feature))
    with pytest.raises(HeldObjectError):
        place(mem, box, shift, cfg)


def test_cli_update_prints_one_json_report(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, initial
) -> None:
    import json

    from typer.testing import CliRunner

    from dovsg.cli import app

    objects, graph, _ = initial
    mem = tmp_path / "mem"
    save_memory(mem, objects, graph)  # no keyframes: nothing to relocalise against
    table, _, cabinet = fixtures.SOLIDS
    obs = _observation(tmp_path, monkeypatch, (table, cabinet))
    before = _digest(mem)
    res = CliRunner().invoke(
        app,
        ["--set", "perception.text_encoder=hashing", "update", str(mem), str(obs), "--json"],
    )
    assert res.exit_code != 0
    doc = json.loads(res.stdout)
    assert doc["applied"] is False and doc["relocalisation"]["ok"] is False
    assert doc["relocalisation"]["observations"][0]["failure"]["reason"] == "empty_memory"
    assert _digest(mem) == before
