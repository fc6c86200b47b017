from __future__ import annotations

import json

import numpy as np
import pytest

from dovsg.cli import main
from dovsg.config import Config
from dovsg.errors import DatasetError
from dovsg.fixtures import LABELS
from dovsg.io import NativeScanWriter, open_dataset
from dovsg.mapping.interim import read_object_map, write_object_map
from dovsg.mapping.run import MappingRunError, build_perception

SMALL = [
    "-s",
    "perception.text_encoder=hashing",
    "-s",
    "voxel.size_m=0.05",
    "-s",
    "scan.depth_max_m=5.0",
    "-s",
    "perception.max_mask_fraction=1.0",
]


@pytest.fixture
def gt_scan(synthetic, tmp_path):
    frames, masks = synthetic
    root = tmp_path / "scan"
    with NativeScanWriter(root, meta={"source": "dovsg.sim"}) as w:
        for f, m in zip(frames, masks, strict=True):
            w.add(f, gt_mask=m)
        w.set_gt_instances({k: {"label": v} for k, v in LABELS.items()})
    return root


def test_dovsg_map_writes_a_readable_object_map(gt_scan, tmp_path, capsys) -> None:
    out = tmp_path / "mem"
    rc = main([*SMALL, "map", str(gt_scan), "--out", str(out), "--frames", "0:6:1", "--json"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["frames"] == 6 and summary["perception"] == "oracle"
    assert summary["objects"] >= 1 and not summary["floor_aligned"]
    omap = read_object_map(out)
    assert len(omap) == summary["objects"]
    assert "table" in {o.label for o in omap}
    index = json.loads((out / "objects.json").read_text())
    assert index["voxel_size_m"] == 0.05 and index["meta"]["perception"] == "oracle"


def test_object_map_round_trip(gt_scan, tmp_path) -> None:
    from dovsg.mapping.run import map_frames

    cfg = Config()
    cfg.perception.text_encoder = "hashing"
    cfg.voxel.size_m = 0.05
    cfg.scan.depth_max_m = 5.0
    cfg.perception.max_mask_fraction = 1.0
    reader = open_dataset(gt_scan)
    frames = [reader.frame(i) for i in range(len(reader))]
    _, omap, _, _, _ = map_frames(frames, build_perception("oracle", reader, cfg), cfg)
    write_object_map(tmp_path / "m", omap, {"note": "x"})
    back = read_object_map(tmp_path / "m")
    assert back.ids() == omap.ids() and back.next_index == omap.next_index
    for a in omap:
        b = back[a.id]
        assert b.voxels.equals(a.voxels) and b.label == a.label
        assert np.array_equal(b.visual_feature, a.visual_feature)
        assert b.n_detections == a.n_detections and b.label_votes == a.label_votes
    (tmp_path / "m" / "objects.json").write_text("{not json")
    with pytest.raises(DatasetError, match=r"objects\.json"):
        read_object_map(tmp_path / "m")


def test_perception_choice_errors(synthetic, tmp_path) -> None:
    from dovsg.io import write_scan

    frames, _ = synthetic
    write_scan(tmp_path / "plain", frames[:2])
    reader = open_dataset(tmp_path / "plain")
    with pytest.raises(MappingRunError, match="gt/ sidecar"):
        build_perception("oracle", reader, Config())
    with pytest.raises(MappingRunError, match="unknown perception"):
        build_perception("clip", reader, Config())
    assert main(["map", str(tmp_path / "plain"), "--out", str(tmp_path / "o")]) == 2
