"""Pure parts of the pose estimation: keyframe policy, loop candidates, pose graph, ATE."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dovsg.config import OdometryConfig
from dovsg.geometry.transforms import invert, make_pose
from dovsg.slam.evaluate import absolute_trajectory_error
from dovsg.slam.keyframes import KeyframePolicy
from dovsg.slam.loop_closure import proximity_candidates, view_angles_deg
from dovsg.slam.pose_graph import Edge, PoseGraph


def circle(n: int, radius: float = 1.0) -> np.ndarray:
    """Cameras on a circle looking outwards (a loop that returns to its start)."""
    out = []
    for k in range(n):
        a = 2 * np.pi * k / n
        r = Rotation.from_euler("y", -a).as_matrix()
        out.append(make_pose(r, [radius * np.cos(a), 0.0, radius * np.sin(a)]))
    return np.array(out)


def test_keyframe_policy():
    p = KeyframePolicy(0.1, 10.0, 0.5)
    assert not p.is_new_keyframe(make_pose(np.eye(3), [0.05, 0, 0]), 0.9)
    assert p.is_new_keyframe(make_pose(np.eye(3), [0.0, 0.11, 0]), 0.9)
    turn = make_pose(Rotation.from_euler("x", 12, degrees=True).as_matrix(), np.zeros(3))
    assert p.is_new_keyframe(turn, 0.9)
    assert p.is_new_keyframe(np.eye(4), 0.4)


def test_proximity_candidates_skip_recent_and_far():
    poses = circle(20, radius=1.0)  # neighbours ~0.31 m and 18 deg apart
    cfg = OdometryConfig(loop_max_distance_m=0.7, loop_max_angle_deg=45, loop_min_separation=5)
    cand = proximity_candidates(poses, 19, cfg)
    # keyframes 0, 1 (0.31 m, 0.62 m away) close the loop; 14..18 are too recent
    assert cand == [0, 1]
    assert proximity_candidates(poses, 3, cfg) == []
    np.testing.assert_allclose(view_angles_deg(poses[:2], poses[1]), [18.0, 0.0], atol=1e-6)


def test_pose_graph_loop_closure_removes_drift():
    gt = circle(24)
    graph = PoseGraph()
    est = [gt[0]]
    info = np.eye(6) * 1000
    for k in range(1, len(gt)):
        rel = invert(gt[k - 1]) @ gt[k]
        drift = make_pose(Rotation.from_euler("z", 0.3, degrees=True).as_matrix(), [0.003, 0, 0])
        noisy = rel @ drift  # a biased odometry: the trajectory does not close
        est.append(est[-1] @ noisy)
    for p in est:
        graph.add_node(p)
    for k in range(1, len(gt)):
        graph.add_edge(Edge(k, k - 1, invert(est[k - 1]) @ est[k], info, loop=False))
    before = absolute_trajectory_error(np.array(est), gt).ate_rmse_m
    # exact loop edges from the last keyframes to the first ones
    for a, b in [(23, 0), (22, 0), (23, 1)]:
        graph.add_edge(Edge(a, b, invert(gt[b]) @ gt[a], info * 10, loop=True))
    after = absolute_trajectory_error(graph.optimise(OdometryConfig()), gt).ate_rmse_m
    assert graph.loop_edges == 3
    assert after < 0.5 * before
    with pytest.raises(ValueError, match="outside"):
        graph.add_edge(Edge(0, 99, np.eye(4), info, loop=True))


def test_ate_is_invariant_to_a_rigid_motion_but_not_to_scale():
    gt = circle(12)
    moved = np.array(
        [
            make_pose(Rotation.from_euler("xyz", [10, 20, 30], degrees=True).as_matrix(), [1, 2, 3])
            @ p
            for p in gt
        ]
    )
    assert absolute_trajectory_error(moved, gt).ate_rmse_m < 1e-9
    scaled = gt.copy()
    scaled[:, :3, 3] *= 1.1
    assert absolute_trajectory_error(scaled, gt).ate_rmse_m > 0.05
    with pytest.raises(ValueError):
        absolute_trajectory_error(gt[:2], gt[:2])
