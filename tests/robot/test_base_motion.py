from __future__ import annotations

import numpy as np
import pytest

from dovsg.robot.base_motion import (
    DriftModel,
    DriftParams,
    Motion,
    Waypoint,
    end_pose,
    integrate,
    matrix_to_pose,
    plan_waypoints,
    pose_to_matrix,
    velocity_motion,
)

PARAMS = DriftParams(0.03, 1.5, 0.01)


def drive(start, motions, model):
    pose = start
    for m in motions:
        pose = end_pose(pose, model.executed(m))
    return pose


def test_waypoints_are_reached_exactly_without_drift():
    start = (0.0, 0.0, 0.3)
    wps = [Waypoint(1.0, 0.0), Waypoint(1.0, 2.0, np.pi)]
    motions = plan_waypoints(start, wps)
    assert [m.kind for m in motions] == ["turn", "straight", "turn", "straight", "turn"]
    pose = drive(start, motions, DriftModel(None, 0))
    np.testing.assert_allclose(pose, (1.0, 2.0, np.pi - 2 * np.pi), atol=1e-9)


def test_integration_samples_densely_and_arcs_close():
    samples = integrate((0.0, 0.0, 0.0), Motion("straight", 1.0), 0.02, np.deg2rad(5))
    assert len(samples) == 50
    assert np.max(np.linalg.norm(np.diff(samples[:, :2], axis=0), axis=1)) <= 0.02 + 1e-9
    circle = velocity_motion(0.5, 0.5, 2 * np.pi / 0.5)  # one full turn of radius 1
    np.testing.assert_allclose(end_pose((0.0, 0.0, 0.0), circle)[:2], (0.0, 0.0), atol=1e-9)
    mid = integrate((0.0, 0.0, 0.0), circle, 0.05, 0.1)
    assert np.max(mid[:, 1]) == pytest.approx(2.0, abs=0.01)  # diameter 2 m


def test_pose_matrix_round_trip():
    m = pose_to_matrix(1.0, -2.0, 2.5)
    np.testing.assert_allclose(matrix_to_pose(m), (1.0, -2.0, 2.5))


def test_drift_is_reproducible_from_the_seed():
    motions = plan_waypoints((0, 0, 0), [Waypoint(2.0, 0.0), Waypoint(2.0, 1.0)])
    a = drive((0, 0, 0), motions, DriftModel(PARAMS, 7))
    b = drive((0, 0, 0), motions, DriftModel(PARAMS, 7))
    c = drive((0, 0, 0), motions, DriftModel(PARAMS, 8))
    assert a == b
    assert not np.allclose(a, c)
    assert not np.allclose(a, (2.0, 1.0, np.pi / 2))


def test_drift_magnitude_is_a_few_cm_and_degrees_per_metre():
    errors, headings = [], []
    for seed in range(300):
        x, y, yaw = end_pose((0, 0, 0), DriftModel(PARAMS, seed).executed(Motion("straight", 1.0)))
        errors.append(np.hypot(x - 1.0, y))
        headings.append(np.degrees(abs(yaw)))
    rms = float(np.sqrt(np.mean(np.square(errors))))
    rms_heading = float(np.sqrt(np.mean(np.square(headings))))
    assert 0.015 < rms < 0.06
    assert 0.8 < rms_heading < 2.5


def test_systematic_part_repeats_across_motions():
    # a per-robot calibration error: one robot over-drives (or under-drives) consistently
    model = DriftModel(DriftParams(0.03, 1.5, 0.01, systematic_share=1.0), 3)
    runs = [model.executed(Motion("straight", 1.0)).amount for _ in range(3)]
    assert runs[0] == pytest.approx(runs[1]) == pytest.approx(runs[2])
    assert runs[0] != pytest.approx(1.0)


def test_many_small_commands_drift_like_one_long_one():
    def rms(step_m: float) -> float:
        errors = []
        for seed in range(300):
            model = DriftModel(DriftParams(0.03, 1.5, 0.01, systematic_share=0.0), seed)
            pose = (0.0, 0.0, 0.0)
            for _ in range(round(1.0 / step_m)):
                pose = end_pose(pose, model.executed(Motion("straight", step_m)))
            errors.append(np.hypot(pose[0] - 1.0, pose[1]))
        return float(np.sqrt(np.mean(np.square(errors))))

    one, many = rms(1.0), rms(0.05)
    assert 0.02 < one < 0.045
    assert many == pytest.approx(one, rel=0.3)
