"""A planner that asks a chat model, validates the reply and retries within bounds.

Shared by the ``openai`` and ``local`` back ends. Per attempt: one request, then
:func:`~dovsg.planning.plan.validate_plan`. What happens on failure:

- a reply that does not validate (invalid JSON, unknown action, missing object, ...): ask again
  with the reason added to the prompt;
- HTTP 400/422 while asking for a JSON-schema response format: the server does not support it;
  fall back to ``json_object``, then to no response format (this does not use up a retry);
- a timeout, HTTP 429 or 5xx: wait (exponential back-off) and ask again;
- HTTP 401/403/404 or a refused connection: the back end is not usable; stop at once.

After ``1 + max_retries`` attempts a :class:`PlannerError` lists every attempt's problem.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from dovsg.planning.errors import PlannerError, PlannerUnavailable, PlanValidationError
from dovsg.planning.http_client import ChatHTTPError, ChatProtocolError, ChatTimeout
from dovsg.planning.plan import Plan, parse_plan_text, plan_json_schema, validate_plan
from dovsg.planning.prompts import build_messages

log = logging.getLogger(__name__)

FORMATS = ("json_schema", "json_object", "none")


class ChatClient(Protocol):
    def complete(
        self,
        messages: list[dict[str, str]],
        *,
        response_format: dict[str, Any] | None = None,
        temperature: float = 0.0,
        max_tokens: int = 512,
    ) -> str: ...


def response_format(kind: str, max_subtasks: int) -> dict[str, Any] | None:
    if kind == "json_schema":
        return {
            "type": "json_schema",
            "json_schema": {
                "name": "plan",
                "strict": True,
                "schema": plan_json_schema(max_subtasks),
            },
        }
    if kind == "json_object":
        return {"type": "json_object"}
    return None


@dataclass
class LLMPlanner:
    client: ChatClient
    name: str = "openai"
    max_retries: int = 3
    retry_backoff_s: float = 0.5
    temperature: float = 0.0
    max_tokens: int = 512
    max_subtasks: int = 16
    json_schema: bool = True
    ground_labels: bool = True
    require_grounded: bool = False
    sleep: Callable[[float], None] = time.sleep
    # the response format the server accepted last (kept across instructions)
    _format_index: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        self._format_index = 0 if self.json_schema else 1

    def plan(self, instruction: str, labels: Sequence[str] = ()) -> Plan:
        if not instruction.strip():
            raise PlannerError("empty instruction")
        shown = list(labels) if self.ground_labels else []
        problems: list[str] = []
        feedback: str | None = None
        attempts = 1 + max(0, self.max_retries)
        attempt = 0
        while attempt < attempts:
            kind = FORMATS[self._format_index]
            messages = build_messages(instruction, shown, feedback=feedback)
            try:
                text = self.client.complete(
                    messages,
                    response_format=response_format(kind, self.max_subtasks),
                    temperature=self.temperature,
                    max_tokens=self.max_tokens,
                )
                return validate_plan(
                    parse_plan_text(text),
                    max_subtasks=self.max_subtasks,
                    labels=labels,
                    require_grounded=self.require_grounded,
                )
            except PlanValidationError as exc:
                feedback = str(exc)
                problems.append(f"attempt {attempt + 1}: {exc}")
            except ChatHTTPError as exc:
                if exc.status in (400, 422) and self._format_index < len(FORMATS) - 1:
                    log.info("%s: %s refused (%s); falling back", self.name, kind, exc.status)
                    problems.append(f"{kind} response format refused (HTTP {exc.status})")
                    self._format_index += 1
                    continue  # a different request, not a retry
                if exc.status in (401, 403, 404):
                    raise PlannerUnavailable(f"{self.name}: {exc}") from None
                problems.append(f"attempt {attempt + 1}: HTTP {exc.status}")
                self._pause(attempt)
            except (ChatTimeout, ChatProtocolError) as exc:
                problems.append(f"attempt {attempt + 1}: {exc}")
                self._pause(attempt)
            attempt += 1
        raise PlannerError(
            f"{self.name}: no valid plan for {instruction!r} after {attempts} attempts: "
            + "; ".join(problems)
        )

    def _pause(self, attempt: int) -> None:
        self.sleep(self.retry_backoff_s * (2**attempt))

    def close(self) -> None:
        return None
