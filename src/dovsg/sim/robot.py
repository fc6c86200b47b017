"""The robot description the simulator's trials use (formats.md: robot description).

Delegates to :mod:`dovsg.robot.description` (the robot issue's loader and its shipped
``sim_xarm6.yaml``); this module keeps the small view the scene-change and trial code needs
(footprint, camera, observation poses as ``camera_to_base``, gripper, reach, standoff). Files in
the older provisional layout (``provisional_robot.json``: no ``arm`` section) are still read.
Nothing robot-specific lives in code: base size, camera and observation poses come from the
file.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from dovsg.robot.description import RobotDescriptionError, load_description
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
    """Read a robot description (default: the shipped simulated xArm6 of dovsg.robot)."""
    if path is not None and _is_provisional(Path(path)):
        return _load_provisional(Path(path))
    try:
        d = load_description(path)
    except RobotDescriptionError as exc:
        raise SimError(str(exc)) from None
    poses = d.camera_to_base_poses()
    if not poses:
        raise SimError(f"{d.source}: no observation pose states its camera_to_base")
    return RobotDescription(
        d.name, d.base_radius_m, d.camera, poses, d.gripper_width_m, d.reach_m, d.standoff_m
    )


def _is_provisional(path: Path) -> bool:
    if path.suffix.lower() != ".json":
        return False
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return False  # the main loader reports the problem
    return isinstance(data, dict) and "arm" not in data


def _load_provisional(path: Path) -> RobotDescription:
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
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
    except (KeyError, TypeError, ValueError) as exc:
        raise SimError(f"{path}: invalid robot description ({exc})") from None
