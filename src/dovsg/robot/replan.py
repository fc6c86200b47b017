"""Re-planning the rest of an instruction after a subtask failed for good.

The executor retries a failed subtask (``executor.max_attempts``, re-grounding between tries).
When the retries are spent, the memory has usually changed since the plan was made: the
update after every arrival, Pick up and Place may have mapped objects that were not there, or
relabelled one. :class:`InstructionReplanner` asks the planner again, with the *current*
memory's labels, and keeps only what is still to do: the subtasks already done (in order) are
dropped from the front of the new plan. A new plan identical to what just failed is no plan
(nothing learned, so the executor stops rather than repeat itself); the executor bounds the
number of re-plans by ``executor.max_replans``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from dovsg.config import Config
from dovsg.planning.plan import Subtask
from dovsg.robot.memory_link import Memory

if TYPE_CHECKING:
    from dovsg.robot.executor import SubtaskLog

Replan = Callable[[Sequence["SubtaskLog"], Sequence[Subtask], Memory], "list[Subtask] | None"]
"""``(log so far, subtasks left including the failed one, memory now) -> new subtasks left``,
or None when there is nothing better to do."""


def still_to_do(done: Sequence[Subtask], plan: Sequence[Subtask]) -> list[Subtask]:
    """``plan`` without its leading subtasks that were already done, matched in order.

    A done subtask that the new plan does not repeat where expected ends the matching: what
    follows is new work (e.g. a different object for the same step).
    """
    i = 0
    for sub in done:
        if i < len(plan) and plan[i] == sub:
            i += 1
    return list(plan[i:])


class InstructionReplanner:
    """Re-plans ``instruction`` on the memory as it is now (``planner`` back end or config's)."""

    def __init__(self, instruction: str, cfg: Config, backend: str | None = None) -> None:
        self.instruction, self.cfg, self.backend = instruction, cfg, backend

    def __call__(
        self, log: Sequence[SubtaskLog], remaining: Sequence[Subtask], memory: Memory
    ) -> list[Subtask] | None:
        from dovsg.planning.errors import PlannerError
        from dovsg.robot.task import plan_instruction

        try:
            plan = plan_instruction(self.instruction, memory, self.cfg, self.backend)
        except PlannerError:
            return None  # the planner cannot help now; the failure stands
        done = [entry.subtask for entry in log if entry.ok]
        rest = still_to_do(done, plan)
        if not rest or rest == list(remaining):
            return None
        return rest


__all__ = ["InstructionReplanner", "Replan", "still_to_do"]
