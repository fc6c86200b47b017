"""Stop-pose sanity (issue 9): a stop relocalised 5 degrees off is re-refined against the map,
and independent objects moving by one rigid transform refuse the update."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from dovsg import fixtures
from dovsg.change.observations import Observation
from dovsg.change.pose_check import coherent_motion, refine_stop
from dovsg.change.update import plan_update
from dovsg.config import ChangeConfig, RelocConfig
from dovsg.geometry.transforms import rotation_angle_deg
from dovsg.slam.reloc import RelocResult
from dovsg.slam.reloc.database import KeyframeCloud, keyframe_clouds

from .test_update import VIEW_POSES, _cfg, _oracle, _render, initial  # noqa: F401

SIZES = [0.04, 0.02, 0.01]
DEG = 5.0  # a stop relocalised this far off (kitchen: up to 3.6 deg; the fixture room is small)


class Clouds:
    """The keyframe clouds part of a relocalisation index, from posed frames."""

    def __init__(self, frames: list) -> None:
        self.voxel_sizes_m = SIZES
        self._clouds = [keyframe_clouds(f, SIZES, RelocConfig()) for f in frames]

    def __len__(self) -> int:
        return len(self._clouds)

    def cloud(self, keyframes, scale: int) -> KeyframeCloud:
        parts = [self._clouds[k][scale] for k in keyframes]
        return KeyframeCloud(
            *(np.concatenate([getattr(p, n) for p in parts]) for n in ("xyz", "rgb", "normals"))
        )


def _yaw_about(pose: np.ndarray, deg: float, pivot: np.ndarray) -> np.ndarray:
    """World -> world rotation by ``deg`` about the vertical axis through ``pivot``."""
    a = np.radians(deg)
    t = np.eye(4)
    t[:3, :3] = [[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]]
    t[:3, 3] = pivot - t[:3, :3] @ pivot
    return t


class WrongPoses:
    """A relocaliser double that returns the views' poses turned DEG degrees, with an index."""

    def __init__(self, poses: list, database: Clouds, deg: float) -> None:
        pivot = np.mean([p[:3, 3] for p in poses], axis=0)
        self.poses = [_yaw_about(p, deg, pivot) @ p for p in poses]
        self.database = database

    def relocalise(self, views, prior=None) -> RelocResult:
        return RelocResult(np.eye(4), tuple(self.poses[: len(views)]))


@pytest.fixture(scope="module")
def clouds(initial) -> Clouds:  # noqa: F811
    return Clouds(initial[2])


def _stop(monkeypatch: pytest.MonkeyPatch):
    cfg = _cfg()
    views, masks = _render(monkeypatch, fixtures.SOLIDS, VIEW_POSES, "stop")
    obs = Observation(Path("stop-0"), [v.with_pose(None) for v in views], _oracle(masks, cfg).frame)
    return cfg, views, obs


def test_refinement_recovers_a_stop_turned_five_degrees(
    monkeypatch: pytest.MonkeyPatch, clouds: Clouds
) -> None:
    cfg, views, _ = _stop(monkeypatch)
    wrong = WrongPoses(VIEW_POSES, clouds, DEG)
    posed = [replace(v, pose=p) for v, p in zip(views, wrong.poses, strict=True)]
    ref = refine_stop(posed, clouds, cfg.change)
    assert ref is not None and ref.adopted
    assert ref.fitness_after - ref.fitness_before >= cfg.change.pose_refine_min_gain
    for v, truth in zip(posed, VIEW_POSES, strict=True):
        fixed = ref.correction @ v.pose
        assert rotation_angle_deg(fixed, truth) < 0.3
        assert np.linalg.norm(fixed[:3, 3] - truth[:3, 3]) < 0.01
    # the true poses gain nothing: the correction is not adopted
    right = refine_stop(views, clouds, cfg.change)
    assert right is not None and not right.adopted


