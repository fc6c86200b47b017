"""The robot description the simulator's trials use (formats.md: robot description).

A provisional one ships in the package (``provisional_robot.json``); the robot issue replaces
it. Nothing robot-specific lives in code: base size, camera and observation poses come from
the file.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from dovsg.sim.spec import SimError
from dovsg.types import Intrinsics


@dataclass(frozen=True)
class RobotDescription:
    name: str
    base_radius_m: float
    camera: Intrinsics
    observation_poses: dict[str, NDArray[np.float64]]  # name -> camera_to_base
    gripper_width_m: float
    reach_m: float
    standoff_m: float

    def cameras_at(
        self, base_to_world: NDArray[np.float64]
    ) -> list[tuple[str, NDArray[np.float64]]]:
        """(observation pose name, camera_to_world) of every observation pose at a base pose."""
        return [(n, base_to_world @ m) for n, m in self.observation_poses.items()]


def load_robot(path: str | Path | None = None) -> RobotDescription:
    """Read a robot description (default: the provisional one shipped with dovsg.sim)."""
    if path is None:
        text = resources.files("dovsg.sim").joinpath("provisional_robot.json").read_text("utf-8")
        where = "dovsg/sim/provisional_robot.json"
    else:
        where = str(path)
        try:
            text = Path(path).read_text(encoding="utf-8")
        except OSError as exc:
            raise SimError(f"{path}: cannot read robot description ({exc})") from None
    try:
        d = json.loads(text)
        poses = {
            o["name"]: np.asarray(o["camera_to_base"], dtype=np.float64)
            for o in d["observation_poses"]
        }
        if not poses or any(m.shape != (4, 4) for m in poses.values()):
            raise ValueError("observation poses must be 4x4 matrices")
        return RobotDescription(
            d["name"],
            float(d["base_radius_m"]),
            Intrinsics.from_dict(d["camera"]),
            poses,
            float(d["gripper_width_m"]),
            float(d["reach_m"]),
            float(d["standoff_m"]),
        )
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise SimError(f"{where}: invalid robot description ({exc})") from None
