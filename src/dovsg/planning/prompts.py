"""The system prompt and few-shot examples of the model back ends (the paper's style).

The examples follow the DovSG conventions: names copied from the instruction, a location
phrase is object2 of the first Go to, "bring/give me X" ends with Go to(back, null) and no
Place. Beyond the paper, the labels present in the memory are listed when a memory is given.
"""

from __future__ import annotations

import json
from collections.abc import Sequence

SYSTEM_PROMPT = """\
You are a task planner for a mobile robot with one gripper. Break the instruction (usually two \
tasks in one sentence) into a sequence of subtasks. Each subtask has an action and two objects.

Actions:
1. "Go to": navigate to object1. object2 is where object1 is (on, in or near it) when the \
instruction says so, otherwise null. "back" as object1 means return to the person.
2. "Pick up": grasp object1. object2 is null.
3. "Place": put object1 (the object in the gripper) in or on object2.

Rules:
- Copy object names from the instruction at the same level of detail, without "the" or "a" \
(for example "red pepper", "green container", "top of the shelf"). Do not invent objects.
- Moving X to Y is: Go to(X, where X is or null), Pick up(X), Go to(Y, null), Place(X, Y).
- Bringing or giving X to the person is: Go to(X, where X is or null), Pick up(X), \
Go to(back, null), with no Place.
- Going to X alone is a single Go to(X, null).
- Answer with one JSON object {"subtasks": [...]} and nothing else."""

FEW_SHOT: tuple[tuple[str, list[tuple[str, str, str | None]]], ...] = (
    (
        "Please move the pen on the cabinet into the green container and then give me the keys.",
        [
            ("Go to", "pen", "cabinet"),
            ("Pick up", "pen", None),
            ("Go to", "green container", None),
            ("Place", "pen", "green container"),
            ("Go to", "keys", None),
            ("Pick up", "keys", None),
            ("Go to", "back", None),
        ],
    ),
    (
        "Take the phone from the nightstand and put it on the bed, then go to the kitchen.",
        [
            ("Go to", "phone", "nightstand"),
            ("Pick up", "phone", None),
            ("Go to", "bed", None),
            ("Place", "phone", "bed"),
            ("Go to", "kitchen", None),
        ],
    ),
    (
        "Bring me the cup from the counter and then the book.",
        [
            ("Go to", "cup", "counter"),
            ("Pick up", "cup", None),
            ("Go to", "back", None),
            ("Go to", "book", None),
            ("Pick up", "book", None),
            ("Go to", "back", None),
        ],
    ),
)


def plan_json(steps: Sequence[tuple[str, str, str | None]]) -> str:
    """A compact plan JSON (short replies are faster on a CPU)."""
    subtasks = [{"action": a, "object1": o1, "object2": o2} for a, o1, o2 in steps]
    return json.dumps({"subtasks": subtasks}, separators=(",", ":"))


def user_message(instruction: str, labels: Sequence[str] = ()) -> str:
    text = f"Instruction: {instruction.strip()}"
    if labels:
        text += (
            "\nObjects in the robot's memory: " + ", ".join(labels) + "."
            "\nPrefer these names when the instruction means one of them."
        )
    return text


def build_messages(
    instruction: str, labels: Sequence[str] = (), *, feedback: str | None = None
) -> list[dict[str, str]]:
    """Chat messages: system prompt, few-shot pairs, the instruction (and, on a retry, why the
    previous reply was rejected)."""
    messages = [{"role": "system", "content": SYSTEM_PROMPT}]
    for example, steps in FEW_SHOT:
        messages.append({"role": "user", "content": user_message(example)})
        messages.append({"role": "assistant", "content": plan_json(steps)})
    content = user_message(instruction, labels)
    if feedback:
        content += f"\nYour previous answer was rejected: {feedback}. Answer again."
    messages.append({"role": "user", "content": content})
    return messages
