from __future__ import annotations

import json
from collections.abc import Sequence

from dovsg.config import Config
from dovsg.graph import build_graph
from dovsg.graph.layouts import box_voxels
from dovsg.mapping.objects import MapObject
from dovsg.planning.plan import GO_TO, PICK_UP, PLACE, Subtask
from dovsg.robot.executor import Executor, Memory, SubtaskLog
from dovsg.robot.replan import InstructionReplanner, still_to_do
from dovsg.robot.task import episode_text
from tests.robot.test_executor import _memory, _robot
from tests.word_encoder import WordEncoder


def test_still_to_do_drops_the_done_prefix_in_order() -> None:
    a, b, c = Subtask(GO_TO, "apple"), Subtask(PICK_UP, "apple"), Subtask(GO_TO, "basket")
    d = Subtask(PLACE, "apple", "basket")
    assert still_to_do([a, b, c], [a, b, c, d]) == [d]
    assert still_to_do([], [a, b]) == [a, b]
    # a new plan that goes elsewhere first keeps everything from there on
    e = Subtask(GO_TO, "pear")
    assert still_to_do([a], [e, b]) == [e, b]
    assert still_to_do([a, b], [a, b]) == []


def test_replan_runs_a_new_rest_once_and_the_episode_is_done(tmp_path) -> None:
    calls: list[list[Subtask]] = []

    def replan(
        log: Sequence[SubtaskLog], remaining: Sequence[Subtask], memory: Memory
    ) -> list[Subtask] | None:
        calls.append(list(remaining))
        return [Subtask(GO_TO, "apple")]  # the memory now knows the thing as "apple"

    ex = Executor(_robot(), _memory(), WordEncoder(), Config())
    log = ex.run([Subtask(GO_TO, "giraffe")], replan=replan)
    doc = json.loads(json.dumps(ex.episode(), default=str))
    assert [e.ok for e in log] == [False, True]
    assert calls == [[Subtask(GO_TO, "giraffe")]]
    assert doc["ok"] and doc["not_attempted"] == 0
    assert doc["replans"][0]["failed"]["object1"] == "giraffe"
    assert doc["replans"][0]["plan"] == [{"action": GO_TO, "object1": "apple", "object2": None}]


def test_replans_are_bounded_and_a_refusal_stops_the_episode() -> None:
    cfg = Config()
    cfg.executor.max_replans = 1
    calls = 0

    def replan(log, remaining, memory):  # type: ignore[no-untyped-def]
        nonlocal calls
        calls += 1
        return [Subtask(GO_TO, "zebra"), Subtask(GO_TO, "apple")]  # never groundable first

    ex = Executor(_robot(), _memory(), WordEncoder(), cfg)
    ex.run([Subtask(GO_TO, "giraffe"), Subtask(GO_TO, "basket")], replan=replan)
    doc = ex.episode()
    assert calls == 1 and len(doc["replans"]) == 1
    assert not doc["ok"] and doc["not_attempted"] == 1  # "apple" of the re-plan never ran
    ex2 = Executor(_robot(), _memory(), WordEncoder(), cfg)
    ex2.run([Subtask(GO_TO, "giraffe"), Subtask(GO_TO, "basket")], replan=lambda *a: None)
    doc2 = ex2.episode()
    assert not doc2["ok"] and doc2["replans"] == [] and doc2["not_attempted"] == 1


def test_instruction_replanner_uses_the_current_labels_and_skips_a_repeat() -> None:
    cfg = Config()
    cfg.planner.backend = "rules"
    mem = _memory()
    rp = InstructionReplanner("go to the apple and then go to the basket", cfg)
    plan = [Subtask(GO_TO, "apple"), Subtask(GO_TO, "basket")]
    ex = Executor(_robot(), mem, WordEncoder(), cfg)
    first = ex.run_subtask(plan[0])
    assert first.ok
    # the same plan again: nothing new to try
    assert rp([first], plan[1:], mem) is None
    # a memory where the basket is now called "bin": the rules planner still names "basket"
    objs = {o.id: o for o in mem.objects}
    objs["basket"] = MapObject(
        "basket", "bin", box_voxels((-0.9, 1.2, 0.0), (-0.6, 1.5, 0.2), 0.01)
    )
    assert rp([first], plan[1:], Memory(list(objs.values()), build_graph(objs))) is None


def test_episode_text_reports_replans_and_what_was_left() -> None:
    log = {
        "mode": "dovsg",
        "live_grasp": False,
        "subtasks": [
            {
                "action": GO_TO,
                "object1": "giraffe",
                "ok": False,
                "attempts": [{"ok": False, "reason": "not found: giraffe", "detail": {}}],
            },
        ],
        "replans": [{"failed": {"action": GO_TO, "object1": "giraffe"}, "plan": [{}, {}]}],
        "not_attempted": 2,
        "subtasks_done": 0,
        "subtasks_planned": 1,
        "ok": False,
    }
    text = episode_text(log)
    assert "re-planned after Go to giraffe failed: 2 subtask(s) left" in text
    assert "2 later subtask(s) not attempted" in text and "not done" in text
