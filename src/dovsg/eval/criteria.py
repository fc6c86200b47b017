"""The success criteria of the skills (issue 11, item 6), judged on the simulator's truth.

* navigation: the *true* base stops within 0.6 m of the nearest ground-truth surface point of
  the target, facing that point within 15 degrees, and the drive hit nothing;
* pick: the robot holds the object and its bottom is at least 10 cm above the support it
  stood on (judged right after the lift, before the arm goes home);
* place: released, at rest, and resting on or in the target: a contact with the target whose
  normal points up into the object (the target holds it up), and none with the floor.

The nearest surface point comes from PyBullet's ``getClosestPoints`` between the target's
collision shapes and a thin vertical probe through the base centre, so it is the true
horizontal distance to the body (not to its axis-aligned box). Every function returns a small
verdict record with the measured numbers, JSON-ready through ``to_dict``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.robot.base_motion import matrix_to_pose, wrap

NAV_DISTANCE_M = 0.6  # issue 11, item 6
NAV_YAW_DEG = 15.0  # issue 11, item 6
PICK_CLEARANCE_M = 0.10  # issue 11, item 6: held 10 cm above its support
PICK_TOLERANCE_M = 0.02  # ours: the lift is 10 cm of TCP travel; the grasp may slip ~1 cm
SUPPORT_NORMAL_Z = 0.5  # ours: a contact normal within 60 degrees of vertical holds it up
MAX_REST_SPEED_MPS = 0.05  # ours: slower than this after settling counts as at rest
PROBE_HEIGHT_M = 3.0  # taller than any furniture: the probe spans every height


@dataclass(frozen=True)
class Verdict:
    ok: bool
    reason: str
    values: dict[str, float]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _links_of(world: Any, inst: Any) -> set[int] | None:
    """Link indices of the body that belong to ``inst`` (None: every link)."""
    if inst.link >= 0:
        return {inst.link}
    named = {i.link for i in world.instances if i.uid == inst.uid and i.link >= 0}
    if not named:
        return None
    n = world.p.getNumJoints(inst.uid, physicsClientId=world.client)
    return {-1, *(k for k in range(n) if k not in named)}


def nearest_surface_point(
    world: Any, key: str, xy: tuple[float, float] | NDArray[np.float64]
) -> tuple[NDArray[np.float64], float]:
    """The target's collision surface point nearest to the vertical line through ``xy``, and
    its horizontal distance (0 when the line passes through the body)."""
    p, c = world.p, world.client
    inst = world.instance_by_key(key)
    shape = p.createCollisionShape(
        p.GEOM_CYLINDER, radius=0.001, height=PROBE_HEIGHT_M, physicsClientId=c
    )
    probe = p.createMultiBody(
        0.0,
        shape,
        -1,
        [float(xy[0]), float(xy[1]), PROBE_HEIGHT_M / 2 - 0.05],
        physicsClientId=c,
    )
    try:
        hits = p.getClosestPoints(probe, inst.uid, 20.0, physicsClientId=c)
    finally:
        p.removeBody(probe, physicsClientId=c)
    links = _links_of(world, inst)
    hits = [h for h in hits if links is None or h[4] in links]
    if not hits:
        lo, hi = world.aabb(inst)
        near = np.r_[np.clip(np.asarray(xy, dtype=np.float64), lo[:2], hi[:2]), (lo[2] + hi[2]) / 2]
        return near, float(np.hypot(*(near[:2] - np.asarray(xy, dtype=np.float64))))
    best = min(hits, key=lambda h: h[8])
    point = np.asarray(best[6], dtype=np.float64)
    dist = float(np.hypot(point[0] - xy[0], point[1] - xy[1]))
    return point, 0.0 if best[8] <= 0 else dist


def navigation_success(robot: Any, world: Any, key: str, collided: bool = False) -> Verdict:
    """Item 6's arrival test on the robot's true base pose."""
    x, y, yaw = matrix_to_pose(robot.true_base_pose())
    point, dist = nearest_surface_point(world, key, (x, y))
    bearing = float(np.arctan2(point[1] - y, point[0] - x))
    yaw_err = 0.0 if dist < 1e-6 else abs(float(np.rad2deg(wrap(bearing - yaw))))
    values = {"distance_m": round(dist, 4), "yaw_error_deg": round(yaw_err, 2)}
    if collided:
        return Verdict(False, "collision on the way", values)
    if dist > NAV_DISTANCE_M:
        return Verdict(False, f"stopped {dist:.2f} m from the target (> {NAV_DISTANCE_M})", values)
    if yaw_err > NAV_YAW_DEG:
        return Verdict(False, f"facing {yaw_err:.1f} deg off (> {NAV_YAW_DEG})", values)
    return Verdict(True, "", values)


def pick_success(robot: Any, world: Any, key: str, support_top_z: float) -> Verdict:
    """Held, and the object's bottom >= 10 cm (less a small tolerance) above its support's
    top (``support_top_z``: where its bottom stood before the pick)."""
    lo, _ = world.aabb(world.instance_by_key(key))
    clearance = float(lo[2] - support_top_z)
    values = {"clearance_m": round(clearance, 4)}
    if robot.held_object != key:
        held = robot.held_object
        return Verdict(False, f"not holding {key} (holding {held})", values)
    if clearance < PICK_CLEARANCE_M - PICK_TOLERANCE_M:
        return Verdict(False, f"held only {clearance:.3f} m above its support", values)
    return Verdict(True, "", values)


def support_contacts(world: Any, key: str, other: str) -> int:
    """Contact points where ``other`` holds ``key`` up (contact normal within ~60 degrees of
    vertical, pointing from ``other`` to ``key``), from the last physics step."""
    p, c = world.p, world.client
    obj = world.instance_by_key(key)
    sup = world.instance_by_key(other)
    links = _links_of(world, sup)
    pts = p.getContactPoints(bodyA=obj.uid, bodyB=sup.uid, physicsClientId=c)
    return sum(1 for q in pts if (links is None or q[4] in links) and q[7][2] > SUPPORT_NORMAL_Z)


def place_success(robot: Any, world: Any, key: str, target: str) -> Verdict:
    """Released, at rest, and resting on (or in) the target: the target holds it up (a contact
    whose normal points up into the object) and the floor does not touch it."""
    obj = world.instance_by_key(key)
    lin, _ = world.p.getBaseVelocity(obj.uid, physicsClientId=world.client)
    speed = float(np.linalg.norm(lin))
    world.p.performCollisionDetection(physicsClientId=world.client)
    on_target = support_contacts(world, key, target)
    floors = [i.key for i in world.instances if i.label == "floor"]
    on_floor = sum(
        len(
            world.p.getContactPoints(
                bodyA=obj.uid, bodyB=world.instance_by_key(f).uid, physicsClientId=world.client
            )
        )
        for f in floors
    )
    values = {
        "speed_mps": round(speed, 4),
        "target_contacts": on_target,
        "floor_contacts": on_floor,
    }
    if robot.held_object == key:
        return Verdict(False, "still held", values)
    if on_floor:
        return Verdict(False, "on the floor", values)
    if not on_target:
        return Verdict(False, f"not resting on {target}", values)
    if speed > MAX_REST_SPEED_MPS:
        return Verdict(False, f"still moving ({speed:.2f} m/s)", values)
    return Verdict(True, "", values)


__all__ = [
    "NAV_DISTANCE_M",
    "NAV_YAW_DEG",
    "PICK_CLEARANCE_M",
    "Verdict",
    "navigation_success",
    "nearest_surface_point",
    "pick_success",
    "place_success",
    "support_contacts",
]
