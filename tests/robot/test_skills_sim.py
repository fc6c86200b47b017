from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dovsg.config import Config


def test_pick_and_place_in_the_simulated_office(tmp_path: Path) -> None:
    pytest.importorskip("pybullet")
    from dovsg.eval.skills import pick_place_episode
    from dovsg.navigation import build_grid
    from dovsg.navigation.bench import oracle_voxels
    from dovsg.sim.scan import generate_settled
    from dovsg.sim.sim_robot import SimRobot

    cfg = Config()
    with generate_settled("office", 0, cfg) as world:
        grid = build_grid(oracle_voxels(world, cfg), cfg.navigation)
        starts = np.argwhere(grid.traversable(0.5))
        sxy = grid.centre_of(starts[len(starts) // 2])
        robot = SimRobot(world, cfg=cfg, start=(float(sxy[0]), float(sxy[1]), 0.0))
        try:
            out = pick_place_episode(world, robot, "glasses_case_18", "table", cfg, tmp_path)
        finally:
            robot.remove()
    subtasks = out["episode"]["subtasks"]
    assert [s["action"] for s in subtasks] == ["Go to", "Pick up", "Go to", "Place"]
    assert (out["nav"], out["pick"], out["place"]) == (True, True, True), subtasks
    v = out["verdicts"]
    assert v["nav"]["values"]["distance_m"] <= 0.6 and v["nav"]["values"]["yaw_error_deg"] <= 15
    assert v["pick"]["values"]["clearance_m"] >= 0.08
    assert v["place"]["values"]["target_contacts"] >= 1


@pytest.mark.slow
# with the office test above: one seed per room type, as the benchmark's chooser picks it
# (about 20 s each at load 4)
@pytest.mark.parametrize(("room", "seed"), [("kitchen", 2), ("living_room", 0), ("bedroom", 0)])
def test_a_chosen_episode_runs_end_to_end(tmp_path: Path, room: str, seed: int) -> None:
    """A seed of a further room type as the benchmark chooses it (kitchen: a lemon to the
    counter): the chooser and the executor plan on the same grid, so the Go to's succeed and
    the pick and place hold on the simulator's truth."""
    pytest.importorskip("pybullet")
    from dovsg.eval.skills import choose_episode, pick_place_episode
    from dovsg.sim.scan import generate_settled
    from dovsg.sim.sim_robot import SimRobot

    cfg = Config()
    with generate_settled(room, seed, cfg) as world:
        choice = choose_episode(world, cfg, np.random.default_rng(seed))
        assert choice is not None
        start, obj, target = choice
        robot = SimRobot(world, cfg=cfg, start=start, seed=seed)
        try:
            out = pick_place_episode(world, robot, obj, target, cfg, tmp_path)
        finally:
            robot.remove()
    assert (out["nav"], out["pick"], out["place"]) == (True, True, True), out["verdicts"]
    assert out["verdicts"]["nav_target"]["ok"]
