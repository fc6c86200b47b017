"""Where the held object goes down: upright, on the reachable flat part of the top, clear of
edges and of other objects; the alternative grasps when the rule's cannot work."""

from __future__ import annotations

import numpy as np
import pytest

from dovsg.config import ManipulationConfig
from dovsg.manipulation import (
    GraspError,
    feasible_grasps,
    held_from_grasp,
    heuristic_grasps,
    out_of_reach_by,
    place_candidates,
    rank_grasps,
)

OPENING = 0.083


def _box(lo: tuple[float, ...], hi: tuple[float, ...], step: float = 0.01) -> np.ndarray:
    axes = [np.arange(a, b + 1e-9, step) for a, b in zip(lo, hi, strict=True)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def _table(x0: float, x1: float, y0: float, y1: float, top: float = 0.75) -> np.ndarray:
    """A top slab and four legs, as a map's voxels (1 cm)."""
    slab = _box((x0, y0, top - 0.03), (x1, y1, top))
    legs = [
        _box((x, y, 0.0), (x + 0.04, y + 0.04, top - 0.03), 0.02)
        for x in (x0, x1 - 0.04)
        for y in (y0, y1 - 0.04)
    ]
    return np.concatenate([slab, *legs])


def _side_held_can() -> tuple[object, np.ndarray]:
    """A 12 cm can (5 cm across) taken from the side by the rule, and its points."""
    can = _box((0.475, -0.025, 0.40), (0.525, 0.025, 0.52), 0.005)
    cfg = ManipulationConfig()
    grasp = feasible_grasps(can, OPENING, cfg)[0]
    assert grasp.kind == "side"
    return held_from_grasp(can, grasp.tcp_to_base, grasp.kind), can


def test_a_side_grasped_can_goes_down_upright_on_the_table_not_over_its_edge() -> None:
    cfg = ManipulationConfig()
    held, can = _side_held_can()
    table = _table(0.35, 1.15, -0.4, 0.4)
    cands = place_candidates(table, held, cfg)
    first = cands[0]
    assert first.kind == "surface"
    # the can as it will hang at the release: upright (its 12 cm stays vertical), its bottom
    # the release clearance above the top, its footprint on the top with the edge margin
    hang = held.points_tcp @ first.release[:3, :3].T + first.release[:3, 3]
    assert np.ptp(hang[:, 2]) == pytest.approx(np.ptp(can[:, 2]), abs=1e-6)
    assert hang[:, 2].min() == pytest.approx(0.75 + cfg.place_release_clearance_m, abs=1e-6)
    assert hang[:, 0].min() >= 0.35 + cfg.place_edge_margin_m - 0.02
    assert np.abs(hang[:, 1]).max() <= 0.4 - cfg.place_edge_margin_m + 0.02
    # the side grasp approaches the drop point horizontally, as it approached the can
    assert abs(first.release[2, 2]) < 1e-6
    # the pre-place pose is the paper's drop height above the highest point on the way in
    assert first.pre[:3, :3] == pytest.approx(first.release[:3, :3])
    assert first.pre[2, 3] >= 0.75 + cfg.place_height_m - 1e-9
    # within the comfortable reach, and the paper's pose comes last
    assert np.hypot(*first.centre_xy) <= cfg.place_max_radius_m
    assert cands[-1].kind == "formula"


def test_a_deep_counter_gets_its_reachable_part_and_other_objects_are_avoided() -> None:
    cfg = ManipulationConfig()
    held, _ = _side_held_can()
    counter = _table(0.40, 1.60, -1.0, 1.0, top=0.9)  # median at 1.0 m: beyond the reach
    kettle = _box((0.45, -0.15, 0.9), (0.62, 0.15, 1.1))  # on the near part, in the middle
    cands = place_candidates(counter, held, cfg, obstacles=kettle)
    surface = [c for c in cands if c.kind == "surface"]
    assert len(surface) >= 2
    for c in surface:
        hang = held.points_tcp @ c.release[:3, :3].T + c.release[:3, 3]
        # clear of the kettle: no footprint point inside its box
        inside = (hang[:, 0] > 0.45) & (hang[:, 0] < 0.62) & (np.abs(hang[:, 1]) < 0.15)
        assert not inside.any()
        assert c.surface_z == pytest.approx(0.9, abs=1e-6)
    assert np.hypot(*surface[0].centre_xy) <= cfg.place_max_radius_m
    # the candidates are spread out, so a refused one is not retried next door
    gaps = [np.hypot(*(a.centre_xy - b.centre_xy)) for a in surface for b in surface if a is not b]
    assert min(gaps) >= cfg.place_candidate_gap_m - 1e-9


def test_a_top_too_small_or_far_leaves_the_paper_pose_and_the_shortfall_is_reported() -> None:
    cfg = ManipulationConfig()
    held, _ = _side_held_can()
    stool = _table(0.50, 0.56, -0.03, 0.03, top=0.5)  # 6 cm: the can's footprint does not fit
    cands = place_candidates(stool, held, cfg)
    assert [c.kind for c in cands] == ["formula"]
    far = _table(0.9, 1.3, -0.2, 0.2)
    short = out_of_reach_by(place_candidates(far, held, cfg), cfg.place_max_radius_m)
    assert short == pytest.approx(0.9 + 0.06 - cfg.place_max_radius_m, abs=0.05)
    with pytest.raises(GraspError, match="behind the base"):
        place_candidates(far * np.array([-1.0, 1.0, 1.0]), held, cfg)


def test_a_broadside_picture_frame_gets_an_alternative_grasp_after_the_rules() -> None:
    cfg = ManipulationConfig()
    # 16 cm wide across the robot's view, 2 cm thick, 20 cm tall: the rule's side grasp from
    # the robot would close across the 16 cm
    frame = _box((0.59, -0.08, 0.42), (0.61, 0.08, 0.62), 0.005)
    rule = heuristic_grasps(frame, cfg)
    assert {c.kind for c in rule} == {"side"}
    cands = rank_grasps(feasible_grasps(frame, OPENING, cfg), np.eye(4), cfg)
    assert cands and all(c.tier == 1 for c in cands)
    assert all(c.width_m < 0.03 for c in cands)
    # a bottle the rule can take keeps the rule's grasps first
    bottle = _box((0.57, -0.03, 0.70), (0.63, 0.03, 0.95), 0.01)
    ranked = rank_grasps(feasible_grasps(bottle, OPENING, cfg), np.eye(4), cfg)
    tiers = [c.tier for c in ranked]
    assert tiers[0] == 0 and tiers == sorted(tiers)
    assert feasible_grasps(bottle, OPENING, cfg, alternatives=False)[0].tier == 0
