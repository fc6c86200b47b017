from __future__ import annotations

import numpy as np
import pytest

from dovsg.config import RelocConfig
from dovsg.fixtures import default_intrinsics, orbit_poses, render
from dovsg.slam.reloc import FeatureRelocaliser, KeyframeDatabase
from dovsg.types import Pose, RGBDFrame

WIDTH, HEIGHT = 240, 180
N_KEYFRAMES = 12


def rendered(pose: Pose, name: str = "view", index: int = 0) -> RGBDFrame:
    """A synthetic view with its exact pose (tests strip it before relocalising)."""
    intr = default_intrinsics(WIDTH, HEIGHT)
    rgb, depth, _ = render(pose, intr)
    return RGBDFrame(rgb, depth, intr, pose, frame_id=name, index=index)


def query_poses(n: int = 3) -> list[Pose]:
    """Poses halfway (15 degrees) between neighbouring keyframes of the orbit."""
    between = orbit_poses(2 * N_KEYFRAMES)
    return [between[2 * k + 1] for k in range(0, 2 * n, 2)]


@pytest.fixture(scope="session")
def reloc_cfg() -> RelocConfig:
    # the small synthetic images hold ~150 keypoints with depth: fewer inliers than 640x480
    return RelocConfig(min_pnp_inliers=15)


@pytest.fixture(scope="session")
def synthetic_db(reloc_cfg: RelocConfig) -> KeyframeDatabase:
    frames = [rendered(p, f"kf{k:02d}", k) for k, p in enumerate(orbit_poses(N_KEYFRAMES))]
    return KeyframeDatabase.build(frames, reloc_cfg)


@pytest.fixture(scope="session")
def relocaliser(synthetic_db: KeyframeDatabase, reloc_cfg: RelocConfig) -> FeatureRelocaliser:
    return FeatureRelocaliser(synthetic_db, reloc_cfg)


def memory_digest(db: KeyframeDatabase) -> dict[str, bytes]:
    arrays, meta = db.to_arrays()
    out = {k: v.tobytes() for k, v in arrays.items()}
    out["__meta__"] = repr(meta).encode()
    return out


def pose_error(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    from dovsg.geometry.transforms import rotation_angle_deg

    return float(np.linalg.norm(a[:3, 3] - b[:3, 3])), rotation_angle_deg(a, b)
