"""The executor's :class:`~dovsg.robot.memory_link.MemoryUpdater` over the real memory update
(:mod:`dovsg.change.update`), on a versioned memory store.

Per observation: a Pick up first moves the grasped object out of the map into the store's held
extra (:func:`dovsg.change.held.pick_up`), a Place puts it back moved by the gripper's motion
(:func:`dovsg.change.held.place`); then :func:`dovsg.change.update.update_memory` relocalises
the observation against the stored keyframes (the odometry is only the relocaliser's
candidate prior, never trusted), removes obsolete voxels, runs perception on the new views,
fuses, re-identifies and updates the local scene graph, committing a new version. The
relocalised base pose goes back to the executor, which corrects the robot's estimate with it.

A refused update (relocalisation failed) leaves the memory at its version and returns no pose
(the odometry stands); the refusal is in ``info``. :class:`RelocaliseOnly` is the variant that
only relocalises (memory never changes), for ablations.
"""

from __future__ import annotations

import logging
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from dovsg.change.report import report_digest
from dovsg.config import Config
from dovsg.robot.memory_link import ARRIVED, PICKED, PLACED, Memory, MemoryUpdate, SkillEvent
from dovsg.robot.protocol import Observation

log = logging.getLogger(__name__)


def load_store_memory(store: str | Path, cfg: Config | None = None) -> Memory:
    """The newest version of a memory store as the executor's :class:`Memory`, with the floor
    its keyframes saw (navigation's free-space evidence)."""
    from dovsg.errors import DovsgError
    from dovsg.memory import MemoryStore
    from dovsg.navigation.evidence import floor_cells

    snap = MemoryStore(store).load()
    if snap.version is None:
        raise DovsgError(f"{store}: the memory holds no version")
    frames = [k.to_frame(i) for i, k in enumerate(snap.keyframes)]
    nav = (cfg or Config()).navigation
    floor = floor_cells(((f, f.pose) for f in frames if f.pose is not None), nav)
    return Memory(list(snap.objects), snap.graph, snap.version, floor if len(floor) else None)


def observation_floor(
    observation: Observation, base_to_world: np.ndarray, cfg: Config
) -> np.ndarray:
    """Floor cells an observation saw, its views placed by the relocalised base pose."""
    from dovsg.navigation.evidence import floor_cells

    posed = [
        (f, base_to_world @ np.asarray(f.camera_to_base))
        for f in observation.frames
        if f.camera_to_base is not None
    ]
    return floor_cells(posed, cfg.navigation)


def _base_pose(report: dict[str, Any]) -> np.ndarray | None:
    obs = report.get("relocalisation", {}).get("observations") or []
    pose = obs[0].get("base_pose") if obs else None
    return None if pose is None else np.asarray(pose, dtype=np.float64)


class PipelineUpdater:
    """``updater(memory, observation) -> MemoryUpdate`` over ``store`` (and
    ``skill_event(event)`` before it: :class:`~dovsg.robot.memory_link.EventAware`).

    ``perception`` names the back end run on the new views (``oracle`` in the simulator: the
    observation folders carry ground-truth masks).
    """

    def __init__(
        self,
        store: str | Path,
        cfg: Config,
        perception: str = "oracle",
        relocaliser: Any = None,
    ) -> None:
        self.store = Path(store)
        self.cfg = cfg
        self.perception = perception
        # None: the store's own keyframe database, reloaded at every update (each update
        # extends it with its views); a relocaliser double only in tests and oracle studies
        self.relocaliser = relocaliser
        self.history: list[dict[str, Any]] = []
        # what the robot did since the last update, in order (an observation that could
        # not be captured leaves its event here for the next one)
        self.pending: list[SkillEvent] = []

    def skill_event(self, event: SkillEvent) -> None:
        """What the robot did before the next observation (applied by the next call)."""
        self.pending.append(event)

    def _held_event(self, event: SkillEvent) -> dict[str, Any]:
        from dovsg.change.held import pick_up, place

        if event.object_id is None:
            return {}
        if event.kind == PICKED:
            v = pick_up(self.store, event.object_id, self.cfg)
            return {"held_version": v, "held": f"picked up {event.object_id}"}
        if event.kind == PLACED:
            t = np.eye(4) if event.transform is None else np.asarray(event.transform)
            v = place(self.store, event.object_id, t, self.cfg)
            return {"held_version": v, "held": f"placed {event.object_id}"}
        return {}

    def __call__(self, memory: Memory, observation: Observation) -> MemoryUpdate:
        from dovsg.change.held import HeldObjectError
        from dovsg.change.update import UpdateRefused, update_memory
        from dovsg.navigation.evidence import merge_floor

        t0, c0 = time.perf_counter(), time.process_time()
        events, self.pending = self.pending or [SkillEvent(ARRIVED)], []
        info: dict[str, Any] = {"event": events[-1].kind, "observation": observation.folder.name}
        if len(events) > 1:
            info["events"] = [e.kind for e in events]
        for event in events:
            try:
                info.update(self._held_event(event))
            except HeldObjectError as exc:  # e.g. the object was already put back by an update
                info["held_error"] = str(exc)
        try:
            upd = update_memory(
                self.store, observation.folder, self.cfg, self.perception, self.relocaliser
            )
        except UpdateRefused as exc:
            info.update({"applied": False, "refused": str(exc)})
            info["seconds"] = round(time.perf_counter() - t0, 3)
            self.history.append(info)
            log.warning("%s", exc)
            fresh = (
                replace(load_store_memory(self.store, self.cfg), floor_xy=memory.floor_xy)
                if "held_version" in info
                else memory
            )
            return MemoryUpdate(fresh, None, info)
        pose = _base_pose(upd.report)
        info.update(
            {
                "applied": True,
                "version": upd.version_to,
                **report_digest(upd.report),
                "reloc": {
                    k: upd.report["relocalisation"].get(k) for k in ("ok", "fitness", "rmse")
                },
                "seconds": round(time.perf_counter() - t0, 3),
                "cpu_s": round(time.process_time() - c0, 3),  # not inflated by machine load
            }
        )
        self.history.append(info)
        floor = memory.floor_xy
        if pose is not None:
            floor = merge_floor(floor, observation_floor(observation, pose, self.cfg))
        new = Memory(list(upd.update.objects), upd.graph, upd.version_to, floor)
        return MemoryUpdate(new, pose, info)


class RelocaliseOnly:
    """Relocalise every observation against ``store``; the memory never changes."""

    def __init__(self, store: str | Path, cfg: Config) -> None:
        from dovsg.change.observations import relocaliser_for
        from dovsg.memory import MemoryStore

        self.relocaliser = relocaliser_for(MemoryStore(store).load(), cfg)

    def __call__(self, memory: Memory, observation: Observation) -> MemoryUpdate:
        views = [f.with_pose(None) for f in observation.frames]
        res = self.relocaliser.relocalise(views)
        info = {"observation": observation.folder.name, "reloc_ok": res.ok}
        return MemoryUpdate(memory, res.base_pose if res.ok else None, info)


__all__ = ["PipelineUpdater", "RelocaliseOnly", "load_store_memory"]
