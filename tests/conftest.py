from __future__ import annotations

from pathlib import Path

import pytest

from dovsg.fixtures import synthetic_scan

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
REDKITCHEN = SHARED / "data" / "7scenes-redkitchen"


@pytest.fixture(scope="session")
def synthetic():
    """Six small synthetic frames with exact poses, and their instance masks."""
    return synthetic_scan(n_frames=6, width=64, height=48)


@pytest.fixture
def redkitchen() -> Path:
    if not (REDKITCHEN / "camera-intrinsics.txt").is_file():
        pytest.skip(f"real 7-Scenes frames not found at {REDKITCHEN} (kept beside the repo)")
    return REDKITCHEN
