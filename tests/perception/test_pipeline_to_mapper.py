"""Tiny-model detections fed to the object mapper on the synthetic room (skipped without it)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.perception.hf_fixtures import tiny_models  # noqa: F401
from tests.perception.test_hf_backends import tiny_config

mapper_module = pytest.importorskip("dovsg.mapping.mapper")


def test_tiny_pipeline_detections_map_into_objects(tiny_models, synthetic) -> None:  # noqa: F811
    from dovsg.perception.registry import build_pipeline

    frames, _ = synthetic
    cfg = tiny_config(tiny_models, "grounding-dino", "sam2", "clip")
    cfg.perception.min_score = 0.0
    pipe = build_pipeline(cfg)
    mapper = mapper_module.Mapper(cfg, expected_frames=len(frames))
    total = 0
    for frame in frames:
        dets = pipe.frame(frame)
        report = mapper.integrate(frame, dets)
        assert report.detections == len(dets)
        assert report.lifted + sum(report.skipped.values()) == len(dets)
        total += report.lifted
    assert total > 0, "random masks over a 64x48 room still cover >= 10 voxels"
    objects, _ = mapper.finalize(min_detections=1)
    dim = pipe.encoder.dim
    for obj in objects:
        assert len(obj.voxels) >= cfg.mapping.min_voxels
        assert obj.visual_feature is not None and obj.visual_feature.shape == (dim,)
        assert abs(float(np.linalg.norm(obj.visual_feature)) - 1) < 1e-4
