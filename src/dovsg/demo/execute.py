"""The demo's task stage: the two-task instruction on the simulated robot, or, when the
executor cannot run, the robot's task-1 observations fed to the memory update directly.

:func:`execute_instruction` calls the robot entry point (:func:`dovsg.robot.task.run_task`)
on a SimRobot in the changed world, starting from memory version 1; every arrival, pick and
place observes and writes a new memory version; the tasks are judged by
:func:`dovsg.eval.criteria.place_success` on the simulator's truth.
:func:`observe_task1` is the fallback: the scenario's observations (the stops of task 1
from which both changes are visible) go through
``dovsg.change.update.update_memory`` as one new version, so the change detection is still
exercised and reported, and the tasks are reported as not executed, with the reason.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dovsg.config import Config
from dovsg.demo.scenario import Scenario, read_json

log = logging.getLogger(__name__)
SETTLE_STEPS = 240  # before judging a place (dovsg.eval.criteria, api-exec.md)


@dataclass
class Execution:
    mode: str  # executor | scripted | none
    note: str = ""
    episode: dict[str, Any] | None = None  # the executor's JSON log
    verdicts: list[bool | None] = field(default_factory=list)  # success criteria, per task
    path_xy: list[list[float]] | None = None  # the robot's true path
    stops_xy: list[list[float]] | None = None  # where it observed
    error: str | None = None  # why the executor did not run (or stopped)
    seconds: dict[str, float] = field(default_factory=dict)
    start: dict[str, Any] | None = None  # where the robot started, and why there

    def summary(self) -> dict[str, Any]:
        return {
            "mode": self.mode,
            "start": self.start,
            "note": self.note,
            "ok": self.episode is not None and bool(self.episode.get("ok")),
            "error": self.error,
            "observations": None if self.episode is None else self.episode.get("observations"),
            "path_points": 0 if self.path_xy is None else len(self.path_xy),
            "seconds": {k: round(v, 2) for k, v in self.seconds.items()},
        }

    def failures(self) -> list[dict[str, Any]]:
        return [] if self.error is None else [{"stage": "tasks", "message": self.error}]


def execute_instruction(
    scenario: Scenario, memory: Path, work: Path, cfg: Config, seed: int = 0
) -> Execution:
    """Run the instruction through :func:`dovsg.robot.task.run_task` on a SimRobot in the
    changed world, from the memory's newest version (each observation commits a new one).

    A missing entry point gives ``mode="scripted"`` with the reason (the caller then observes
    task 1 directly); an error inside the run gives ``mode="executor"`` with ``error`` set.
    """
    try:
        from dovsg.eval.criteria import place_success
        from dovsg.robot.pipeline_updater import load_store_memory
        from dovsg.robot.task import run_task
        from dovsg.sim.robot_session import place_robot
    except ImportError as exc:
        return Execution(
            mode="scripted",
            note="the executor entry point (dovsg.robot.task.run_task) is not available",
            error=f"executor not run: {exc}",
        )
    from dovsg.sim.scan import load_world
    from dovsg.sim.world import build_world

    t0 = time.perf_counter()
    world = build_world(load_world(scenario.world_after))
    tracked: PathRecorder | None = None
    try:
        drawn = scenario.trial.get("start")  # the executable draw's
        mem = load_store_memory(memory)
        robot, profile = place_robot(
            world,
            mem,
            cfg,
            start=None if drawn is None else (float(drawn[0]), float(drawn[1]), float(drawn[2])),
            seed=seed,
        )
        robot, start = reaching_start(world, mem, scenario.trial, robot, profile, cfg, seed)
        tracked = PathRecorder(robot)
        episode = run_task(
            memory, tracked, scenario.trial["instruction"], cfg, work, profile=profile
        )
        t_run = time.perf_counter()
        world.settle(SETTLE_STEPS)  # the criteria judge objects at rest
        key = {i.gt_id: i.key for i in world.instances}
        verdicts: list[bool | None] = []
        criteria = []
        for task in scenario.trial["tasks"]:
            v = place_success(robot, world, key[task["object"]], key[task["destination"]])
            verdicts.append(bool(v.ok))
            criteria.append(v.to_dict())
        episode["criteria"] = criteria
        return Execution(
            mode="executor",
            note="the executor ran the instruction on the simulated robot, updating the "
            "memory after every arrival, pick and place",
            episode=episode,
            verdicts=verdicts,
            path_xy=tracked.path,
            stops_xy=tracked.stops,
            seconds={"run": t_run - t0, "criteria": time.perf_counter() - t_run},
            start=start,
        )
    except Exception as exc:  # the report says what failed; the demo goes on
        log.exception("the executor failed")
        return Execution(
            mode="executor",
            note="the executor stopped with an error",
            path_xy=None if tracked is None else tracked.path,
            stops_xy=None if tracked is None else tracked.stops,
            error=f"executor error: {type(exc).__name__}: {exc}",
            seconds={"run": time.perf_counter() - t0},
        )
    finally:
        world.close()


def reaching_start(
    world: Any,
    memory: Any,
    trial: dict[str, Any],
    robot: Any,
    profile: Any,
    cfg: Config,
    seed: int = 0,
) -> tuple[Any, dict[str, Any]]:
    """The robot at a start from which the executor's masks (the memory's voxels and floor,
    the robot's height profile) reach a goal near every target of the trial
    (:mod:`dovsg.demo.start`): ``robot`` itself when it stands at one, else a new SimRobot at
    the nearest such cell that is free in the true world. Returns it and what was done."""
    import numpy as np

    from dovsg.demo.start import reaching_starts
    from dovsg.navigation import robot_masks
    from dovsg.robot.base_motion import matrix_to_pose
    from dovsg.robot.protocol import RobotError
    from dovsg.sim.sim_robot import SimRobot

    x, y, yaw = matrix_to_pose(robot.true_base_pose())
    masks = robot_masks(
        [o.voxels for o in memory.objects],
        profile,
        robot.description.base_radius_m,
        cfg.navigation,
        floor_xy=memory.floor_xy,
    )
    starts = reaching_starts(
        masks, task_targets(world, memory, trial), (x, y), cfg.navigation.max_goal_distance_m
    )
    info: dict[str, Any] = {"drawn": [round(v, 3) for v in (x, y, yaw)], "moved_m": 0.0}
    if not len(starts):
        info["note"] = "no start reaches a goal near every target on the executor's masks"
        return robot, info
    if np.allclose(starts[0], (x, y)):
        return robot, info
    robot.remove()
    for sx, sy in starts:
        try:
            moved = SimRobot(world, cfg=cfg, start=(float(sx), float(sy), yaw), seed=seed)
        except RobotError:  # the map missed something where the base would stand
            continue
        info["used"] = [round(float(sx), 3), round(float(sy), 3), round(yaw, 3)]
        info["moved_m"] = round(float(np.hypot(sx - x, sy - y)), 3)
        info["note"] = (
            "the drawn start reaches no goal near every target on the executor's masks "
            "(the memory's floor evidence): moved to the nearest start that does"
        )
        return moved, info
    raise RobotError("no start that reaches every target is free in the simulated world")


def task_targets(world: Any, memory: Any, trial: dict[str, Any]) -> list[Any]:
    """Per target of the trial (task 1's object and destination, task 2's): the points the
    executor will plan to (:func:`dovsg.demo.start.target_points`); the true box for the
    object task 2 finds moved (the memory has its old place)."""
    from dovsg.demo.start import target_points

    by_gt = {i.gt_id: i for i in world.instances}
    out = []
    for task in trial["tasks"]:
        for key in ("object", "destination"):
            gt = task[key]
            lo, hi = world.aabb(by_gt[gt])
            moved = gt == trial.get("modified_object")
            out.append(target_points([] if moved else memory.objects, task[f"{key}_label"], lo, hi))
    return out


class PathRecorder:
    """The robot as the executor sees it, recording the true base path (ground truth, for the
    pictures) after every base motion and where it captured observations."""

    def __init__(self, robot: Any) -> None:
        self._robot = robot
        self.path: list[list[float]] = [self._xy()]
        self.stops: list[list[float]] = []

    def _xy(self) -> list[float]:
        pose = self._robot.true_base_pose()
        return [float(pose[0, 3]), float(pose[1, 3])]

    def move_base_velocity(self, *args: Any, **kwargs: Any) -> Any:
        res = self._robot.move_base_velocity(*args, **kwargs)
        xy = self._xy()
        if xy != self.path[-1]:
            self.path.append(xy)
        return res

    def move_base(self, *args: Any, **kwargs: Any) -> Any:
        res = self._robot.move_base(*args, **kwargs)
        self.path.append(self._xy())
        return res

    def capture_observations(self, *args: Any, **kwargs: Any) -> Any:
        self.stops.append(self._xy())
        return self._robot.capture_observations(*args, **kwargs)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._robot, name)


def observe_task1(scenario: Scenario, memory: Path, cfg: Config, why: str) -> Execution:
    """The fallback: the task-1 observations as one memory update (a new version)."""
    from dovsg.change.update import update_memory

    result = update_memory(memory, scenario.observations, cfg, "oracle")
    info = read_json(scenario.change_dir / "info.json")
    stops = [[float(s[0][3]), float(s[1][3])] for s in info.get("stops", [])]
    return Execution(
        mode="scripted",
        note=(
            f"{why}; instead the robot's observations at the stops of task 1 updated the "
            f"memory (v{result.version_from} -> v{result.version_to})"
        ),
        stops_xy=stops,
        error=f"tasks not executed: {why}",
        seconds=dict(result.seconds),
    )


__all__ = [
    "Execution",
    "execute_instruction",
    "observe_task1",
    "reaching_start",
    "task_targets",
]
