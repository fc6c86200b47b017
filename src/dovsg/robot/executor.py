"""The task executor: runs a plan's subtasks (Go to, Pick up, Place) on any
:class:`~dovsg.robot.protocol.Robot`, keeping the memory current (method step 16).

Each subtask is grounded on the memory as it is *now* (earlier subtasks may have moved
things), then executed: Go to plans on the occupancy grid of the memory's voxels and follows
the path with the PID follower; Pick up computes heuristic grasps from the object's points in
the base frame, ranked from the current TCP pose, approaches from ``pregrasp_m`` back, closes,
lifts ``lift_m``; Place drops at the paper's drop-height pose. After an arrival and after every
Pick up and Place, the robot captures observations and the injected :class:`MemoryUpdater`
(the change/update pipeline: relocalisation, fusion, graph update) returns the new memory and
the relocalised base pose, which corrects the odometry. A failed subtask is retried up to
``executor.max_attempts`` times (a failed grounding target is excluded on the next try); the
episode log records every attempt and is JSON-ready.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from dovsg.planning.grounding import Grounded, NotFound, ground
from dovsg.planning.plan import BACK, GO_TO, PICK_UP, PLACE, Subtask
from dovsg.robot.memory_link import (
    ARRIVED,
    FAILED,
    PICKED,
    PLACED,
    EventAware,
    Memory,
    MemoryUpdate,
    MemoryUpdater,
    SkillEvent,
)
from dovsg.robot.protocol import RobotError
from dovsg.robot.replan import Replan

if TYPE_CHECKING:
    pass

from dovsg.robot.executor_base import Attempt, ExecutorBase, Monitor, SubtaskLog
from dovsg.robot.skill_go_to import GoToSkill
from dovsg.robot.skill_pick import PickSkill
from dovsg.robot.skill_place import PlaceSkill

__all__ = [
    "Attempt",
    "Executor",
    "ExecutorBase",
    "Memory",
    "MemoryUpdate",
    "MemoryUpdater",
    "Monitor",
    "SubtaskLog",
]


class Executor(GoToSkill, PickSkill, PlaceSkill):
    """Runs a plan's subtasks in order, each grounded on the memory as it is now, observing and
    updating the memory after every arrival, Pick up and Place. The skills live in
    :mod:`dovsg.robot.skill_go_to`, :mod:`dovsg.robot.skill_pick` and
    :mod:`dovsg.robot.skill_place`; their shared state in :mod:`dovsg.robot.executor_base`."""

    # ---- memory --------------------------------------------------------------------------
    def observe(self, event: SkillEvent) -> dict[str, Any] | None:
        """Capture, update the memory, take the relocalised pose (no updater: nothing)."""
        if self.update is None or self.work_dir is None:
            return None
        self.observations += 1
        self.stops_xy.append(self._xy()[0])
        name = f"obs_{self.observations:03d}"
        if isinstance(self.update, EventAware):
            self.update.skill_event(event)  # queued: applied by the next update that runs
        try:
            obs = self.robot.capture_observations(self.work_dir / name, name)
        except RobotError as exc:
            # no pose to observe from (the arm, holding an object against a counter, cannot
            # reach one): no update now; the skill event waits for the next observation
            return {"observation": name, "applied": False, "refused": f"capture: {exc}"[:300]}
        out = self.update(self.memory, obs)
        self.memory = out.memory
        if out.base_to_world is not None:
            self.robot.set_base_pose_estimate(out.base_to_world)
        return {"observation": name, "relocalised": out.base_to_world is not None, **out.info}

    def _ground(self, phrase: str, exclude: frozenset[str]) -> Grounded | NotFound:
        return ground(
            phrase,
            self.memory.objects,
            self.memory.graph,
            self.encoder,
            self.cfg.grounding,
            self.cfg.graph,
            exclude,
        )

    def _visited_or_ground(self, phrase: str, exclude: frozenset[str]) -> Grounded | NotFound:
        """The object the last Go to of ``phrase`` reached, while the memory holds it; else
        the grounding of ``phrase``."""
        oid = self.visited.get(phrase.strip().lower())
        obj = next((o for o in self.memory.objects if o.id == oid), None)
        if obj is None or oid in exclude or not len(obj.voxels):
            return self._ground(phrase, exclude)
        pts = obj.voxels.centres()
        return Grounded(phrase, obj.id, obj.label, 1.0, pts, pts.mean(axis=0))

    # ---- the loop ------------------------------------------------------------------------
    def _back_target(self) -> Grounded:
        x, y, _ = self.start_pose
        pt = np.array([[x, y, 0.0]])
        return Grounded(BACK, BACK, BACK, 1.0, pt, pt[0])

    def _event(self, sub: Subtask, attempt: Attempt) -> SkillEvent:
        if not attempt.ok:
            return SkillEvent(FAILED)
        if sub.action == PICK_UP:
            return SkillEvent(PICKED, self.held_id)
        if sub.action == PLACE:
            held, self.held_id, self._grasp_world = self.held_id, None, None
            self._held = None
            moved, self._moved = self._moved, None
            return SkillEvent(PLACED, held, moved)
        return SkillEvent(ARRIVED)

    def run_subtask(self, sub: Subtask) -> SubtaskLog:
        entry = SubtaskLog(sub)
        self._sub = sub
        phrase = sub.object2 if sub.action == PLACE and sub.object2 else sub.object1
        if sub.action not in (GO_TO, PICK_UP, PLACE):
            entry.attempts.append(Attempt(False, f"unknown action {sub.action!r}"))
            return entry
        failed: set[str] = set()
        tries = max(1, self.cfg.executor.max_attempts)
        stops = 0  # Go to: re-plans after a stop, on top of the tries
        while len(entry.attempts) < tries + stops:
            back = sub.action == GO_TO and phrase.strip().lower() == BACK
            if back:
                target: Grounded | NotFound = self._back_target()
            elif sub.action == GO_TO:
                target = self._ground(phrase, frozenset(failed))
            else:
                target = self._visited_or_ground(phrase, frozenset(failed))
            if isinstance(target, NotFound):
                entry.attempts.append(Attempt(False, f"not found: {target.reason}"))
                break
            if sub.action == GO_TO:
                attempt = self.go_to(target)
                entry.attempts.append(attempt)
                upd = self.observe(self._event(sub, attempt))
                if upd is not None:
                    attempt.detail["memory_update"] = upd
                if attempt.ok and not back:
                    # the update on arrival may show the target elsewhere (it was moved):
                    # then this arrival is not one; the next try plans on the new memory
                    now = self._ground(phrase, frozenset(failed))
                    grounded = now if isinstance(now, Grounded) else None
                    there = grounded or target
                    problem = self.arrival_problem(grounded, facing=False) if grounded else ""
                    if not problem:
                        # in reach: face it (a turn in place fixes a facing error), then judge
                        turned = self._face(there)
                        if turned:
                            attempt.detail["refaced_deg"] = turned
                        problem = self.arrival_problem(grounded) if grounded else ""
                    if problem:
                        attempt.ok = False
                        attempt.reason = f"after the memory update: {problem}"
                        continue
                    self.visited[phrase.strip().lower()] = there.id
                    self._tell("arrived", there)
                if attempt.ok:
                    break
                if "no path" in attempt.reason:
                    failed.add(target.id)  # unreachable: try the next best match
                elif attempt.detail.get("bump_xy") and stops < self.cfg.executor.stop_replans:
                    stops += 1  # a stop re-plans around the contact without using a try
                continue
            elif sub.action == PICK_UP:
                attempt = self.pick_up(target)
            else:
                attempt = self.place(target)
            entry.attempts.append(attempt)
            upd = self.observe(self._event(sub, attempt))
            if upd is not None:
                attempt.detail["memory_update"] = upd
            if attempt.ok:
                break
        return entry

    def run(self, subtasks: list[Subtask], replan: Replan | None = None) -> list[SubtaskLog]:
        """All subtasks in order; stops at the first that fails after its retries, unless
        ``replan`` (bounded by ``executor.max_replans``) gives a new rest of the plan."""
        queue = list(subtasks)
        self.completed = False
        while queue:
            sub = queue.pop(0)
            entry = self.run_subtask(sub)
            self.log.append(entry)
            if entry.ok:
                continue
            left = [sub, *queue]
            new = None
            if replan is not None and len(self.replans) < self.cfg.executor.max_replans:
                new = replan(self.log, left, self.memory)
            if not new:
                self.not_attempted = len(queue)
                return self.log
            self.replans.append(
                {
                    "after": len(self.log),
                    "failed": sub.to_dict(),
                    "reason": entry.attempts[-1].reason if entry.attempts else "",
                    "plan": [s.to_dict() for s in new],
                }
            )
            queue = list(new)
        self.completed, self.not_attempted = True, 0
        return self.log

    def episode(self) -> dict[str, Any]:
        return {
            # done when the last plan (the first, or a re-plan) ran to its end
            "ok": bool(self.log) and self.completed,
            "replans": self.replans,
            "not_attempted": self.not_attempted,
            "subtasks": [e.to_dict() for e in self.log],
            "observations": self.observations,
            "memory_version": self.memory.version,
            "path_xy": self.path_xy,
            "true_path_xy": self.true_path_xy,
            "stops_xy": self.stops_xy,
        }
