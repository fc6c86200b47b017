from __future__ import annotations

import pytest

from dovsg.config import Config
from dovsg.sim.scan import scan_room

pytest.importorskip("pybullet")


@pytest.fixture(scope="session")
def sim_cfg() -> Config:
    return Config()


@pytest.fixture(scope="session")
def kitchen_run(tmp_path_factory, sim_cfg):
    """A small kitchen scan (160x120, 8 frames) shared by the change, trial and show tests."""
    out = tmp_path_factory.mktemp("sim") / "kitchen"
    return scan_room("kitchen", 0, out, sim_cfg, frames=8, width=160, height=120)
