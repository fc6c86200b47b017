"""Language task planning: instruction -> validated plan (formats.md "Plan JSON").

Back ends behind one :class:`~dovsg.planning.base.Planner` protocol: ``rules`` (deterministic,
offline, the default), ``local`` (xllamacpp + SmolLM2 on 127.0.0.1) and ``openai`` (any
OpenAI-compatible chat-completions server). Heavy pieces import lazily.
"""

from __future__ import annotations

from dovsg.planning.base import BACKENDS, Planner
from dovsg.planning.errors import (
    InstructionParseError,
    PlannerError,
    PlannerUnavailable,
    PlanValidationError,
)
from dovsg.planning.plan import ACTIONS, Plan, Subtask, plans_match, validate_plan

__all__ = [
    "ACTIONS",
    "BACKENDS",
    "InstructionParseError",
    "Plan",
    "PlanValidationError",
    "Planner",
    "PlannerError",
    "PlannerUnavailable",
    "Subtask",
    "plans_match",
    "validate_plan",
]
