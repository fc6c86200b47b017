from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dovsg.config import Config
from dovsg.fixtures import LABELS, SOLIDS
from dovsg.mapping.mapper import Mapper
from dovsg.perception.base import Detection


def _exact(inst: np.ndarray) -> list[Detection]:
    """Perfect detections (every instance, exact mask), with per-class features."""
    out = []
    for iid in np.unique(inst).tolist():
        mask = inst == iid
        f = np.zeros(8, np.float32)
        f[iid % 8] = 1.0
        ys, xs = np.nonzero(mask)
        box = np.array([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1], np.float32)
        out.append(Detection(mask, box, LABELS[iid], 0.9, f, f))
    return out


def _config() -> Config:
    cfg = Config()
    cfg.scan.depth_max_m = 5.0  # the fixture room is 4 m across
    cfg.voxel.size_m = 0.05  # a 64x48 pixel spans ~3.5 cm at 2 m: 1 cm voxels would be sparse
    return cfg


def test_exact_detections_give_one_object_per_solid(synthetic) -> None:
    frames, masks = synthetic
    mapper = Mapper(_config(), expected_frames=len(frames))
    for frame, inst in zip(frames, masks, strict=True):
        report = mapper.integrate(frame, _exact(inst))
        assert report.skipped["floor-like label"] >= 1  # floor and walls never become objects
    omap, final = mapper.finalize()
    # the cabinet is in view in only 2 of the 6 frames: under the 3-detection minimum
    assert sorted(o.label for o in omap) == ["box", "table"]
    assert len(final.removed) == 1
    for obj in omap:
        solid = next(s for s in SOLIDS if s.name == obj.label)
        lo, hi = obj.bbox()
        tol = 0.05 + 1e-9  # one voxel
        assert np.all(lo >= np.array(solid.lo) - tol) and np.all(hi <= np.array(solid.hi) + tol)
        assert obj.n_detections >= 3
        assert np.isclose(np.linalg.norm(obj.visual_feature), 1.0)
    assert final.objects == len(omap) == 2
    assert not mapper.warnings


def test_bad_input_is_skipped_and_counted(synthetic) -> None:
    frames, masks = synthetic
    frame, inst = frames[0], masks[0]
    mapper = Mapper(_config())
    good = _exact(inst)
    box = next(d for d in good if d.label == "box")
    nan = np.full(8, np.nan, np.float32)
    bad = [
        dataclasses.replace(box, mask=np.zeros_like(box.mask)),
        dataclasses.replace(box, mask=np.ones((3, 3), bool)),
        dataclasses.replace(box, visual_feature=nan),
        dataclasses.replace(box, text_feature=np.array([np.inf, 0], np.float32)),
        dataclasses.replace(box, score=float("nan")),
    ]
    report = mapper.integrate(frame, bad)
    assert report.lifted == 0 and len(mapper.map) == 0
    assert mapper.warnings == {
        "empty mask": 1,
        "mask of the wrong size": 1,
        "non-finite feature": 2,
        "non-finite score": 1,
    }
    mapper.integrate(dataclasses.replace(frame, pose=None), good)
    no_depth = dataclasses.replace(frame, depth=np.zeros_like(frame.depth))
    mapper.integrate(no_depth, good)
    nan_depth = dataclasses.replace(frame, depth=np.full_like(frame.depth, np.nan))
    mapper.integrate(nan_depth, good)
    assert mapper.warnings["frame without pose"] == 1
    assert mapper.warnings["frame without valid depth"] == 2
    assert len(mapper.map) == 0
    omap, final = mapper.finalize()
    assert len(omap) == 0 and final.objects == 0


def test_robot_and_held_pixels_are_not_mapped(synthetic) -> None:
    frames, masks = synthetic
    box = next(s for s in SOLIDS if s.name == "box")
    mapper = Mapper(_config())
    for frame, inst in zip(frames, masks, strict=True):
        hidden = dataclasses.replace(frame, robot_mask=inst == box.instance)
        mapper.integrate(hidden, _exact(inst))
    assert "box" not in {o.label for o in mapper.map}
    assert "table" in {o.label for o in mapper.map}


@pytest.mark.parametrize("update", [False, True])
def test_finalize_detection_minimum(synthetic, update: bool) -> None:
    frames, masks = synthetic
    cfg = _config()
    mapper = Mapper(cfg)
    for frame, inst in list(zip(frames, masks, strict=True))[:2]:
        mapper.integrate(frame, _exact(inst))
    need = cfg.mapping.min_detections_update if update else None
    omap, final = mapper.finalize(min_detections=need)
    if update:
        assert len(omap) >= 1 and all(o.n_detections >= 2 for o in omap)
    else:
        assert len(omap) == 0 and final.removed


def test_periodic_denoising_interval() -> None:
    cfg = _config()
    assert Mapper(cfg).denoise_every == 20
    assert Mapper(cfg, expected_frames=600).denoise_every == 120
    assert Mapper(cfg, expected_frames=50).denoise_every == 20


def test_hash_and_bruteforce_association_build_the_same_map(synthetic) -> None:
    frames, masks = synthetic
    maps = []
    for method in ("hash", "kdtree"):
        cfg = _config()
        cfg.mapping.association = method
        mapper = Mapper(cfg)
        for frame, inst in zip(frames, masks, strict=True):
            mapper.integrate(frame, _exact(inst))
        maps.append(mapper.finalize()[0])
    a, b = maps
    assert a.ids() == b.ids()
    for oid in a.ids():
        assert a[oid].voxels.equals(b[oid].voxels) and a[oid].n_detections == b[oid].n_detections


def test_large_masks_lift_at_the_large_stride() -> None:
    from dovsg.fixtures import synthetic_scan

    frames, masks = synthetic_scan(n_frames=2, width=320, height=240)
    frame, inst = frames[0], masks[0]
    table = next(s for s in SOLIDS if s.name == "table").instance
    dets = [d for d in _exact(inst) if d.label in ("table", "box")]
    assert np.count_nonzero(inst == table) > 0.1 * inst.size  # the table is a large mask
    cfg = Config()
    cfg.scan.depth_max_m = 5.0
    cfg.mapping.lift_pixels_per_voxel = 4.0  # 1 cm voxels at ~2 m: stride 1 for every mask
    lifted = {}
    for ppv_large in (4.0, 0.5):
        cfg.mapping.lift_pixels_per_voxel_large = ppv_large
        out, _ = Mapper(cfg).lift(frame, dets)
        lifted[ppv_large] = {d.label: len(d.voxels) for d in out}
    # the small box is lifted the same way; the table from fewer pixels, so fewer voxels
    assert lifted[0.5]["box"] == lifted[4.0]["box"]
    assert lifted[0.5]["table"] < lifted[4.0]["table"]
