"""The executor's memory updaters for the benchmark's methods (``dovsg.robot.memory_link``).

:class:`LocalUpdater` (dovsg, ``oracle`` localisation) runs the memory update of
:func:`dovsg.change.update.plan_update` in memory: held-object bookkeeping on Pick up / Place
(as :mod:`dovsg.change.held` does on a store: out of the map while held, back moved by the
gripper's motion), then obsolete-voxel removal, perception on the new views, fusion,
re-identification and the local graph update; the new views become keyframes. It differs from
:class:`dovsg.robot.pipeline_updater.PipelineUpdater` (used with ``feature`` localisation) only
in not committing a store version per update and in taking the camera poses from the
simulator, which keeps an episode within minutes on this machine.

:class:`PoseOnly` (static, rebuild): the memory never changes; the base pose is localised.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

import numpy as np

from dovsg.change.report import report_digest
from dovsg.config import Config
from dovsg.eval.longterm.methods import MapState, OracleRelocaliser


def _base_of(view: Any) -> Any:
    return np.asarray(view.pose) @ np.linalg.inv(np.asarray(view.camera_to_base))


class LocalUpdater:
    """``(memory, observation) -> MemoryUpdate`` with ``skill_event`` (EventAware)."""

    def __init__(self, state: MapState, robot: Any, cfg: Config, floor_xy: Any = None) -> None:
        self.state, self.robot, self.cfg = state, robot, cfg
        self.floor_xy = floor_xy  # the floor seen so far (each observation's is added)
        self.relocaliser = OracleRelocaliser(robot)
        self.held: dict[str, Any] = {}
        # skill events since the last update, in order (a failed capture leaves its own here)
        self.events: list[Any] = []
        self.history: list[dict[str, Any]] = []

    def skill_event(self, event: Any) -> None:
        self.events.append(event)

    def _held_all(self) -> dict[str, Any]:
        events, self.events = self.events, []
        info: dict[str, Any] = {}
        for ev in events:
            info.update(self._held(ev))
        return info

    def _held(self, ev: Any) -> dict[str, Any]:
        from dovsg.graph import update_graph
        from dovsg.mapping.objects import ObjectMap
        from dovsg.robot.memory_link import PICKED, PLACED

        s = self.state
        if ev is None or ev.object_id is None:
            return {}
        objects = ObjectMap(dict(s.objects.objects), s.objects.next_index)
        if ev.kind == PICKED and ev.object_id in objects:
            self.held[ev.object_id] = objects.remove(ev.object_id)
            info = {"held": f"picked up {ev.object_id}"}
        elif ev.kind == PLACED and ev.object_id in self.held:
            obj = self.held.pop(ev.object_id)
            t = np.eye(4) if ev.transform is None else np.asarray(ev.transform, dtype=np.float64)
            objects.add(replace(obj, voxels=obj.voxels.transformed(t)))
            info = {"held": f"placed {ev.object_id}"}
        else:
            return {"held_error": f"{ev.kind} {ev.object_id}: not in the map / not held"}
        s.version += 1
        s.graph = update_graph(s.graph, objects, {ev.object_id}, self.cfg, version=s.version)
        s.objects = objects
        return info

    def __call__(self, memory: Any, observation: Any) -> Any:
        from dovsg.change.observations import read_observations
        from dovsg.change.update import UpdateRefused, plan_update
        from dovsg.robot.memory_link import Memory, MemoryUpdate

        t0, c0 = time.perf_counter(), time.process_time()
        info: dict[str, Any] = {"observation": observation.folder.name, **self._held_all()}
        s = self.state
        obs = read_observations(observation.folder, self.cfg, "oracle")
        try:
            plan = plan_update(
                s.objects,
                s.graph,
                s.version,
                obs,
                self.relocaliser,
                self.cfg,
                s.keyframes,
                self.held,
            )
        except UpdateRefused as exc:
            info.update({"applied": False, "refused": str(exc)[:300]})
            self.history.append(info)
            return MemoryUpdate(
                Memory(list(s.objects), s.graph, s.version, self.floor_xy), None, info
            )
        s.version += 1
        s.objects, s.graph = plan.update.objects, plan.graph
        self.held = dict(plan.still_held)
        s.keyframes = s.keyframes + list(plan.posed)  # the new views become keyframes
        info.update(
            {
                "applied": True,
                "version": s.version,
                **report_digest(plan.report),
                "parts_s": {k: round(v, 3) for k, v in plan.seconds.items()},
                "seconds": round(time.perf_counter() - t0, 3),
                # this process's CPU time: unlike wall time, it does not grow with the load
                # that the benchmark's other workers put on the machine
                "cpu_s": round(time.process_time() - c0, 3),
            }
        )
        self.history.append(info)
        base = _base_of(plan.posed[0])
        from dovsg.navigation.evidence import merge_floor
        from dovsg.robot.pipeline_updater import observation_floor

        self.floor_xy = merge_floor(self.floor_xy, observation_floor(observation, base, self.cfg))
        return MemoryUpdate(Memory(list(s.objects), s.graph, s.version, self.floor_xy), base, info)


class PoseOnly:
    """The static and rebuild methods' updater: the memory never changes; the base pose is
    localised (the truth with ``oracle`` localisation, else the relocaliser's estimate)."""

    def __init__(self, robot: Any, relocaliser: Any = None) -> None:
        self.robot, self.relocaliser = robot, relocaliser
        self.history: list[dict[str, Any]] = []

    def __call__(self, memory: Any, observation: Any) -> Any:
        from dovsg.robot.memory_link import MemoryUpdate

        if self.relocaliser is None:
            return MemoryUpdate(memory, self.robot.true_base_pose(), {})
        res = self.relocaliser.relocalise([f.with_pose(None) for f in observation.frames])
        info = {"reloc_ok": res.ok}
        self.history.append(info)
        return MemoryUpdate(memory, res.base_pose if res.ok else None, info)


__all__ = ["LocalUpdater", "PoseOnly"]
