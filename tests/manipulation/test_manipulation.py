from __future__ import annotations

import numpy as np
import pytest

from dovsg.config import ManipulationConfig
from dovsg.manipulation import (
    GraspCandidate,
    GraspError,
    GraspGenerator,
    grasp_cost,
    heuristic_grasps,
    place_pose,
    place_position,
    rank_grasps,
)
from dovsg.manipulation.grasp import rotation_angle


def _box(lo: tuple[float, float, float], hi: tuple[float, float, float], n: int = 12) -> np.ndarray:
    axes = [np.linspace(a, b, n) for a, b in zip(lo, hi, strict=True)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def _is_rotation(m: np.ndarray) -> bool:
    r = m[:3, :3]
    return bool(np.allclose(r.T @ r, np.eye(3), atol=1e-9) and np.isclose(np.linalg.det(r), 1.0))


def test_flat_object_gets_a_top_down_grasp_lowered_by_the_rule() -> None:
    # a 20 x 6 cm box, 9 cm high, long side along x: fingers must close along y
    pts = _box((0.5, -0.03, 0.70), (0.7, 0.03, 0.79))
    cands = heuristic_grasps(pts)
    assert {c.kind for c in cands} == {"top"} and len(cands) == 2
    for c in cands:
        m = c.tcp_to_base
        assert _is_rotation(m)
        assert np.allclose(m[:3, 2], [0, 0, -1])  # approach straight down
        assert abs(m[1, 1]) == pytest.approx(1.0, abs=1e-6)  # fingers along y
        assert m[:3, 3] == pytest.approx([0.6, 0.0, 0.79 - min(0.05, 0.09 / 3)])
        assert c.width_m == pytest.approx(0.06)
    # an 18 cm-high, 20 cm-wide box: H / 3 = 6 cm, lowered by the 5 cm cap
    tall = heuristic_grasps(_box((0.5, -0.1, 0.7), (0.7, 0.1, 0.88)))[0]
    assert tall.kind == "top" and tall.tcp_to_base[2, 3] == pytest.approx(0.88 - 0.05)


def test_tall_object_gets_a_side_grasp_from_the_robot() -> None:
    # a 6 cm bottle, 25 cm tall, ahead-left of the base
    pts = _box((0.47, 0.17, 0.70), (0.53, 0.23, 0.95))
    cands = heuristic_grasps(pts)
    assert {c.kind for c in cands} == {"side"}
    m = cands[0].tcp_to_base
    assert _is_rotation(m)
    approach = m[:3, 2]
    assert approach[2] == pytest.approx(0.0, abs=1e-9)
    expected = np.array([0.5, 0.2, 0.0]) / np.linalg.norm([0.5, 0.2])
    assert approach == pytest.approx(expected)
    assert m[2, 1] == pytest.approx(0.0, abs=1e-9)  # fingers close horizontally
    assert m[:3, 3] == pytest.approx([0.5, 0.2, 0.825])
    # just below the aspect threshold (H = 1.9 W) it is top-down
    edge = heuristic_grasps(_box((0.5, -0.05, 0.0), (0.6, 0.05, 0.19)))
    assert edge[0].kind == "top"


def test_ranking_prefers_the_wrist_turn_it_already_has() -> None:
    cfg = ManipulationConfig()
    cands = heuristic_grasps(_box((0.5, -0.03, 0.70), (0.7, 0.03, 0.76)))
    start = cands[1].tcp_to_base.copy()
    start[:3, 3] += [0.0, 0.0, 0.3]
    ranked = rank_grasps(cands, start, cfg)
    assert ranked[0] is cands[1]
    assert grasp_cost(ranked[0], start, cfg) == pytest.approx(0.3 * 0.3)
    assert grasp_cost(ranked[1], start, cfg) == pytest.approx(0.7 * 1.0 + 0.3 * 0.3)
    # translation is weighed too: same rotation, nearer wins
    near = GraspCandidate(start.copy(), "x", 0.05)
    far_pose = start.copy()
    far_pose[0, 3] += 0.5
    far = GraspCandidate(far_pose, "x", 0.05)
    assert rank_grasps([far, near], start)[0] is near
    with pytest.raises(GraspError):
        rank_grasps([], start)


def test_rotation_angle() -> None:
    a = np.eye(3)
    t = np.deg2rad(40)
    b = np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1]])
    assert rotation_angle(a, b) == pytest.approx(t)