def test_update_from_a_wrong_stop_pose_reports_no_false_change(
    monkeypatch: pytest.MonkeyPatch,
    initial,  # noqa: F811
    clouds: Clouds,
) -> None:
    objects, graph, frames = initial
    cfg, _, obs = _stop(monkeypatch)
    reloc = WrongPoses(VIEW_POSES, clouds, DEG)
    off = replace(cfg, change=replace(cfg.change, pose_refine=False, pose_check_min_moved=99))
    without = plan_update(objects, graph, 1, [obs], reloc, off, frames)
    assert without.report["changes"], "a 5-degree pose error should fake changes"
    plan = plan_update(objects, graph, 1, [obs], reloc, cfg, frames)
    assert plan.report["changes"] == []
    ref = plan.report["relocalisation"]["observations"][0]["pose_refinement"]
    assert ref["adopted"] and abs(ref["correction_deg"] - DEG) < 0.5


def test_coherent_motion_flags_one_rigid_motion_of_many_objects() -> None:
    cfg = ChangeConfig()
    rng = np.random.default_rng(0)
    old = rng.uniform([-2, -2, 0], [2, 2, 1.5], size=(6, 3))
    t = _yaw_about(np.eye(4), 2.0, np.array([0.0, -2.5, 1.0]))
    new = old @ t[:3, :3].T + t[:3, 3]
    moves = [(f"o{k}", a, b) for k, (a, b) in enumerate(zip(old, new, strict=True))]
    got = coherent_motion(moves, cfg)
    assert got is not None and len(got["objects"]) == 6
    assert abs(got["rotation_deg"] - 2.0) < 0.05 and got["max_residual_m"] < 1e-6
    # independent moves of 5-20 cm in random directions are no rigid motion
    shifts = rng.normal(size=(6, 3))
    shifts *= rng.uniform(0.05, 0.2, size=(6, 1)) / np.linalg.norm(shifts, axis=1, keepdims=True)
    assert (
        coherent_motion([(m[0], m[1], m[1] + s) for m, s in zip(moves, shifts, strict=True)], cfg)
        is None
    )
    # fewer objects than pose_check_min_moved: one object and its side effects
    assert coherent_motion(moves[: cfg.pose_check_min_moved - 1], cfg) is None


def test_a_stop_relocalised_at_a_wrong_place_is_posed_from_its_odometry(
    monkeypatch: pytest.MonkeyPatch,
    initial,  # noqa: F811
    clouds: Clouds,
) -> None:
    from dovsg.change.update import UpdateRefused

    objects, graph, frames = initial
    cfg, _, obs = _stop(monkeypatch)
    reloc = WrongPoses(VIEW_POSES, clouds, 90.0)  # the room's mirror image
    with pytest.raises(UpdateRefused):  # without odometry the update is refused
        plan_update(objects, graph, 1, [obs], reloc, cfg, frames)
    # odometry 1 deg and 4 cm off (the bench's: 0.8-3.9 deg, 4.5-13 cm)
    off = _yaw_about(np.eye(4), 1.0, VIEW_POSES[0][:3, 3])
    off[:3, 3] += [0.03, -0.025, 0.0]
    base = off @ VIEW_POSES[0]
    views = [
        replace(v, base_pose_guess=base, camera_to_base=np.linalg.inv(VIEW_POSES[0]) @ p)
        for v, p in zip(obs.views, VIEW_POSES, strict=True)
    ]
    plan = plan_update(objects, graph, 1, [replace(obs, views=views)], reloc, cfg, frames)
    assert plan.report["changes"] == []
    ref = plan.report["relocalisation"]["observations"][0]["pose_refinement"]
    assert ref["from_odometry"] and ref["fitness_after"] >= cfg.change.pose_check_min_fitness
    for v, truth in zip(plan.posed, VIEW_POSES, strict=True):
        assert rotation_angle_deg(v.pose, truth) < 0.5
