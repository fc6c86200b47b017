"""The ground-truth scene graph, read from the simulator's state (not the mapper's rules).

- ``belong``: from articulation: a drawer or door belongs to its cabinet, a handle to the
  drawer or door it is fixed to.
- ``inside``: >= ``inside_ratio`` of the object's volume (sampled on a grid inside its shape)
  lies within a container's interior box (cabinet, fridge, wardrobe, drawer, bowl, box).
- ``on``: from support contact: the body (or link) touching the object from below with an
  upward contact normal; furniture stands on the floor.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import ClassesConfig
from dovsg.sim.kinematics import quat_to_matrix
from dovsg.sim.spec import Box
from dovsg.sim.world import Instance, SimWorld

GRAPH_SCHEMA = "dovsg.scene_graph"
SUPPORT_NORMAL_Z = 0.7  # a supporting contact pushes mostly upwards
CONTACT_DISTANCE_M = 0.01


def _link_matrix(world: SimWorld, uid: int, link: int) -> NDArray[np.float64]:
    p, c = world.p, world.client
    if link < 0:
        pos, orn = p.getBasePositionAndOrientation(uid, physicsClientId=c)
    else:
        state = p.getLinkState(uid, link, computeForwardKinematics=True, physicsClientId=c)
        pos, orn = state[4], state[5]
    m = np.eye(4)
    m[:3, :3] = quat_to_matrix(orn)
    m[:3, 3] = pos
    return m


def volume_samples(world: SimWorld, key: str, n: int = 7) -> NDArray[np.float64]:
    """World points filling the object's volume (grid in its frame, cut to its shape)."""
    o = world.spec.object_by_key(key)
    lo, hi = world.local_aabb[key]
    t = (np.arange(n) + 0.5) / n
    g = np.stack(np.meshgrid(t, t, t, indexing="ij"), axis=-1).reshape(-1, 3)
    pts = lo + g * (hi - lo)
    centre, half = (lo + hi) / 2, (hi - lo) / 2
    q = (pts - centre) / half
    if o.shape == "sphere":
        pts = pts[(q**2).sum(axis=1) <= 1.0]
    elif o.shape == "cylinder":
        pts = pts[q[:, 0] ** 2 + q[:, 1] ** 2 <= 1.0]
    m = world.object_pose(key)
    return pts @ m[:3, :3].T + m[:3, 3]


def inside_fraction(
    points: NDArray[np.float64], frame: NDArray[np.float64], interior: Box
) -> float:
    local = (points - frame[:3, 3]) @ frame[:3, :3]
    d = np.abs(local - np.asarray(interior.center)) <= np.asarray(interior.half)
    return float(d.all(axis=1).mean()) if len(points) else 0.0


def containers(
    world: SimWorld, classes: ClassesConfig
) -> list[tuple[Instance, NDArray[np.float64], Box]]:
    """Every container instance with the world frame and box of its interior."""
    out = []
    names = set(classes.containers)
    for inst in world.instances:
        if inst.label not in names:
            continue
        if inst.category == "furniture":
            f = world.spec.furniture_by_key(inst.key)
            if f.interior is not None:
                out.append((inst, _link_matrix(world, inst.uid, -1), f.interior))
        elif inst.category == "part":
            fkey, part = inst.key.split("/", 1)
            box = world.spec.furniture_by_key(fkey).part(part).interior
            if box is not None:
                out.append((inst, _link_matrix(world, inst.uid, inst.link), box))
        elif inst.category == "object":
            box = world.spec.object_by_key(inst.key).interior
            if box is not None:
                out.append((inst, world.object_pose(inst.key), box))
    return out


def support_of(world: SimWorld, inst: Instance) -> Instance | None:
    """The instance touching ``inst`` from below with an upward normal (most contacts)."""
    p, c = world.p, world.client
    lo, hi = world.aabb(inst)
    centre_z = (lo[2] + hi[2]) / 2
    lut = world.instance_lut()
    by_id = {i.instance_id: i for i in world.instances}
    near = (
        p.getOverlappingObjects(lo - CONTACT_DISTANCE_M, hi + CONTACT_DISTANCE_M, physicsClientId=c)
        or []
    )
    scores: dict[int, list[float]] = {}
    for uid in sorted({u for u, _ in near if u != inst.uid}):
        for cp in p.getClosestPoints(inst.uid, uid, CONTACT_DISTANCE_M, physicsClientId=c) or []:
            link_b, pos_b, normal_b = cp[4], cp[6], cp[7]
            if normal_b[2] < SUPPORT_NORMAL_Z or pos_b[2] > centre_z:
                continue
            sid = (
                int(lut[uid, link_b + 1]) if uid < lut.shape[0] and link_b + 1 < lut.shape[1] else 0
            )
            if sid and by_id[sid].label != "wall":
                scores.setdefault(sid, []).append(pos_b[2])
    if not scores:
        return None
    best = max(scores, key=lambda s: (len(scores[s]), max(scores[s])))
    return by_id[best]


def _node(world: SimWorld, inst: Instance, classes: ClassesConfig) -> dict[str, Any]:
    lo, hi = world.aabb(inst)
    return {
        "id": inst.gt_id,
        "label": inst.label,
        "centroid": ((lo + hi) / 2).round(4).tolist(),
        "bbox_min": lo.round(4).tolist(),
        "bbox_max": hi.round(4).tolist(),
        "is_part": inst.label in classes.parts,
        "key": inst.key,
        "instance_id": inst.instance_id,
    }


def object_parent(
    world: SimWorld, inst: Instance, classes: ClassesConfig, inside_ratio: float
) -> tuple[str, str]:
    """(parent gt id, relation) of a small object: ``inside`` wins over ``on``."""
    pts = volume_samples(world, inst.key)
    best: tuple[float, Instance] | None = None
    for cont, frame, box in containers(world, classes):
        if cont.instance_id == inst.instance_id:
            continue
        if inside_fraction(pts, frame, box) >= inside_ratio and (
            best is None or box.volume < best[0]
        ):
            best = (box.volume, cont)
    if best is not None:
        return best[1].gt_id, "inside"
    sup = support_of(world, inst)
    return ("floor" if sup is None else sup.gt_id), "on"


def ground_truth_graph(
    world: SimWorld, classes: ClassesConfig, inside_ratio: float
) -> dict[str, Any]:
    """The scene graph JSON of formats.md for the world's current state."""
    nodes: list[dict[str, Any]] = [{"id": "floor", "label": "floor"}]
    edges: list[dict[str, Any]] = []
    for inst in world.instances:
        if inst.category == "structure":
            continue
        nodes.append(_node(world, inst, classes))
        if inst.category == "furniture":
            parent, relation, rule = "floor", "on", "support"
        elif inst.category == "part":
            parent, relation, rule = inst.parent_gt or "floor", "belong", "articulation"
        else:
            parent, relation = object_parent(world, inst, classes, inside_ratio)
            rule = "containment" if relation == "inside" else "support"
        edges.append(
            {
                "child": inst.gt_id,
                "parent": parent,
                "relation": relation,
                "provenance": {"rule": f"sim:{rule}"},
            }
        )
    return {"schema": GRAPH_SCHEMA, "version": 1, "nodes": nodes, "edges": edges}


def parent_map(graph: dict[str, Any]) -> dict[str, tuple[str, str]]:
    """child id -> (parent id, relation)."""
    return {e["child"]: (e["parent"], e["relation"]) for e in graph["edges"]}
