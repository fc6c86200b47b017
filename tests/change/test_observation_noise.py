"""The oracle's noise is independent across robot observations (issue 9)."""

from __future__ import annotations

import dataclasses

import numpy as np

from dovsg.perception.oracle import noise_seed


def test_scan_frames_keep_the_index_seed(synthetic) -> None:
    frames, _ = synthetic
    f = frames[2]
    assert f.observation_id is None
    assert noise_seed(7, f) == [7, f.index]


def test_observations_reusing_view_indices_draw_differently(synthetic) -> None:
    frames, _ = synthetic
    a = dataclasses.replace(frames[0], observation_id="stop-0", index=0)
    b = dataclasses.replace(frames[1], observation_id="stop-0", index=0)
    c = dataclasses.replace(frames[0], observation_id="stop-1", index=0)
    same = dataclasses.replace(frames[0], observation_id="stop-0", index=0)
    assert noise_seed(0, a) == noise_seed(0, same)
    assert noise_seed(0, a) != noise_seed(0, b)
    assert noise_seed(0, a) != noise_seed(0, c)
    draws = {float(np.random.default_rng(noise_seed(0, f)).random()) for f in (a, b, c)}
    assert len(draws) == 3
