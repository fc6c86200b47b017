"""The fingers' swept slab: widths across the fingers, re-centring, refusals."""

from __future__ import annotations

import numpy as np
import pytest

from dovsg.config import ManipulationConfig
from dovsg.manipulation import GraspError, feasible_grasps, fit_fingers, heuristic_grasps

OPENING = 0.083


def _box(lo: tuple[float, float, float], hi: tuple[float, float, float], n: int = 14) -> np.ndarray:
    axes = [np.linspace(a, b, n) for a, b in zip(lo, hi, strict=True)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def test_a_narrow_box_fits_and_the_width_is_the_extent_across_the_fingers() -> None:
    pts = _box((0.5, -0.03, 0.70), (0.7, 0.03, 0.79))  # 6 cm across y, 20 cm along x
    cands = [c for c in feasible_grasps(pts, OPENING) if c.tier == 0]  # the rule's two
    assert len(cands) == 2
    for c in cands:
        assert c.width_m == pytest.approx(0.06, abs=1e-9)
        assert c.tcp_to_base[:3, 3][:2] == pytest.approx([0.6, 0.0], abs=1e-9)


def test_the_grasp_is_recentred_on_the_points_the_fingers_pass() -> None:
    # a cup (6 cm) with a handle sticking out 3 cm along +y at one end of x: the PCA centre
    # lies between cup and handle, the fingers' slab at the cup centre holds only the cup
    cup = _box((0.57, -0.03, 0.70), (0.63, 0.03, 0.80))
    handle = _box((0.595, 0.03, 0.74), (0.605, 0.06, 0.77), 6)
    pts = np.concatenate([cup, handle])
    cfg = ManipulationConfig()
    cand = heuristic_grasps(pts, cfg)[0]
    fitted, why = fit_fingers(pts, cand, OPENING, cfg)
    assert fitted is not None, why
    y_axis = fitted.tcp_to_base[:3, 1]
    q = (pts - fitted.tcp_to_base[:3, 3]) @ y_axis
    slab = np.abs((pts - fitted.tcp_to_base[:3, 3]) @ fitted.tcp_to_base[:3, 0]) <= 0.018
    # centred: the passed points span symmetric about the TCP along the finger travel
    assert q[slab].min() == pytest.approx(-q[slab].max(), abs=1e-9)
    assert fitted.width_m == pytest.approx(q[slab].max() - q[slab].min())


def test_too_wide_across_the_fingers_is_refused_with_the_measured_width() -> None:
    pts = _box((0.5, -0.05, 0.70), (0.62, 0.05, 0.75))  # 12 x 10 cm: both sides too wide
    with pytest.raises(GraspError, match=r"0\.100 m wider than the gripper"):
        feasible_grasps(pts, OPENING)
    # 7.8 cm fits the 8.3 cm opening, but not with 6 mm clearance for each finger
    tight = _box((0.5, -0.039, 0.70), (0.7, 0.039, 0.75))
    with pytest.raises(GraspError, match="clearance"):
        feasible_grasps(tight, OPENING)
    assert feasible_grasps(tight, OPENING, ManipulationConfig(finger_clearance_m=0.001))


def test_nothing_in_the_fingers_slab_is_refused() -> None:
    # two posts 20 cm apart along x: the top grasp at the centre closes on air
    pts = np.concatenate(
        [_box((0.5, -0.01, 0.7), (0.52, 0.01, 0.73)), _box((0.7, -0.01, 0.7), (0.72, 0.01, 0.73))]
    )
    cand = heuristic_grasps(pts)[0]
    fitted, why = fit_fingers(pts, cand, OPENING, ManipulationConfig())
    assert fitted is None and "nothing between the fingers" in why


def test_the_palm_backs_the_grasp_off_the_object() -> None:
    cfg = ManipulationConfig()
    # a 10 cm tall cup: the rule lowers the TCP by H/3 = 3.3 cm, into the palm's way
    cup = _box((0.57, -0.03, 0.70), (0.63, 0.03, 0.80))
    top = feasible_grasps(cup, OPENING, cfg)[0]
    assert top.kind == "top"
    assert top.tcp_to_base[2, 3] == pytest.approx(0.80 + cfg.palm_gap_m, abs=1e-9)
    # a bottle from the side: the TCP stops at its near surface, not at its axis
    bottle = _box((0.57, -0.03, 0.70), (0.63, 0.03, 0.95))
    side = feasible_grasps(bottle, OPENING, cfg)[0]
    assert side.kind == "side"
    approach = side.tcp_to_base[:3, 2]
    assert approach[0] == pytest.approx(1.0, abs=1e-6)  # from the robot at the origin, along x
    assert side.tcp_to_base[0, 3] == pytest.approx(0.57 + cfg.palm_gap_m, abs=1e-9)
    assert side.width_m == pytest.approx(0.06, abs=1e-9)
