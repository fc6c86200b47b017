"""The executable draw's helpers: the failed-draw cache and the box-in-image pre-filter."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dovsg.sim import trial_cache, trial_feasibility
from dovsg.types import Intrinsics


def test_failed_draws_round_trip_and_expire_with_the_key(tmp_path: Path) -> None:
    out = tmp_path / "minor-0"
    assert trial_cache.failed_draws(out, "v2:3:10") == {}  # nothing cached yet
    failed = {"7": {"no start reaches all four targets": 3, "change not visible": 1}}
    trial_cache.save_failed_draws(out, "v2:3:10", failed)
    assert trial_cache.failed_draws(out, "v2:3:10") == failed
    # another map (or another version of the checks): the cache says nothing
    assert trial_cache.failed_draws(out, "v2:3:11") == {}
    (out / trial_cache.FAILED_DRAWS).write_text("{not json", encoding="utf-8")
    assert trial_cache.failed_draws(out, "v2:3:10") == {}


def test_draw_key_names_the_checks_and_the_map() -> None:
    a = trial_cache.draw_key([np.zeros(3), np.zeros(5)])
    assert a == f"v{trial_cache.DRAW_VERSION}:2:8"
    assert trial_cache.draw_key(None) == f"v{trial_cache.DRAW_VERSION}"


def test_in_image_keeps_boxes_in_view_and_drops_those_behind_or_aside() -> None:
    intr = Intrinsics(100.0, 100.0, 80.0, 60.0, 160, 120)
    cam = np.eye(4)  # OpenCV axes: z forward
    box = (np.array([-0.05, -0.05, 1.95]), np.array([0.05, 0.05, 2.05]))
    assert trial_feasibility.in_image(cam, intr, *box)
    behind = (box[0] - [0, 0, 4.0], box[1] - [0, 0, 4.0])
    assert not trial_feasibility.in_image(cam, intr, *behind)
    aside = (box[0] + [3.0, 0, 0], box[1] + [3.0, 0, 0])  # 3 m to the side at 2 m depth
    assert not trial_feasibility.in_image(cam, intr, *aside)
