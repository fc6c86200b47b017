"""Plan types, the plan JSON contract (formats.md) and its validation.

A plan is a list of subtasks ``{"action": "Go to"|"Pick up"|"Place", "object1": str,
"object2": str|null}``. Every back end's output goes through :func:`validate_plan`, so a plan
that reaches the executor is well formed: known actions, non-empty names, a Place that names
the object in the gripper, a Pick up with an empty gripper (the robot has one hand).
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from dovsg.planning.errors import PlanValidationError

GO_TO = "Go to"
PICK_UP = "Pick up"
PLACE = "Place"
ACTIONS: tuple[str, ...] = (GO_TO, PICK_UP, PLACE)
# "Go to (back, null)" returns to the start pose (the person who gave the instruction).
BACK = "back"

ARTICLES = frozenset({"the", "a", "an"})

# Accepted spellings of the three actions ("go_to", "PickUp", "pick-up" ...).
_ACTION_KEYS = {re.sub(r"[^a-z]", "", a.lower()): a for a in ACTIONS}


@dataclass(frozen=True)
class Subtask:
    action: str
    object1: str
    object2: str | None = None

    def to_dict(self) -> dict[str, str | None]:
        return {"action": self.action, "object1": self.object1, "object2": self.object2}


@dataclass(frozen=True)
class Plan:
    subtasks: tuple[Subtask, ...]

    def to_dict(self) -> dict[str, Any]:
        return {"subtasks": [s.to_dict() for s in self.subtasks]}

    def __len__(self) -> int:
        return len(self.subtasks)


def plan_json_schema(max_subtasks: int) -> dict[str, Any]:
    """The JSON schema of a plan, for servers that constrain output (response_format)."""
    return {
        "type": "object",
        "properties": {
            "subtasks": {
                "type": "array",
                "minItems": 1,
                "maxItems": max_subtasks,
                "items": {
                    "type": "object",
                    "properties": {
                        "action": {"type": "string", "enum": list(ACTIONS)},
                        "object1": {"type": "string", "minLength": 1},
                        "object2": {"type": ["string", "null"]},
                    },
                    "required": ["action", "object1", "object2"],
                    "additionalProperties": False,
                },
            }
        },
        "required": ["subtasks"],
        "additionalProperties": False,
    }


def parse_plan_text(text: str) -> Any:
    """JSON from a model reply; tolerates Markdown fences and prose around one object."""
    stripped = text.strip()
    fenced = re.search(r"```(?:json)?\s*(.*?)```", stripped, flags=re.DOTALL)
    if fenced:
        stripped = fenced.group(1).strip()
    try:
        return json.loads(stripped)
    except json.JSONDecodeError:
        pass
    start, end = stripped.find("{"), stripped.rfind("}")
    if 0 <= start < end:
        try:
            return json.loads(stripped[start : end + 1])
        except json.JSONDecodeError:
            pass
    preview = stripped[:120].replace("\n", " ")
    raise PlanValidationError(f"reply is not valid JSON: {preview!r}")


def clean_name(name: str) -> str:
    """Lower-case, single spaces, without leading articles ("The Red pepper" -> "red pepper")."""
    words = name.strip().lower().split()
    while words and words[0] in ARTICLES:
        words = words[1:]
    return " ".join(words)


def comparable_name(name: str | None) -> str | None:
    """A name with every article removed, for exact-match scoring ("top of shelf")."""
    if name is None:
        return None
    words = re.findall(r"[a-z0-9']+", name.lower())
    return " ".join(w for w in words if w not in ARTICLES)


def plan_key(plan: Plan) -> tuple[tuple[str, str | None, str | None], ...]:
    return tuple(
        (s.action, comparable_name(s.object1), comparable_name(s.object2)) for s in plan.subtasks
    )


def plans_match(a: Plan, b: Plan) -> bool:
    """Exact match of two plans, ignoring case, punctuation and articles."""
    return plan_key(a) == plan_key(b)


def _action(raw: Any, where: str) -> str:
    if not isinstance(raw, str):
        raise PlanValidationError(f"{where}: action must be a string, got {raw!r}")
    action = _ACTION_KEYS.get(re.sub(r"[^a-z]", "", raw.lower()))
    if action is None:
        raise PlanValidationError(f"{where}: unknown action {raw!r} (known: {', '.join(ACTIONS)})")
    return action


def _name(raw: Any, where: str, key: str, *, required: bool) -> str | None:
    if raw is None or (isinstance(raw, str) and not raw.strip()):
        if required:
            raise PlanValidationError(f"{where}: missing object name {key!r}")
        return None
    if not isinstance(raw, str):
        raise PlanValidationError(f"{where}: {key} must be a string or null, got {raw!r}")
    name = clean_name(raw)
    if not name:
        if required:
            raise PlanValidationError(f"{where}: {key} {raw!r} is only an article")
        return None
    if name in {"null", "none"}:
        if required:
            raise PlanValidationError(f"{where}: missing object name {key!r} ({raw!r})")
        return None
    return name


def subtasks_from_json(data: Any, *, max_subtasks: int) -> list[Subtask]:
    """The structural checks: a dict with a non-empty ``subtasks`` list of well-formed items."""
    if not isinstance(data, dict):
        raise PlanValidationError(f"plan must be a JSON object, got {type(data).__name__}")
    items = data.get("subtasks")
    if not isinstance(items, list) or not items:
        raise PlanValidationError("plan has no non-empty 'subtasks' list")
    if len(items) > max_subtasks:
        raise PlanValidationError(f"plan has {len(items)} subtasks (at most {max_subtasks})")
    out = []
    for i, item in enumerate(items):
        where = f"subtask {i}"
        if not isinstance(item, dict):
            raise PlanValidationError(f"{where}: must be an object, got {item!r}")
        action = _action(item.get("action"), where)
        object1 = _name(item.get("object1"), where, "object1", required=True)
        object2 = _name(item.get("object2"), where, "object2", required=action == PLACE)
        if action == PICK_UP:
            object2 = None  # the paper's Pick up has one argument
        assert object1 is not None
        out.append(Subtask(action, object1, object2))
    return out


def check_feasible(subtasks: Sequence[Subtask]) -> None:
    """One gripper: Pick up needs an empty hand, Place puts down what is held, and going
    ``back`` hands the held object over."""
    held: str | None = None
    for i, s in enumerate(subtasks):
        where = f"subtask {i} ({s.action} {s.object1})"
        if s.action == PICK_UP:
            if held is not None:
                raise PlanValidationError(f"{where}: the gripper already holds {held!r}")
            if s.object1 == BACK:
                raise PlanValidationError(f"{where}: 'back' is a place, not an object")
            held = s.object1
        elif s.action == PLACE:
            if held is None:
                raise PlanValidationError(f"{where}: nothing is held")
            if comparable_name(s.object1) != comparable_name(held):
                raise PlanValidationError(f"{where}: the gripper holds {held!r}")
            held = None
        elif s.object1 == BACK:
            held = None  # "bring me X" ends with the hand-over at the start pose


def _head(name: str) -> str:
    words = name.split()
    return words[-1] if words else name


def check_grounded(subtasks: Sequence[Subtask], labels: Iterable[str]) -> None:
    """Every name must match a memory label, whole or by its last word ("red mug" ~ "mug")."""
    known = {clean_name(label) for label in labels}
    heads = {_head(k) for k in known}
    for i, s in enumerate(subtasks):
        for name in (s.object1, s.object2):
            if name is None or name == BACK:
                continue
            if name not in known and _head(name) not in heads:
                raise PlanValidationError(f"subtask {i}: {name!r} is not among the memory's labels")


def validate_plan(
    data: Any,
    *,
    max_subtasks: int = 16,
    labels: Iterable[str] | None = None,
    require_grounded: bool = False,
) -> Plan:
    """The normalised :class:`Plan` of a decoded reply; raises PlanValidationError."""
    subtasks = subtasks_from_json(data, max_subtasks=max_subtasks)
    check_feasible(subtasks)
    if require_grounded and labels is not None:
        check_grounded(subtasks, labels)
    return Plan(tuple(subtasks))


def plan_from_subtasks(items: Iterable[Subtask]) -> Plan:
    return Plan(tuple(items))
