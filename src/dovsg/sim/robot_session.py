"""The simulator side of a task run: the world of a run folder, a mapped memory of it, and a
SimRobot at a free start.

* :func:`open_run_world`: the newest world state of ``dovsg sim scan RUN`` (after any
  ``dovsg sim change``), settled as it was saved.
* :func:`ensure_memory`: the memory store of the run's scan, mapped with
  :func:`dovsg.change.bootstrap.init_memory` when it does not exist yet (oracle perception by
  default: the scan carries ground-truth masks).
* :func:`place_robot`: a SimRobot at ``start`` or at a seeded random cell of the *memory's*
  occupancy grid well away from anything, and the robot's height profile for navigation.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dovsg.config import Config
from dovsg.navigation.grid import BandRadius
from dovsg.robot.memory_link import Memory
from dovsg.robot.protocol import RobotError
from dovsg.sim.sim_robot import SimRobot
from dovsg.sim.world import SimWorld

START_CLEARANCE_M = 0.5  # ours: random starts this far from anything, so the arm fits too


def open_run_world(run: str | Path) -> SimWorld:
    from dovsg.sim.changes import latest_world
    from dovsg.sim.scan import load_world, read_manifest
    from dovsg.sim.world import build_world

    read_manifest(run)  # a clear error when RUN is not a simulator run
    path, _ = latest_world(Path(run))
    return build_world(load_world(path))


def ensure_memory(
    run: str | Path, memory: str | Path, cfg: Config, perception: str = "oracle"
) -> dict[str, Any] | None:
    """Map the run's scan into ``memory`` unless it already holds a version; returns the
    mapping summary when it mapped, else None."""
    from dovsg.change.bootstrap import init_memory
    from dovsg.io import open_dataset
    from dovsg.memory import MemoryStore

    if Path(memory).exists() and MemoryStore(memory).latest() is not None:
        return None
    _, summary = init_memory(open_dataset(run), memory, cfg, perception)
    return summary


def place_robot(
    world: SimWorld,
    memory: Memory,
    cfg: Config,
    *,
    start: tuple[float, float, float] | None = None,
    seed: int = 0,
    tries: int = 20,
) -> tuple[SimRobot, list[BandRadius]]:
    """A SimRobot at ``start`` (or a seeded free cell of the memory's grid) and its profile."""
    from dovsg.navigation import build_grid
    from dovsg.navigation.bench import height_profile

    if start is not None:
        robot = SimRobot(world, cfg=cfg, start=start, seed=seed)
        return robot, height_profile(robot, cfg)
    grid = build_grid([o.voxels for o in memory.objects], cfg.navigation, floor_xy=memory.floor_xy)
    cells = np.argwhere(grid.traversable(START_CLEARANCE_M))
    if not len(cells):
        raise RobotError("the memory's map has no free cell to start from")
    rng = np.random.default_rng(seed)
    last = ""
    for idx in rng.permutation(len(cells))[:tries]:
        x, y = grid.centre_of(cells[int(idx)])
        try:
            robot = SimRobot(
                world,
                cfg=cfg,
                start=(float(x), float(y), float(rng.uniform(-np.pi, np.pi))),
                seed=seed,
            )
        except RobotError as exc:  # the map missed something the robot would stand in
            last = str(exc)
            continue
        return robot, height_profile(robot, cfg)
    raise RobotError(f"no collision-free start in {tries} tries ({last})")


__all__ = ["START_CLEARANCE_M", "ensure_memory", "open_run_world", "place_robot"]
