"""What the executor and the memory update say to each other (no I/O, no pipeline here).

After an arrival, a Pick up or a Place the executor captures an observation and calls its
:data:`MemoryUpdater` with the memory it plans on and the observation; an updater that is also
:class:`EventAware` is first told what the robot just did (a :class:`SkillEvent`), so a picked
object can be kept aside as held and a placed one put back where the gripper took it. The
updater answers with the new memory and the base pose relocalised from the observation
(``None``: relocalisation failed or was not asked for, the odometry stands).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from dovsg.graph.scene_graph import SceneGraph
from dovsg.mapping.objects import MapObject
from dovsg.robot.protocol import Observation
from dovsg.types import Pose

ARRIVED = "arrived"
PICKED = "picked"
PLACED = "placed"
FAILED = "failed"  # an attempt failed; the robot looks again before the retry


@dataclass
class Memory:
    objects: list[MapObject]
    graph: SceneGraph
    version: int | None = None  # the store version this is (None: not from a store)
    # (M, 2) grid cells where the memory's views saw floor (navigation's free-space evidence;
    # None: the map's extent is the only evidence, see dovsg.navigation.grid)
    floor_xy: NDArray[np.float64] | None = None


@dataclass(frozen=True)
class SkillEvent:
    kind: str  # ARRIVED | PICKED | PLACED | FAILED
    object_id: str | None = None  # PICKED / PLACED: the memory id of the object
    transform: Pose | None = None  # PLACED: world-frame motion of the object since the grasp


@dataclass(frozen=True)
class MemoryUpdate:
    memory: Memory
    base_to_world: Pose | None = None  # the relocalised base pose, None: keep the odometry
    info: dict[str, Any] = field(default_factory=dict)  # JSON-ready, for the episode log


MemoryUpdater = Callable[[Memory, Observation], MemoryUpdate]
"""The change/update pipeline as the executor sees it: memory + observation -> new memory
and the relocalised base pose."""


@runtime_checkable
class EventAware(Protocol):
    """An updater that wants to know what the robot did before it sees the observation (the
    executor calls ``skill_event`` right before ``updater(memory, observation)``)."""

    def skill_event(self, event: SkillEvent) -> None: ...


__all__ = [
    "ARRIVED",
    "FAILED",
    "PICKED",
    "PLACED",
    "EventAware",
    "Memory",
    "MemoryUpdate",
    "MemoryUpdater",
    "SkillEvent",
]
