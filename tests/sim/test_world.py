from __future__ import annotations

import json

import numpy as np
import pytest

from dovsg.config import SimConfig
from dovsg.sim.render import render
from dovsg.sim.rooms import ROOM_TYPES, generate_room
from dovsg.sim.spec import SimError, WorldSpec
from dovsg.sim.trajectory import handheld_trajectory, scan_intrinsics
from dovsg.sim.world import SimWorld


def _views(spec: WorldSpec, cfg: SimConfig, settle: int):
    with SimWorld(spec) as world:
        world.settle(settle)
        intr = scan_intrinsics(cfg, 96, 72)
        poses = handheld_trajectory(world.spec.room, 3, cfg, 0)
        return [render(world, p, intr, cfg.near_m, cfg.far_m) for p in poses], world.spec.to_dict()


def test_same_seed_gives_identical_images_and_other_seeds_do_not():
    cfg = SimConfig()
    a, state_a = _views(generate_room("office", 5, cfg), cfg, 60)
    b, state_b = _views(generate_room("office", 5, cfg), cfg, 60)
    c, _ = _views(generate_room("office", 6, cfg), cfg, 60)
    assert state_a == state_b
    for va, vb in zip(a, b, strict=True):
        assert np.array_equal(va.rgb, vb.rgb)
        assert np.array_equal(va.depth, vb.depth)
        assert np.array_equal(va.instances, vb.instances)
    assert any(not np.array_equal(va.rgb, vc.rgb) for va, vc in zip(a, c, strict=True))


def test_world_json_reloads_the_settled_world_exactly():
    cfg = SimConfig()
    views, state = _views(generate_room("bedroom", 2, cfg), cfg, 120)
    reloaded = WorldSpec.from_dict(json.loads(json.dumps(state)))
    again, _ = _views(reloaded, cfg, 0)
    for va, vb in zip(views, again, strict=True):
        assert np.array_equal(va.rgb, vb.rgb)
        assert np.array_equal(va.instances, vb.instances)


def test_rooms_have_furniture_objects_and_articulated_parts():
    cfg = SimConfig()
    for kind in ROOM_TYPES:
        spec = generate_room(kind, 0, cfg)
        assert cfg.objects_min <= len(spec.objects) <= cfg.objects_max + 4  # + items in bowls
        joints = {p.joint for f in spec.furniture for p in f.parts}
        assert {"prismatic", "revolute"} & joints
        handles = [p for f in spec.furniture for p in f.parts if p.label == "handle"]
        assert handles and all(h.parent is not None for h in handles)
        assert any(
            bool(o.on) and ("drawer" in o.on or o.on.endswith("carcass")) for o in spec.objects
        )
        large = generate_room(kind, 0, cfg, area_m2=cfg.max_area_m2)  # efficiency benchmark size
        assert large.room.width * large.room.depth == pytest.approx(cfg.max_area_m2, rel=1e-3)
    with pytest.raises(SimError, match="unknown room type"):
        generate_room("garage", 0, cfg)
    with pytest.raises(SimError, match="outside"):
        generate_room("kitchen", 0, cfg, area_m2=80.0)


def test_links_are_instances_of_their_own():
    cfg = SimConfig()
    with SimWorld(generate_room("kitchen", 1, cfg)) as world:
        labels = {i.label for i in world.instances if i.category == "part"}
        assert {"drawer", "handle", "door"} <= labels
        lut = world.instance_lut()
        drawer = next(i for i in world.instances if i.label == "drawer")
        counter = world.instance_by_key(drawer.key.split("/")[0])
        assert lut[drawer.uid, drawer.link + 1] == drawer.instance_id
        assert lut[counter.uid, 0] == counter.instance_id != drawer.instance_id
        assert len({i.instance_id for i in world.instances}) == len(world.instances)


def test_narrow_width_is_the_spec_size_not_the_rotated_aabb():
    spec = generate_room("kitchen", 0, SimConfig())
    with SimWorld(spec) as world:
        objects = [i for i in world.instances if i.category == "object"]
        seen = set()
        for inst in objects:
            o = world.spec.object_by_key(inst.key)
            lo, hi = world.aabb(inst)
            width = world.narrow_width(inst)
            if o.shape == "box":
                assert width == pytest.approx(2 * min(o.size[0], o.size[1]))
            elif o.shape in ("cylinder", "sphere", "capsule"):
                assert width == pytest.approx(2 * o.size[0])
            # the world AABB never reads narrower than the object (it may read wider)
            assert width <= float(np.min(hi[:2] - lo[:2])) + 1e-6
            seen.add(o.shape)
        assert {"box", "cylinder"} <= seen
