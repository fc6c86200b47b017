"""The one planner interface that every back end (`rules`, `local`, `openai`) implements."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

from dovsg.planning.plan import Plan

BACKENDS: tuple[str, ...] = ("rules", "local", "openai")


@runtime_checkable
class Planner(Protocol):
    """Turns one instruction into a validated :class:`Plan`.

    ``labels`` are the object labels present in the memory (may be empty); back ends that
    prompt a model pass them on so names can be grounded, the rules back end ignores them.
    ``close`` releases what the back end started (a local server); it is safe to call twice.
    """

    name: str

    def plan(self, instruction: str, labels: Sequence[str] = ()) -> Plan: ...

    def close(self) -> None: ...
