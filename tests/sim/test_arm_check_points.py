"""The long-term draw's arm check plans the grasp on what the executor grasps (its live
views' points of the object, else the map's), not only on the object's true box."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from dovsg.sim.scan import load_world
from dovsg.sim.trial_feasibility import arm_reaches
from dovsg.sim.world import SimWorld

# the small kitchen's pepper and a free stance beside it (found once by a search over the
# scene's objects and free_stops): its true box passes the arm check from there
PEPPER = "body:12"
STANCE = (-1.0868250687222152, 1.600771004256566, 0.0)


def test_a_map_the_executor_cannot_grasp_from_fails_the_check(kitchen_run, sim_cfg) -> None:
    cfg = replace(sim_cfg, perception=replace(sim_cfg.perception, text_encoder="hashing"))
    with SimWorld(load_world(kitchen_run / "gt" / "world.json")) as world:
        inst = next(i for i in world.instances if i.gt_id == PEPPER)
        assert inst.label == "pepper"
        assert arm_reaches(world, cfg, STANCE, inst)  # on the true box, as before
        # the map puts the object 3 m away: the live views see no pepper near there, so the
        # executor grasps the map's points, and no arm pose reaches them (the draw passed
        # such a trial before: every method then failed its Pick up)
        lo, hi = world.aabb(inst)
        axes = [np.linspace(lo[i], hi[i], 5) for i in range(3)]
        box = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        assert not arm_reaches(world, cfg, STANCE, inst, box + np.array([3.0, 0.0, 0.0]))
