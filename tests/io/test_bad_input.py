"""Every bad-input case gives a DatasetError naming the file and the problem."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dovsg.errors import DatasetError
from dovsg.io import open_dataset

from .makers import write_7scenes, write_native, write_release, write_tum


def _first(reader):
    return reader.frame(0)


@pytest.fixture
def seven(synthetic, tmp_path):
    return write_7scenes(tmp_path / "seven", synthetic[0])


def test_missing_colour_file(seven):
    (seven / "frame-000000.color.png").unlink()
    with pytest.raises(DatasetError, match=r"frame-000000\.color\.jpg: missing colour image"):
        _first(open_dataset(seven))


def test_unreadable_depth_file(seven):
    (seven / "frame-000000.depth.png").write_bytes(b"this is not a png")
    with pytest.raises(DatasetError, match=r"frame-000000\.depth\.png: cannot decode depth"):
        _first(open_dataset(seven))


def test_truncated_colour_image(synthetic, tmp_path):
    root = write_release(tmp_path / "rel", synthetic[0])
    jpg = root / "rgb" / "000000.jpg"
    jpg.write_bytes(jpg.read_bytes()[: jpg.stat().st_size // 2])
    with pytest.raises(DatasetError, match=r"000000\.jpg: cannot decode colour image"):
        _first(open_dataset(root))


def test_colour_depth_size_mismatch(seven, synthetic):
    from PIL import Image

    Image.fromarray(synthetic[0][0].rgb[:40, :50]).save(seven / "frame-000000.color.png")
    with pytest.raises(DatasetError, match=r"color\.png: colour is 50x40 but depth is 64x48"):
        _first(open_dataset(seven))


def test_non_finite_pose(seven):
    pose = np.loadtxt(seven / "frame-000000.pose.txt")
    pose[0, 3] = np.nan
    np.savetxt(seven / "frame-000000.pose.txt", pose)
    with pytest.raises(DatasetError, match=r"pose\.txt: pose holds non-finite values"):
        _first(open_dataset(seven))


def test_non_orthonormal_rotation_rejected(seven):
    pose = np.loadtxt(seven / "frame-000000.pose.txt")
    pose[:3, :3] *= 1.01
    np.savetxt(seven / "frame-000000.pose.txt", pose)
    with pytest.raises(DatasetError, match=r"pose\.txt: pose rotation is not orthonormal"):
        _first(open_dataset(seven))


def test_slightly_off_rotation_is_reorthonormalised(seven):
    pose = np.loadtxt(seven / "frame-000000.pose.txt")
    pose[:3, :3] = pose[:3, :3] @ (np.eye(3) + 2.7e-4 * np.array([[0, 1, 0], [0, 0, 0], [0, 0, 0]]))
    np.savetxt(seven / "frame-000000.pose.txt", pose)
    got = _first(open_dataset(seven)).pose
    r = got[:3, :3]
    assert np.abs(r.T @ r - np.eye(3)).max() < 1e-12
    assert np.abs(got - pose).max() < 1e-3


def test_reflection_rejected(seven):
    pose = np.loadtxt(seven / "frame-000000.pose.txt")
    pose[:3, 0] *= -1
    np.savetxt(seven / "frame-000000.pose.txt", pose)
    with pytest.raises(DatasetError, match="reflection"):
        _first(open_dataset(seven))


def test_empty_folder(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(DatasetError, match=r"empty: empty folder"):
        open_dataset(tmp_path / "empty")


def test_missing_folder(tmp_path):
    with pytest.raises(DatasetError, match="does not exist"):
        open_dataset(tmp_path / "nope")


def test_unknown_layout(tmp_path):
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "notes.txt").write_text("hello")
    with pytest.raises(DatasetError, match=r"x: unknown layout\. Supported layouts: .*7-Scenes"):
        open_dataset(tmp_path / "x")


def test_intrinsics_missing_7scenes(seven):
    (seven / "camera-intrinsics.txt").unlink()
    with pytest.raises(DatasetError, match=r"camera-intrinsics\.txt: intrinsics missing"):
        _first(open_dataset(seven))


def test_intrinsics_missing_tum(synthetic, tmp_path):
    root = write_tum(tmp_path / "plain", synthetic[0], with_intrinsics=False)
    with pytest.raises(DatasetError, match="intrinsics missing"):
        _first(open_dataset(root))


def test_intrinsics_missing_native(synthetic, tmp_path):
    root = write_native(tmp_path / "nat", synthetic[0])
    index = json.loads((root / "scan.json").read_text())
    del index["intrinsics"]
    (root / "scan.json").write_text(json.dumps(index))
    with pytest.raises(DatasetError, match=r"scan\.json: intrinsics missing"):
        _first(open_dataset(root))


def test_malformed_intrinsics_file(seven):
    (seven / "camera-intrinsics.txt").write_text("585 0 320\n0 585\n")
    with pytest.raises(DatasetError, match=r"camera-intrinsics\.txt: .*(parse|9 numbers)"):
        _first(open_dataset(seven))


def test_native_index_corrupt_or_newer(synthetic, tmp_path):
    root = write_native(tmp_path / "nat", synthetic[0])
    index = json.loads((root / "scan.json").read_text())
    (root / "scan.json").write_text(json.dumps({**index, "version": 99}))
    with pytest.raises(DatasetError, match="newer than this dovsg reads"):
        open_dataset(root)
    (root / "scan.json").write_text("{not json")
    with pytest.raises(DatasetError, match=r"scan\.json: invalid JSON"):
        open_dataset(root)


def test_tum_non_finite_quaternion(synthetic, tmp_path):
    root = write_tum(tmp_path / "tum", synthetic[0])
    lines = (root / "groundtruth.txt").read_text().splitlines()
    parts = lines[1].split()
    parts[4:8] = ["nan"] * 4
    lines[1] = " ".join(parts)
    (root / "groundtruth.txt").write_text("\n".join(lines) + "\n")
    with pytest.raises(DatasetError, match=r"groundtruth\.txt: pose at t=.* not finite"):
        open_dataset(root)


def test_quaternion_convention(synthetic, tmp_path):
    """TUM quaternions are qx qy qz qw (scalar last)."""
    frames = synthetic[0]
    root = write_tum(tmp_path / "tum", frames)
    got = open_dataset(root).frame(3).pose
    want = Rotation.from_matrix(frames[3].pose[:3, :3]).as_matrix()
    np.testing.assert_allclose(got[:3, :3], want, atol=1e-6)
