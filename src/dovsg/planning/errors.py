"""Errors of the planning stage; all are :class:`dovsg.errors.DovsgError`."""

from __future__ import annotations

from dovsg.errors import DovsgError


class PlannerError(DovsgError):
    """No plan could be produced (the message says why, attempt by attempt)."""


class PlanValidationError(PlannerError):
    """A reply that is not a valid plan (bad JSON, unknown action, missing object, ...)."""


class PlannerUnavailable(PlannerError):
    """A back end that is not configured or cannot be reached (no key, no server, no model)."""


class InstructionParseError(PlannerError):
    """The rule-based decomposer found a clause it cannot read."""
