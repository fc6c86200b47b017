from __future__ import annotations

import pytest

from dovsg.planning.errors import PlanValidationError
from dovsg.planning.plan import (
    Plan,
    Subtask,
    comparable_name,
    parse_plan_text,
    plan_json_schema,
    plans_match,
    validate_plan,
)


def _doc(*steps):
    return {"subtasks": [{"action": a, "object1": o1, "object2": o2} for a, o1, o2 in steps]}


GOOD = _doc(
    ("Go to", "The pen", "the cabinet"),
    ("Pick up", "pen", None),
    ("Go to", "green container", None),
    ("Place", "pen", "green container"),
)


def test_validate_normalises_names_and_keeps_order():
    plan = validate_plan(GOOD)
    assert plan.subtasks[0] == Subtask("Go to", "pen", "cabinet")
    assert [s.action for s in plan.subtasks] == ["Go to", "Pick up", "Go to", "Place"]
    assert plan.to_dict()["subtasks"][1] == {"action": "Pick up", "object1": "pen", "object2": None}


def test_action_spellings_are_accepted_but_unknown_actions_are_not():
    plan = validate_plan(_doc(("go_to", "kitchen", None), ("PickUp", "cup", None)))
    assert [s.action for s in plan.subtasks] == ["Go to", "Pick up"]
    with pytest.raises(PlanValidationError, match="unknown action 'Search'"):
        validate_plan(_doc(("Search", "cup", None)))


@pytest.mark.parametrize(
    ("doc", "message"),
    [
        ([], "JSON object"),
        ({"steps": []}, "subtasks"),
        ({"subtasks": []}, "subtasks"),
        (_doc(("Go to", "", None)), "missing object name 'object1'"),
        (_doc(("Go to", None, None)), "missing object name 'object1'"),
        ({"subtasks": [{"action": "Go to"}]}, "missing object name"),
        (_doc(("Go to", "cup", None), ("Pick up", "cup", None), ("Place", "cup", None)), "object2"),
        (_doc(("Go to", 3, None)), "must be a string"),
        (_doc(("Place", "cup", "table")), "nothing is held"),
        (_doc(("Pick up", "cup", None), ("Pick up", "plate", None)), "already holds 'cup'"),
        (_doc(("Pick up", "cup", None), ("Place", "plate", "table")), "holds 'cup'"),
        (_doc(("Pick up", "back", None)), "place, not an object"),
    ],
)
def test_invalid_plans_are_rejected(doc, message):
    with pytest.raises(PlanValidationError, match=message):
        validate_plan(doc)


def test_going_back_hands_the_object_over():
    doc = _doc(
        ("Go to", "cup", None), ("Pick up", "cup", None), ("Go to", "back", None),
        ("Go to", "plate", None), ("Pick up", "plate", None),
    )  # fmt: skip
    assert len(validate_plan(doc)) == 5


def test_too_many_subtasks():
    doc = _doc(*[("Go to", f"place {i}", None) for i in range(5)])
    with pytest.raises(PlanValidationError, match="at most 4"):
        validate_plan(doc, max_subtasks=4)


def test_grounding_against_memory_labels():
    doc = _doc(("Go to", "red mug", "table"), ("Pick up", "red mug", None), ("Go to", "back", None))
    assert validate_plan(doc, labels=["mug", "table"], require_grounded=True)
    with pytest.raises(PlanValidationError, match="'spoon' is not among"):
        validate_plan(_doc(("Go to", "spoon", None)), labels=["mug"], require_grounded=True)
    # without the flag, labels only inform
    assert validate_plan(_doc(("Go to", "spoon", None)), labels=["mug"])


def test_parse_plan_text_tolerates_fences_and_prose():
    assert parse_plan_text('```json\n{"subtasks": []}\n```') == {"subtasks": []}
    assert parse_plan_text('Here it is: {"subtasks": [1]} hope it helps') == {"subtasks": [1]}
    with pytest.raises(PlanValidationError, match="not valid JSON"):
        parse_plan_text("Sure! Go to the kitchen.")


def test_exact_match_ignores_articles_and_case():
    a = Plan((Subtask("Go to", "book", "top of the shelf"),))
    b = Plan((Subtask("Go to", "the Book", "top of shelf"),))
    c = Plan((Subtask("Go to", "book", "shelf"),))
    assert plans_match(a, b)
    assert not plans_match(a, c)
    assert comparable_name("A cup of the tea") == "cup of tea"
    assert comparable_name(None) is None


def test_schema_lists_the_three_actions():
    schema = plan_json_schema(8)
    items = schema["properties"]["subtasks"]
    assert items["maxItems"] == 8
    assert items["items"]["properties"]["action"]["enum"] == ["Go to", "Pick up", "Place"]
