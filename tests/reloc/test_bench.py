"""The benchmark's scoring: overlap, the map-consistent reference, the summary."""

from __future__ import annotations

from dovsg.config import RelocConfig
from dovsg.slam.reloc import KeyframeDatabase
from dovsg.slam.reloc.bench import _target_cloud, map_reference_pose, summarise

from .conftest import pose_error, query_poses, rendered


def test_reference_pulls_a_drifted_ground_truth_back_onto_the_map(
    synthetic_db: KeyframeDatabase, reloc_cfg: RelocConfig
) -> None:
    truth = query_poses(1)[0]
    drifted = truth.copy()
    drifted[:3, 3] += [0.02, -0.015, 0.01]  # a tracking error of 2.7 cm
    frame = rendered(truth).with_pose(drifted)
    reference = map_reference_pose(frame, _target_cloud(synthetic_db), reloc_cfg)
    trans, rot = pose_error(reference, truth)
    assert trans < 0.005 and rot < 0.5, (trans, rot)


def _row(ok: bool, trans: float, drift: float, overlap: float = 1.0) -> dict:
    row = {"ok": ok, "overlap": overlap, "gt_drift_m": drift, "success": ok and trans < 0.05}
    if ok:
        row.update(trans_m=trans, rot_deg=1.0, ref_trans_m=abs(trans - drift), ref_rot_deg=1.0)
    else:
        row["failure"] = "too_few_matches"
    row["success_ref"] = ok and abs(trans - drift) < 0.05
    return row


def test_summary_separates_method_errors_from_ground_truth_drift() -> None:
    rows = [
        _row(True, 0.01, 0.005),
        _row(True, 0.02, 0.01),
        _row(True, 0.08, 0.07),  # right on the map, wrong by a drifted GT
        _row(False, 0.0, 0.06, overlap=0.2),
    ]
    s = summarise(rows, [0.5, 0.7, 0.9, 0.3], 1.0, 4, 1000)
    assert s["success_rate"] == 0.5
    assert s["success_rate_vs_reference"] == 0.75
    assert s["queries_overlapping"] == 3 and s["success_rate_overlapping"] == 2 / 3
    assert s["success_rate_overlapping_vs_reference"] == 1.0
    assert s["queries_gt_consistent"] == 2 and s["success_rate_gt_consistent"] == 1.0
    assert s["wrong_returned"] == 1 and s["refused"] == {"too_few_matches": 1}
    assert s["gt_drift_over_5cm"] == 0.5
    assert s["median_trans_m"] == 0.05  # failures count as infinite errors
    assert s["seconds_per_query_median"] == 0.6
