from __future__ import annotations

import numpy as np
import pytest

from dovsg.io import FrameSelection, detect_format, open_dataset

from .makers import DEPTH_TOL, LOSSY_COLOUR, WRITERS


@pytest.mark.parametrize("fmt", sorted(WRITERS))
def test_reader_round_trip(fmt, synthetic, tmp_path):
    frames, _ = synthetic
    root = WRITERS[fmt](tmp_path / fmt, frames)
    reader = open_dataset(root)
    assert reader.format_name == fmt
    assert detect_format(root) is type(reader)
    assert len(reader) == len(frames)
    assert reader.has_poses
    intr = reader.intrinsics
    assert (intr.width, intr.height) == (64, 48)
    assert intr.fx == pytest.approx(frames[0].intrinsics.fx)
    for got, want in zip(reader.frames(), frames, strict=True):
        assert got.rgb.dtype == np.uint8 and got.rgb.shape == (48, 64, 3)
        assert got.depth.dtype == np.float32 and got.depth.shape == (48, 64)
        np.testing.assert_allclose(got.depth, want.depth, atol=DEPTH_TOL[fmt])
        np.testing.assert_allclose(got.pose, want.pose, atol=1e-6)
        colour_err = np.abs(got.rgb.astype(int) - want.rgb.astype(int)).mean()
        assert colour_err < (12 if fmt in LOSSY_COLOUR else 1e-9)


@pytest.mark.parametrize("fmt", sorted(WRITERS))
def test_frame_ranges_and_strides(fmt, synthetic, tmp_path):
    frames, _ = synthetic
    reader = open_dataset(WRITERS[fmt](tmp_path / fmt, frames))
    picked = [f.index for f in reader.frames("1:6:2")]
    assert picked == [1, 3, 5]
    assert [f.index for f in reader.frames(FrameSelection(stop=2))] == [0, 1]
    with pytest.raises(IndexError):
        reader.frame(len(frames))


def test_frame_selection_parse():
    assert FrameSelection.parse("0:600:2").indices(1000) == range(0, 600, 2)
    assert FrameSelection.parse("::3").indices(7) == range(0, 7, 3)
    assert FrameSelection.parse("5").indices(10) == range(5, 6)
    assert FrameSelection.parse(None).indices(3) == range(3)
    for bad in ("a:b", "0:10:0", "1:2:3:4"):
        with pytest.raises(ValueError):
            FrameSelection.parse(bad)


def test_tum_associates_nearest_timestamps(synthetic, tmp_path):
    frames, _ = synthetic
    root = WRITERS["tum"](tmp_path / "tum", frames)
    reader = open_dataset(root)
    assert reader.frame(2).timestamp == pytest.approx(1305031102.0 + 2 / 30.0)


def test_tum_uses_freiburg_calibration_from_folder_name(synthetic, tmp_path):
    frames, _ = synthetic
    root = WRITERS["tum"](tmp_path / "rgbd_dataset_freiburg1_xyz", frames, with_intrinsics=False)
    intr = open_dataset(root).intrinsics
    assert (intr.fx, intr.fy, intr.cx, intr.cy) == (517.3, 516.5, 318.6, 255.3)


def test_scannet_colour_resized_to_depth(synthetic, tmp_path):
    frames, _ = synthetic
    reader = open_dataset(WRITERS["scannet"](tmp_path / "sn", frames))
    assert reader.frame(0).rgb.shape == (48, 64, 3)


def test_scannet_lost_tracking_pose_is_unknown(synthetic, tmp_path):
    frames, _ = synthetic
    root = WRITERS["scannet"](tmp_path / "sn", frames)
    np.savetxt(root / "pose" / "1.txt", np.full((4, 4), -np.inf))
    reader = open_dataset(root)
    assert reader.frame(1).pose is None
    assert not reader.has_poses or reader.frame(0).pose is not None


def test_native_extras_round_trip(synthetic, tmp_path):
    from dataclasses import replace

    from dovsg.io import NativeScanReader, NativeScanWriter

    frames, masks = synthetic
    robot = np.zeros((48, 64), bool)
    robot[40:, :] = True
    c2b = np.eye(4)
    c2b[:3, 3] = [0.1, 0.0, 1.0]
    obs = [
        replace(f, observation_id="stop-0", camera_to_base=c2b, robot_mask=robot) for f in frames
    ]
    with NativeScanWriter(tmp_path / "obs") as w:
        for f, m in zip(obs, masks, strict=True):
            w.add(f, gt_mask=m)
        w.set_gt_instances({3: {"id": "body:3", "label": "table"}})
    reader = open_dataset(tmp_path / "obs")
    assert isinstance(reader, NativeScanReader)
    f = reader.frame(0)
    assert f.observation_id == "stop-0"
    np.testing.assert_allclose(f.camera_to_base, c2b)
    np.testing.assert_array_equal(f.robot_mask, robot)
    assert f.held_mask is None and f.base_pose_guess is None
    assert reader.has_ground_truth
    assert reader.gt_instances[3]["label"] == "table"
    np.testing.assert_array_equal(reader.gt_instance_mask(0), masks[0])


def test_native_writer_without_index_is_not_a_scan(synthetic, tmp_path):
    """Images are written as frames arrive, the index only on close: a crash leaves no scan."""
    from dovsg.errors import DatasetError
    from dovsg.io import NativeScanWriter

    frames, _ = synthetic
    w = NativeScanWriter(tmp_path / "partial")
    w.add(frames[0])
    with pytest.raises(DatasetError, match="unknown layout"):
        open_dataset(tmp_path / "partial")
