"""The robot description file (formats.md: robot description), YAML or JSON.

Everything robot-specific lives in this file, never in code: the base footprint, the camera
(intrinsics, resolution, where it sits: ``camera_to_gripper`` on a wrist or ``camera_to_base``
on the body), the arm's mount, home and observation configurations, the gripper's opening and
the arm's reach. An optional ``sim`` section names the URDF and its joints and links for the
simulated robot. Shipped descriptions live in ``dovsg/robot/descriptions/``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from dovsg.errors import DovsgError
from dovsg.geometry.transforms import orthonormalize
from dovsg.types import Intrinsics, Pose

SCHEMA = "dovsg.robot"
SCHEMA_VERSION = 1
DEFAULT_DESCRIPTION = "sim_xarm6.yaml"


class RobotDescriptionError(DovsgError):
    """A robot description file that cannot be used; the message names the file."""

    def __init__(self, where: str | Path, problem: str) -> None:
        self.where = str(where)
        self.problem = problem
        super().__init__(f"{where}: {problem}")


@dataclass(frozen=True)
class ObservationPose:
    """One arm configuration the robot captures a view from.

    ``joints`` (radians) is what a driver commands; ``camera_to_base`` is where the camera then
    is (from the arm's kinematics). A description gives at least one of them.
    """

    name: str
    joints: tuple[float, ...] | None
    camera_to_base: Pose | None


@dataclass(frozen=True)
class SimArm:
    """How the simulator builds the arm: the URDF in pybullet_data and its named joints/links."""

    urdf: str
    arm_joints: tuple[str, ...]
    gripper_link: str
    finger_joints: tuple[str, ...]
    finger_links: tuple[str, ...]
    finger_open: float
    finger_closed: float
    base_rgba: tuple[float, float, float, float] = (0.25, 0.25, 0.28, 1.0)


@dataclass(frozen=True)
class RobotDescription:
    name: str
    source: str  # the file it was read from (for messages)
    base_radius_m: float
    base_height_m: float
    camera: Intrinsics
    camera_to_gripper: Pose | None
    camera_to_base: Pose | None
    arm_mount: Pose  # arm base frame in the robot base frame
    tcp_to_gripper: Pose  # grasp centre between the fingers in the gripper (flange) frame
    home_joints: tuple[float, ...]
    observation_poses: tuple[ObservationPose, ...]
    gripper_width_m: float
    reach_m: float
    standoff_m: float
    sim: SimArm | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def dof(self) -> int:
        return len(self.home_joints)

    def observation_pose(self, name: str) -> ObservationPose:
        for o in self.observation_poses:
            if o.name == name:
                return o
        known = ", ".join(o.name for o in self.observation_poses)
        raise RobotDescriptionError(self.source, f"no observation pose {name!r} (known: {known})")

    def camera_to_base_poses(self) -> dict[str, Pose]:
        """Observation pose name -> camera_to_base, for the poses that state it."""
        return {
            o.name: o.camera_to_base for o in self.observation_poses if o.camera_to_base is not None
        }

    def cameras_at(self, base_to_world: Pose) -> list[tuple[str, Pose]]:
        """(observation pose name, camera_to_world) of every stated pose at a base pose."""
        base = np.asarray(base_to_world, dtype=np.float64)
        return [(n, base @ m) for n, m in self.camera_to_base_poses().items()]

    def intrinsics_at(self, width: int | None = None, height: int | None = None) -> Intrinsics:
        """The camera resampled to another resolution (the description's when not given)."""
        w, h = width or self.camera.width, height or self.camera.height
        return (
            self.camera
            if (w, h) == (self.camera.width, self.camera.height)
            else (self.camera.scaled(w, h))
        )


# ---- loading ---------------------------------------------------------------------------------
def load_description(path: str | Path | None = None) -> RobotDescription:
    """Read and validate a robot description (default: the shipped simulated xArm6)."""
    if path is None:
        where = f"dovsg/robot/descriptions/{DEFAULT_DESCRIPTION}"
        text = (
            resources.files("dovsg.robot")
            .joinpath("descriptions", DEFAULT_DESCRIPTION)
            .read_text("utf-8")
        )
        suffix = ".yaml"
    else:
        where = str(path)
        suffix = Path(path).suffix.lower()
        try:
            text = Path(path).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise RobotDescriptionError(where, f"cannot read robot description ({exc})") from None
    try:
        data = json.loads(text) if suffix == ".json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        kind = "JSON" if suffix == ".json" else "YAML"
        raise RobotDescriptionError(where, f"not valid {kind} ({exc})") from None
    return parse_description(data, where)


def shipped_descriptions() -> list[str]:
    """File names of the descriptions shipped with dovsg."""
    folder = resources.files("dovsg.robot").joinpath("descriptions")
    return sorted(p.name for p in folder.iterdir() if p.name.endswith((".yaml", ".yml", ".json")))


class _Reader:
    """Typed field access that names the file and the key in every error."""

    def __init__(self, where: str) -> None:
        self.where = where

    def fail(self, key: str, problem: str) -> RobotDescriptionError:
        return RobotDescriptionError(self.where, f"{key}: {problem}")

    def get(self, d: dict[str, Any], key: str, prefix: str = "") -> Any:
        if key not in d:
            raise RobotDescriptionError(self.where, f"missing key '{prefix}{key}'")
        return d[key]

    def number(
        self, d: dict[str, Any], key: str, prefix: str = "", *, positive: bool = True
    ) -> float:
        value = self.get(d, key, prefix)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(prefix + key, f"must be a number, got {value!r}")
        if not np.isfinite(value) or (positive and value <= 0):
            raise self.fail(prefix + key, f"must be a positive finite number, got {value!r}")
        return float(value)

    def matrix(self, value: Any, key: str) -> Pose:
        try:
            m = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise self.fail(key, "must be a 4x4 matrix of numbers") from None
        if m.shape != (4, 4) or not np.all(np.isfinite(m)):
            raise self.fail(key, f"must be a finite 4x4 matrix, got shape {m.shape}")
        if not np.allclose(m[3], [0, 0, 0, 1], atol=1e-9):
            raise self.fail(key, "last row must be [0, 0, 0, 1]")
        r = m[:3, :3]
        if not np.allclose(r @ r.T, np.eye(3), atol=1e-4) or np.linalg.det(r) < 0:
            raise self.fail(key, "rotation must be orthonormal without reflection (tol 1e-4)")
        m[:3, :3] = orthonormalize(r)  # files round to ~6 digits
        return m

    def vector(self, value: Any, key: str, n: int | None = None) -> tuple[float, ...]:
        if not isinstance(value, list | tuple) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in value
        ):
            raise self.fail(key, f"must be a list of numbers, got {value!r}")
        if n is not None and len(value) != n:
            raise self.fail(key, f"must have {n} values, got {len(value)}")
        if not all(np.isfinite(v) for v in value):
            raise self.fail(key, "values must be finite")
        return tuple(float(v) for v in value)

    def names(self, value: Any, key: str) -> tuple[str, ...]:
        if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
            raise self.fail(key, f"must be a non-empty list of names, got {value!r}")
        return tuple(value)


def parse_description(data: Any, where: str = "robot description") -> RobotDescription:
    """Validate a parsed description mapping; errors name ``where`` and the offending key."""
    r = _Reader(where)
    if not isinstance(data, dict):
        raise RobotDescriptionError(where, "top level must be a mapping")
    if data.get("schema") != SCHEMA:
        raise RobotDescriptionError(where, f"not a robot description (schema must be {SCHEMA!r})")
    version = data.get("version")
    if not isinstance(version, int) or version > SCHEMA_VERSION:
        raise RobotDescriptionError(
            where, f"version {version!r} is newer than this dovsg reads ({SCHEMA_VERSION})"
        )
    cam_raw = r.get(data, "camera")
    if not isinstance(cam_raw, dict):
        raise r.fail("camera", "must be a mapping of fx, fy, cx, cy, width, height")
    try:
        camera = Intrinsics.from_dict(cam_raw)
    except (KeyError, TypeError, ValueError) as exc:
        raise r.fail("camera", f"invalid intrinsics ({exc})") from None
    to_gripper = data.get("camera_to_gripper")
    to_base = data.get("camera_to_base")
    if (to_gripper is None) == (to_base is None):
        raise RobotDescriptionError(
            where, "give exactly one of 'camera_to_gripper' (wrist camera) or 'camera_to_base'"
        )
    camera_to_gripper = None if to_gripper is None else r.matrix(to_gripper, "camera_to_gripper")
    camera_to_base = None if to_base is None else r.matrix(to_base, "camera_to_base")

    arm = r.get(data, "arm")
    if not isinstance(arm, dict):
        raise r.fail("arm", "must be a mapping")
    home = r.vector(r.get(arm, "home_joints", "arm."), "arm.home_joints")
    dof = len(home)
    if dof == 0:
        raise r.fail("arm.home_joints", "must list the arm's joints")
    mount = r.matrix(arm.get("mount", np.eye(4).tolist()), "arm.mount")
    tcp = r.matrix(arm.get("tcp_to_gripper", np.eye(4).tolist()), "arm.tcp_to_gripper")

    poses_raw = r.get(data, "observation_poses")
    if not isinstance(poses_raw, list) or not poses_raw:
        raise r.fail("observation_poses", "must be a non-empty list")
    poses: list[ObservationPose] = []
    for i, o in enumerate(poses_raw):
        key = f"observation_poses[{i}]"
        if not isinstance(o, dict) or not isinstance(o.get("name"), str):
            raise r.fail(key, "must be a mapping with a 'name'")
        joints = None if o.get("joints") is None else r.vector(o["joints"], f"{key}.joints", dof)
        c2b = None if o.get("camera_to_base") is None else r.matrix(o["camera_to_base"], key)
        if joints is None and c2b is None:
            raise r.fail(key, "needs 'joints' or 'camera_to_base'")
        poses.append(ObservationPose(o["name"], joints, c2b))
    names = [o.name for o in poses]
    if len(set(names)) != len(names):
        raise r.fail("observation_poses", f"names must be unique, got {names}")

    sim = None
    if data.get("sim") is not None:
        s = data["sim"]
        if not isinstance(s, dict):
            raise r.fail("sim", "must be a mapping")
        arm_joints = r.names(r.get(s, "arm_joints", "sim."), "sim.arm_joints")
        if len(arm_joints) != dof:
            raise r.fail("sim.arm_joints", f"names {len(arm_joints)} joints, home_joints {dof}")
        urdf = r.get(s, "urdf", "sim.")
        link = r.get(s, "gripper_link", "sim.")
        if not isinstance(urdf, str) or not isinstance(link, str):
            raise r.fail("sim", "urdf and gripper_link must be strings")
        rgba = r.vector(s.get("base_rgba", [0.25, 0.25, 0.28, 1.0]), "sim.base_rgba", 4)
        sim = SimArm(
            urdf,
            arm_joints,
            link,
            r.names(r.get(s, "finger_joints", "sim."), "sim.finger_joints"),
            r.names(r.get(s, "finger_links", "sim."), "sim.finger_links"),
            r.number(s, "finger_open", "sim.", positive=False),
            r.number(s, "finger_closed", "sim.", positive=False),
            (rgba[0], rgba[1], rgba[2], rgba[3]),
        )
    name = r.get(data, "name")
    if not isinstance(name, str) or not name:
        raise r.fail("name", "must be a non-empty string")
    known = {
        "schema",
        "version",
        "name",
        "note",
        "base_radius_m",
        "base_height_m",
        "camera",
        "camera_to_gripper",
        "camera_to_base",
        "arm",
        "observation_poses",
        "gripper_width_m",
        "reach_m",
        "standoff_m",
        "sim",
    }
    return RobotDescription(
        name=name,
        source=where,
        base_radius_m=r.number(data, "base_radius_m"),
        base_height_m=r.number(data, "base_height_m"),
        camera=camera,
        camera_to_gripper=camera_to_gripper,
        camera_to_base=camera_to_base,
        arm_mount=mount,
        tcp_to_gripper=tcp,
        home_joints=home,
        observation_poses=tuple(poses),
        gripper_width_m=r.number(data, "gripper_width_m"),
        reach_m=r.number(data, "reach_m"),
        standoff_m=r.number(data, "standoff_m"),
        sim=sim,
        extra={k: v for k, v in data.items() if k not in known},
    )


def description_to_dict(d: RobotDescription) -> dict[str, Any]:
    """The file form of a description (what :func:`parse_description` reads back)."""

    def mat(m: NDArray[np.float64]) -> list[list[float]]:
        rows: list[list[float]] = np.round(np.asarray(m, dtype=float), 6).tolist()
        return rows

    out: dict[str, Any] = {
        "schema": SCHEMA,
        "version": SCHEMA_VERSION,
        "name": d.name,
        "base_radius_m": d.base_radius_m,
        "base_height_m": d.base_height_m,
        "camera": d.camera.to_dict(),
    }
    if d.camera_to_gripper is not None:
        out["camera_to_gripper"] = mat(d.camera_to_gripper)
    if d.camera_to_base is not None:
        out["camera_to_base"] = mat(d.camera_to_base)
    out["arm"] = {
        "home_joints": list(d.home_joints),
        "mount": mat(d.arm_mount),
        "tcp_to_gripper": mat(d.tcp_to_gripper),
    }
    out["observation_poses"] = []
    for o in d.observation_poses:
        rec: dict[str, Any] = {"name": o.name}
        if o.joints is not None:
            rec["joints"] = [round(v, 6) for v in o.joints]
        if o.camera_to_base is not None:
            rec["camera_to_base"] = mat(o.camera_to_base)
        out["observation_poses"].append(rec)
    out.update(
        gripper_width_m=d.gripper_width_m, reach_m=d.reach_m, standoff_m=d.standoff_m, **d.extra
    )
    if d.sim is not None:
        s = d.sim
        out["sim"] = {
            "urdf": s.urdf,
            "arm_joints": list(s.arm_joints),
            "gripper_link": s.gripper_link,
            "finger_joints": list(s.finger_joints),
            "finger_links": list(s.finger_links),
            "finger_open": s.finger_open,
            "finger_closed": s.finger_closed,
            "base_rgba": list(s.base_rgba),
        }
    return out
