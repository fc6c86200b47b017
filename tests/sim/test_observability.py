"""What counts as an observable change (views per stop) and when a cached trial is redrawn."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from dovsg.config import Config
from dovsg.sim.change_context import visible_from_stops
from dovsg.sim.trial_cache import DRAW_VERSION, current_trial


def _ctx(pixels_per_stop: dict[int, list[int]], min_views: int | None = None) -> Any:
    """A context whose stop k's views show the object with the given pixel counts."""

    def cameras_at(base: np.ndarray) -> list[tuple[str, np.ndarray]]:
        k = int(base[0, 3])
        return [(f"v{i}", np.array([k, i])) for i in range(len(pixels_per_stop[k]))]

    def pixels(cam: np.ndarray, inst: object) -> int:
        return pixels_per_stop[int(cam[0])][int(cam[1])]

    return SimpleNamespace(
        cfg=Config(),
        robot=SimpleNamespace(cameras_at=cameras_at),
        pixels=pixels,
        min_views=min_views,
    )


def _stop(k: int) -> np.ndarray:
    m = np.eye(4)
    m[0, 3] = k
    return m


def test_a_change_one_view_shows_is_not_observable_by_default() -> None:
    ctx = _ctx({0: [500, 0, 0], 1: [30, 20, 0]})
    assert Config().sim.visible_min_views == 2
    n, stop = visible_from_stops(ctx, None, [_stop(0), _stop(1)])
    assert n == 20 and stop is not None and stop[0, 3] == 1  # the stop two views show it from
    n, stop = visible_from_stops(ctx, None, [_stop(0), _stop(1)], views=1)
    assert n == 500 and stop is not None and stop[0, 3] == 0
    n, stop = visible_from_stops(_ctx({0: [500, 0, 0]}), None, [_stop(0)])
    assert n == 0 and stop is None
    assert visible_from_stops(_ctx({0: [9]}), None, [_stop(0)], views=3) == (0, None)
    # the long-term trials and the demo set one view on their context
    n, stop = visible_from_stops(_ctx({0: [500, 0, 0]}, min_views=1), None, [_stop(0)])
    assert n == 500 and stop is not None


def test_trials_drawn_by_older_checks_are_deleted_to_be_drawn_again(tmp_path: Path) -> None:
    missing = tmp_path / "minor-0"
    missing.mkdir()
    (missing / "failed-draws.json").write_text("{}")
    assert not current_trial(missing) and (missing / "failed-draws.json").is_file()

    fresh, stale, broken = tmp_path / "minor-1", tmp_path / "minor-2", tmp_path / "minor-3"
    for folder, text in (
        (fresh, json.dumps({"draw_version": DRAW_VERSION})),
        (stale, json.dumps({"draw_version": DRAW_VERSION - 1})),
        (broken, "{not json"),
    ):
        (folder / "change" / "obs" / "stop-1").mkdir(parents=True)
        (folder / "trial.json").write_text(text)
    assert current_trial(fresh) and (fresh / "change" / "obs" / "stop-1").is_dir()
    assert not current_trial(stale) and not stale.exists()
    assert not current_trial(broken) and not broken.exists()
