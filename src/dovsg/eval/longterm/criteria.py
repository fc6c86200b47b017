"""Success criteria of the long-term benchmark, judged on the simulator's truth.

Navigation and place are issue 11's criteria (:mod:`dovsg.eval.criteria`): the true base
within 0.6 m of the target's nearest collision-surface point (not its axis-aligned box: a
counter's box corner can lie far from where the robot faces it), facing that point within 15
degrees; placed = released, at rest, held up by the destination, off the floor. Picked = the
gripper holds the right object lifted at least ``lift_m`` - 2 cm above where its bottom stood.
A task succeeds when its ``success`` condition of ``trial.json`` holds at its end; a trial
(long-term) when both do.

Every check returns a :class:`~dovsg.eval.criteria.Verdict` whose ``reason`` says why it failed,
so that a failure judged here (while the executor reported success) always carries a reason in
the episode log.
"""

from __future__ import annotations

from typing import Any

from dovsg.eval.criteria import Verdict, navigation_success, place_success


def arrived(robot: Any, world: Any, inst: Any) -> Verdict:
    return navigation_success(robot, world, inst.key)


def picked(robot: Any, world: Any, inst: Any, z0: float, lift_m: float) -> Verdict:
    held = robot.held_object
    held = held() if callable(held) else held  # a property on SimRobot (a method before)
    lo, _ = world.aabb(inst)
    values = {"clearance_m": round(float(lo[2] - z0), 4)}
    if not robot.is_holding() or held != inst.key:
        return Verdict(False, f"not holding {inst.key} (holding {held})", values)
    if lo[2] < z0 + lift_m - 0.02:
        return Verdict(False, f"held only {lo[2] - z0:.3f} m above its support", values)
    return Verdict(True, "", values)


def rests_on(robot: Any, world: Any, obj: Any, dest: Any) -> Verdict:
    """Issue 11's place test (:func:`dovsg.eval.criteria.place_success`, after settling):
    released, at rest, held up by the destination (a contact whose normal points up into the
    object), off the floor. The box test it replaces (bottom within [-1, +3] cm of the
    destination box's top) failed a can standing on a counter whose box top is its raised
    edge, 1.4 cm above the worktop."""
    return place_success(robot, world, obj.key, dest.key)


def parent_of(graph: dict[str, Any], gt_id: str) -> tuple[str, str] | None:
    for e in graph["edges"]:
        if e["child"] == gt_id:
            return str(e["parent"]), str(e["relation"])
    return None


def condition_holds(graph: dict[str, Any], cond: dict[str, Any]) -> bool:
    """``{"object", "parent", "relation": [...]}`` of ``trial.json``'s ``success`` list."""
    got = parent_of(graph, cond["object"])
    return got is not None and got[0] == cond["parent"] and got[1] in cond["relation"]


__all__ = ["arrived", "condition_holds", "parent_of", "picked", "rests_on"]
