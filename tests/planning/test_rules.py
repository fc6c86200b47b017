from __future__ import annotations

import json
from importlib import resources

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dovsg.planning.errors import InstructionParseError
from dovsg.planning.plan import Plan, plans_match, validate_plan
from dovsg.planning.rules import RulesPlanner, decompose, split_clauses, strip_fillers, tokenize


def steps(plan: Plan) -> list[tuple[str, str, str | None]]:
    return [(s.action, s.object1, s.object2) for s in plan.subtasks]


def move(x: str, y: str, src: str | None = None) -> list[tuple[str, str, str | None]]:
    return [("Go to", x, src), ("Pick up", x, None), ("Go to", y, None), ("Place", x, y)]


def bring(x: str, src: str | None = None) -> list[tuple[str, str, str | None]]:
    return [("Go to", x, src), ("Pick up", x, None), ("Go to", "back", None)]


# The conventions of the paper, as written in the issue.
def test_source_phrase_is_object2_of_the_first_go_to():
    plan = decompose("Move the pen on the cabinet into the green container.")
    assert steps(plan) == move("pen", "green container", "cabinet")


def test_bring_me_ends_with_go_to_back_and_no_place():
    assert steps(decompose("Give me the keys.")) == bring("keys")
    assert steps(decompose("Bring me the cup from the counter")) == bring("cup", "counter")


def test_go_to_alone_is_one_subtask():
    assert steps(decompose("Go to the kitchen.")) == [("Go to", "kitchen", None)]


def test_names_are_copied_without_added_detail():
    plan = decompose("Move the book from the top of the shelf to the desk.")
    assert steps(plan) == move("book", "desk", "top of the shelf")
    plan = decompose("put the red pepper on the plate")
    assert steps(plan) == move("red pepper", "plate")


def test_elided_verb_repeats_the_frame():
    plan = decompose("bring me the charger and then the headphones")
    assert steps(plan) == bring("charger") + bring("headphones")
    plan = decompose("Move the apple to the table and the pear to the shelf.")
    assert steps(plan) == move("apple", "table") + move("pear", "shelf")


def test_pronouns_refer_to_the_last_object():
    plan = decompose("Take the phone from the nightstand and put it on the bed.")
    assert steps(plan) == move("phone", "bed", "nightstand")
    plan = decompose("Pick up the cup and the plate and put them in the sink.")
    assert steps(plan) == move("cup", "sink") + move("plate", "sink")


@pytest.mark.parametrize(
    "text",
    [
        "First put the book on the desk, then bring me the keys.",
        "Put the book on the desk and afterwards bring me the keys.",
        "Put the book on the desk. After that, give me the keys!",
        "Bring me the keys, but first put the book on the desk.",
        "Before you bring me the keys, put the book on the desk.",
        "Bring me the keys after you put the book on the desk.",
        "Could you please put the book on the desk and then hand me the keys?",
        "would you mind putting the book on the desk, then fetching my keys",
    ],
)
def test_connectors_politeness_and_order(text):
    assert steps(decompose(text)) == move("book", "desk") + bring("keys")


def test_fillers_and_clauses():
    tokens = strip_fillers(tokenize("Could you please grab the cup, thanks!"))
    assert tokens == ["grab", "the", "cup", ",", "!"]
    assert split_clauses(tokenize("put it next to the lamp then go")) == [
        ["put", "it", "next", "to", "the", "lamp"],
        ["go"],
    ]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("The weather is nice.", "no action verb"),
        ("Put it on the table.", "refer to"),
        ("Put the cup down.", "where should 'cup' go"),
        ("", "no action"),
    ],
)
def test_unreadable_instructions_raise(text, message):
    with pytest.raises(InstructionParseError, match=message):
        decompose(text)


def test_shipped_instruction_set_is_solved():
    text = resources.files("dovsg.planning").joinpath("data/instructions.jsonl").read_text()
    records = [json.loads(line) for line in text.splitlines() if line.strip()]
    assert len(records) >= 60
    assert len({r["instruction"] for r in records}) == len(records)
    planner = RulesPlanner()
    missed = [
        r["instruction"]
        for r in records
        if not plans_match(planner.plan(r["instruction"]), validate_plan(r["plan"]))
    ]
    assert missed == []


# Unseen phrasings built from parts: new nouns, politeness, connectors, verbs.
NOUNS = st.sampled_from(
    ["mug", "red pepper", "toy robot", "blue notebook", "coffee cup", "stapler", "pear",
     "tv remote", "wooden spoon", "yellow sponge"]
)  # fmt: skip
PLACES = st.sampled_from(
    ["table", "kitchen counter", "shelf", "sofa", "green basket", "desk", "windowsill", "bed"]
)
POLITE = st.sampled_from(["", "Please ", "Could you ", "Can you please ", "Kindly ", "Robot, "])
JOIN = st.sampled_from([" and then ", ", then ", ". Afterwards ", " and after that ", ", and "])
MOVE_VERB = st.sampled_from(["move", "put", "place", "take", "carry", "bring"])
BRING_VERB = st.sampled_from(["bring me", "give me", "hand me", "fetch me", "get me", "grab me"])


@settings(max_examples=60, deadline=None)
@given(POLITE, MOVE_VERB, NOUNS, PLACES, PLACES, JOIN, BRING_VERB, NOUNS, st.booleans())
def test_generated_two_task_instructions(polite, verb, x, src, dest, join, bring_verb, y, srcd):
    if src == dest:
        dest = "floor"
    source = f" from the {src}" if srcd else ""
    prep = "to" if verb in {"take", "carry", "bring"} else "onto"
    text = f"{polite}{verb} the {x}{source} {prep} the {dest}{join}{bring_verb} the {y}."
    plan = decompose(text)
    assert steps(plan) == move(x, dest, src if srcd else None) + bring(y)


def test_deterministic():
    text = "grab the remote from the sofa and hand it to me, then go to the kitchen"
    assert decompose(text) == decompose(text)
    assert steps(decompose(text)) == [*bring("remote", "sofa"), ("Go to", "kitchen", None)]


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("Please bring me the yellow towel hanging on the door.", bring("yellow towel", "door")),
        ("Move the cup, which is on the table, to the sink.", move("cup", "sink", "table")),
        ("Could you move the lamp off the desk and onto the floor?", move("lamp", "floor", "desk")),
        (
            "Take the mug to the kitchen and put it in the sink.",
            [("Go to", "mug", None), ("Pick up", "mug", None), ("Go to", "sink", "kitchen"),
             ("Place", "mug", "sink")],
        ),
        (
            "Would you fetch my reading glasses? They are on the nightstand.",
            bring("reading glasses", "nightstand"),
        ),
        (
            "Go to the fridge and get me a beer from it.",
            [("Go to", "fridge", None), *bring("beer", "fridge")],
        ),
    ],
)  # fmt: skip
def test_participles_relatives_continuations_and_stops(text, expected):
    assert steps(decompose(text)) == expected