def test_learned_generator_protocol_slot() -> None:
    class Fixed:
        def propose(self, points: np.ndarray, colours: np.ndarray | None) -> list[GraspCandidate]:
            return heuristic_grasps(points)

    gen: GraspGenerator = Fixed()
    cands = gen.propose(_box((0.5, -0.03, 0.7), (0.7, 0.03, 0.76)), None)
    assert rank_grasps(cands, np.eye(4))


def test_bad_points_raise() -> None:
    with pytest.raises(GraspError, match=">= 3"):
        heuristic_grasps(np.zeros((2, 3)))
    with pytest.raises(GraspError, match="finite"):
        heuristic_grasps(np.full((5, 3), np.nan))


def test_place_drop_height_formula() -> None:
    cfg = ManipulationConfig()
    # a bowl ahead: a 12 cm rim on the near side, 2 cm floor, a 30 cm rim far away
    rng = np.random.default_rng(0)
    floor = np.c_[rng.uniform(0.4, 0.6, 200), rng.uniform(-0.1, 0.1, 200), np.full(200, 0.72)]
    near_rim = np.c_[np.full(20, 0.4), rng.uniform(-0.05, 0.05, 20), np.full(20, 0.82)]
    far_wall = np.c_[np.full(20, 0.59), rng.uniform(-0.05, 0.05, 20), np.full(20, 1.0)]
    side = np.c_[rng.uniform(0.4, 0.5, 20), np.full(20, 0.3), np.full(20, 1.2)]  # |y-ym| > 0.1
    pts = np.concatenate([floor, near_rim, far_wall, side])
    p = place_position(pts, cfg)
    xm, ym = np.median(pts[:, 0]), np.median(pts[:, 1])
    assert p[:2] == pytest.approx([xm, ym])
    assert p[2] == pytest.approx(0.1 + 0.82)  # the near rim, not the far wall or the side
    m = place_pose(pts, yaw=np.pi / 2, cfg=cfg)
    assert np.allclose(m[:3, 2], [0, 0, -1]) and np.allclose(m[:3, 1], [0, 1, 0], atol=1e-12)
    assert m[:3, 3] == pytest.approx(p)
    with pytest.raises(GraspError, match="behind"):
        place_position(pts * np.array([-1.0, 1.0, 1.0]))


def test_top_grasp_keeps_the_fingertips_off_the_support() -> None:
    cfg = ManipulationConfig()
    # a 3 cm-high flat case on a table at 0.75 m: H/3 = 1 cm lowering would put the TCP at
    # 0.77 m, the fingertips on the table; the clamp keeps the TCP 4 cm above the bottom
    g = heuristic_grasps(_box((0.5, -0.02, 0.75), (0.6, 0.02, 0.78)), cfg)[0]
    assert g.tcp_to_base[2, 3] == pytest.approx(0.75 + cfg.fingertip_below_tcp_m)


def test_place_on_a_large_table_uses_its_reachable_part() -> None:
    cfg = ManipulationConfig()
    top = _box((0.3, -0.6, 0.75), (1.5, 0.6, 0.75), n=40)  # a 1.2 m table top ahead
    p = place_position(top, cfg)
    assert np.hypot(p[0], p[1]) <= cfg.place_max_radius_m
    assert p[2] == pytest.approx(0.85)
    # a target wholly within reach is unaffected (the paper's median)
    small = _box((0.4, -0.1, 0.7), (0.5, 0.1, 0.8))
    assert place_position(small, cfg)[:2] == pytest.approx(np.median(small[:, :2], axis=0))
