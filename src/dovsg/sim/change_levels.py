"""The paper's three kinds of scene change, applied to a simulated world from a seeded
:class:`~dovsg.sim.change_context.Context`.

- **minor**: an object moves 5-20 cm on the same support and is still visible from the
  viewpoint that saw it best.
- **appearance**: a previously hidden object becomes visible: a drawer or door opens on
  hidden contents, or a new object is placed.
- **positional**: an object moves to another piece of furniture far away, not visible from
  the viewpoints that saw it; its relations change.

Every physical change is listed (an opened drawer moves the drawer and its handle); an object
never visible before that becomes visible is ``appeared``. Only the changed objects are simulated
while settling (everything else is frozen), so nothing else moves. Each level sets the
context's ``stops``: where the robot will observe the change from.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.sim.change_context import (
    LEVELS,
    SETTLE_STEPS,
    Context,
    free_stops,
    instance_centre,
    overlaps_others,
    pose_record,
    visible_from_stops,
)
from dovsg.sim.gt_graph import ground_truth_graph, parent_map, support_of
from dovsg.sim.kinematics import matrix_to_quat, part_matrix, quat_to_matrix, yaw_quat
from dovsg.sim.objects import CATALOGUE
from dovsg.sim.rooms import _object
from dovsg.sim.spec import ObjectSpec, SimError
from dovsg.sim.world import Instance


def _movable(ctx: Context, parents: dict[str, tuple[str, str]]) -> list[Instance]:
    """Visible small objects standing on furniture with nothing on or in them."""
    w = ctx.world
    carriers = {p for p, _ in parents.values()}
    out = []
    for inst in w.instances:
        if inst.category != "object" or inst.gt_id in carriers:
            continue
        if ctx.nameable is not None and not ctx.nameable(inst):
            continue
        parent, rel = parents[inst.gt_id]
        if rel == "on" and parent != "floor" and ctx.ever_seen(inst):
            out.append(inst)
    return out


def _entry(
    kind: str, level: str, inst: Instance, old: Any, new: Any, **extra: Any
) -> dict[str, Any]:
    return {
        "object": inst.gt_id,
        "label": inst.label,
        "key": inst.key,
        "kind": kind,
        "level": level,
        "old_pose": old,
        "new_pose": new,
        **extra,
    }


def _minor(ctx: Context) -> list[dict[str, Any]]:
    w, s, rng = ctx.world, ctx.cfg.sim, ctx.rng
    parents = parent_map(ground_truth_graph(w, ctx.cfg.classes, ctx.cfg.graph.inside_ratio))
    cands = _movable(ctx, parents)
    for idx in rng.permutation(len(cands)):
        inst = cands[int(idx)]
        frames = ctx.best_frames(inst, 1)
        if not frames:
            continue
        o = w.spec.object_by_key(inst.key)
        old_pos, old_orn = list(o.position), list(o.orientation)
        old_pose = pose_record(w, inst)
        support = support_of(w, inst)
        for _ in range(10):
            dist = rng.uniform(s.minor_min_m, s.minor_max_m)
            a = rng.uniform(-np.pi, np.pi)
            new = [old_pos[0] + dist * np.cos(a), old_pos[1] + dist * np.sin(a), old_pos[2] + 0.003]
            w.set_object_pose(inst.key, new, old_orn)
            if overlaps_others(w, inst.key):
                w.set_object_pose(inst.key, old_pos, old_orn)
                continue
            w.settle(SETTLE_STEPS, only={inst.key})
            moved = float(np.hypot(o.position[0] - old_pos[0], o.position[1] - old_pos[1]))
            ok = (
                support is not None
                and getattr(support_of(w, inst), "gt_id", None) == support.gt_id
                and s.minor_min_m <= moved <= s.minor_max_m
                and ctx.pixels(ctx.scan_poses[frames[0]], inst) >= ctx.min_pixels
            )
            # the stop must show the object in two views, as for the other levels
            seen, stop = (
                visible_from_stops(ctx, inst, free_stops(ctx, instance_centre(w, inst))[:4])
                if ok
                else (0, None)
            )
            if seen >= ctx.min_pixels and stop is not None:
                ctx.stops = [stop]
                return [
                    _entry(
                        "moved",
                        "minor",
                        inst,
                        old_pose,
                        pose_record(w, inst),
                        distance_m=round(moved, 4),
                    )
                ]
            w.set_object_pose(inst.key, old_pos, old_orn)
    raise SimError("minor: no object could be moved 5-20 cm on its support and stay in view")


def _surfaces_far_from(
    ctx: Context, where: NDArray[np.float64], exclude: str
) -> list[tuple[Any, Any, NDArray[np.float64]]]:
    out = []
    for f in ctx.world.spec.furniture:
        if f.key == exclude:
            continue
        for srf in f.surfaces:
            if srf.hidden:
                continue
            m = part_matrix(f, srf.part)
            c = m @ np.array([np.mean(srf.x), np.mean(srf.y), srf.z, 1.0])
            if np.hypot(*(c[:2] - where[:2])) >= ctx.cfg.sim.positional_min_m:
                out.append((f, srf, m))
    return out


def _place_on(
    ctx: Context, key: str, f: Any, srf: Any, m: NDArray[np.float64], margin: float
) -> bool:
    """Put object ``key`` at a random free spot of a surface and let it settle there."""
    w, rng = ctx.world, ctx.rng
    lo, hi = w.local_aabb[key]
    for _ in range(12):
        if srf.x[1] - srf.x[0] < 2 * margin or srf.y[1] - srf.y[0] < 2 * margin:
            return False
        lx = rng.uniform(srf.x[0] + margin, srf.x[1] - margin)
        ly = rng.uniform(srf.y[0] + margin, srf.y[1] - margin)
        p = m @ np.array([lx, ly, srf.z, 1.0])
        orn = yaw_quat(float(rng.uniform(-np.pi, np.pi)))
        rot = quat_to_matrix(orn)
        corners = np.array(
            [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        )
        z = float(p[2]) + 0.003 - float((corners @ rot.T)[:, 2].min())
        w.set_object_pose(key, [float(p[0]), float(p[1]), z], orn)
        if overlaps_others(w, key):
            continue
        w.settle(SETTLE_STEPS, only={key})
        return True
    return False


def _positional(ctx: Context) -> list[dict[str, Any]]:
    w, rng = ctx.world, ctx.rng
    parents = parent_map(ground_truth_graph(w, ctx.cfg.classes, ctx.cfg.graph.inside_ratio))
    cands = _movable(ctx, parents)
    for idx in rng.permutation(len(cands)):
        inst = cands[int(idx)]
        frames = ctx.best_frames(inst, 3)
        if not frames:
            continue
        o = w.spec.object_by_key(inst.key)
        old_pos, old_orn, old_pose = list(o.position), list(o.orientation), pose_record(w, inst)
        old_parent = parents[inst.gt_id][0]
        old_furniture = next(
            (i.key.split("/")[0] for i in w.instances if i.gt_id == old_parent), ""
        )
        targets = _surfaces_far_from(ctx, np.asarray(old_pos), old_furniture)
        for t in rng.permutation(len(targets))[:6]:
            f, srf, m = targets[int(t)]
            if srf.clearance < (w.local_aabb[inst.key][1] - w.local_aabb[inst.key][0])[2] + 0.02:
                continue
            if not _place_on(ctx, inst.key, f, srf, m, margin=0.08):
                w.set_object_pose(inst.key, old_pos, old_orn)
                continue
            new_sup = support_of(w, inst)
            far = (
                np.hypot(o.position[0] - old_pos[0], o.position[1] - old_pos[1])
                >= ctx.cfg.sim.positional_min_m
            )
            hidden_from_old = all(
                ctx.pixels(ctx.scan_poses[fr], inst) < ctx.min_pixels for fr in frames
            )
            stops = free_stops(ctx, instance_centre(w, inst))
            seen_new, stop = visible_from_stops(ctx, inst, stops[:4])
            if (
                new_sup is not None
                and new_sup.gt_id != old_parent
                and far
                and hidden_from_old
                and seen_new >= ctx.min_pixels
                and stop is not None
            ):
                ctx.stops = [stop, *free_stops(ctx, np.asarray(old_pos))[:1]]
                return [
                    _entry(
                        "moved",
                        "positional",
                        inst,
                        old_pose,
                        pose_record(w, inst),
                        distance_m=round(
                            float(np.hypot(o.position[0] - old_pos[0], o.position[1] - old_pos[1])),
                            4,
                        ),
                    )
                ]
            w.set_object_pose(inst.key, old_pos, old_orn)
    raise SimError("positional: no object could be moved far away out of sight of its old place")


def _open_container(ctx: Context) -> list[dict[str, Any]] | None:
    """Open a drawer or door in front of contents never seen; None when there is none."""
    w, rng = ctx.world, ctx.rng
    parents = parent_map(ground_truth_graph(w, ctx.cfg.classes, ctx.cfg.graph.inside_ratio))
    parts = [i for i in w.instances if i.category == "part" and i.label in ("drawer", "door")]
    for idx in rng.permutation(len(parts)):
        part = parts[int(idx)]
        fkey, pname = part.key.split("/", 1)
        f = w.spec.furniture_by_key(fkey)
        holder = part.gt_id if part.label == "drawer" else part.parent_gt
        contents = [
            i
            for i in w.instances
            if i.category == "object" and parents.get(i.gt_id, ("", ""))[0] == holder
        ]
        if not contents or any(ctx.ever_seen(i) for i in contents) or f.joints.get(pname, 0.0) > 0:
            continue
        spec_part = f.part(pname)
        handle = next(i for i in w.instances if i.category == "part" and i.parent_gt == part.gt_id)
        old = {i.instance_id: pose_record(w, i) for i in [part, handle, *contents]}
        before = part_matrix(f, pname)
        value = spec_part.limits[1] * (0.85 if part.label == "drawer" else 0.9)
        w.set_joint(fkey, pname, value)
        moved_contents = []
        if part.label == "drawer":  # contents ride along with the drawer
            delta = part_matrix(f, pname) @ np.linalg.inv(before)
            for c in contents:
                o = w.spec.object_by_key(c.key)
                pos = delta @ np.array([*o.position, 1.0])
                w.set_object_pose(c.key, pos[:3].tolist(), o.orientation)
                moved_contents.append(c)
            w.settle(SETTLE_STEPS, only={c.key for c in contents})
        stops = free_stops(ctx, instance_centre(w, part))
        seen = {c.instance_id: visible_from_stops(ctx, c, stops[:4]) for c in contents}
        if max(n for n, _ in seen.values()) < ctx.min_pixels:
            w.set_joint(fkey, pname, 0.0)
            for c in moved_contents:
                o = w.spec.object_by_key(c.key)
                rec = np.asarray(old[c.instance_id])
                w.set_object_pose(c.key, rec[:3, 3].tolist(), matrix_to_quat(rec))
            continue
        best_stop = max(seen.values(), key=lambda t: t[0])[1]
        ctx.stops = [best_stop] if best_stop is not None else stops[:1]
        entries = [
            _entry(
                "moved",
                "appearance",
                part,
                old[part.instance_id],
                pose_record(w, part),
                joint=pname,
                joint_value=value,
            ),
            _entry("moved", "appearance", handle, old[handle.instance_id], pose_record(w, handle)),
        ]
        for c in contents:
            visible = seen[c.instance_id][0] >= ctx.min_pixels
            if visible or c in moved_contents:
                entries.append(
                    _entry(
                        "appeared" if visible else "moved",
                        "appearance",
                        c,
                        old[c.instance_id],
                        pose_record(w, c),
                        visible_before=False,
                        visible_after=visible,
                    )
                )
        return entries
    return None


def _new_object(ctx: Context) -> list[dict[str, Any]]:
    w, rng = ctx.world, ctx.rng
    kinds = [k for k in CATALOGUE if w.spec.room.kind in k.rooms and not k.container]
    if ctx.nameable is not None:  # a class the room does not have yet names itself
        present = {o.label for o in w.spec.objects}
        kinds = [k for k in kinds if k.label not in present] or kinds
    surfaces = [
        (f, s, part_matrix(f, s.part)) for f in w.spec.furniture for s in f.surfaces if not s.hidden
    ]
    for _ in range(20):
        k = kinds[int(rng.integers(0, len(kinds)))]
        f, srf, m = surfaces[int(rng.integers(0, len(surfaces)))]
        if srf.clearance < k.height + 0.02:
            continue
        obj: ObjectSpec = _object(k, f"{k.label.replace(' ', '_')}_{len(w.spec.objects)}", rng, 4)
        obj.position = [0.0, 0.0, -5.0]  # parked below the floor until placed
        inst = w.add_object(obj)
        if _place_on(ctx, obj.key, f, srf, m, margin=k.footprint + 0.02):
            stops = free_stops(ctx, instance_centre(w, inst))
            n, stop = visible_from_stops(ctx, inst, stops[:4])
            if n >= ctx.min_pixels and stop is not None:
                ctx.stops = [stop]
                return [
                    _entry(
                        "appeared",
                        "appearance",
                        inst,
                        None,
                        pose_record(w, inst),
                        visible_before=False,
                        visible_after=True,
                    )
                ]
        w.remove_last_object()
    raise SimError("appearance: could not place a new object in view")


def apply_level(ctx: Context, level: str) -> list[dict[str, Any]]:
    if level == "minor":
        return _minor(ctx)
    if level == "positional":
        return _positional(ctx)
    if level == "appearance":
        opened = _open_container(ctx) if ctx.rng.random() < 0.7 else None
        return opened if opened is not None else _new_object(ctx)
    raise SimError(f"unknown change level {level!r} (known: {', '.join(LEVELS)})")
