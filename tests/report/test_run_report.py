from __future__ import annotations

import json

import pytest

from dovsg.report import (
    check_report,
    detected_changes,
    overall_status,
    report_markdown,
    task_outcomes,
    write_report,
)

TASKS = [
    {"instruction": "Move the cup to the shelf.", "object": "body:3", "destination": "body:7"},
    {"instruction": "Move the apple to the table.", "object": "body:4", "destination": "body:5"},
]
PLAN = [
    {"action": a, "object1": o1, "object2": o2}
    for a, o1, o2 in [
        ("Go to", "cup", None),
        ("Pick up", "cup", None),
        ("Go to", "shelf", None),
        ("Place", "cup", "shelf"),
        ("Go to", "apple", None),
        ("Pick up", "apple", None),
        ("Go to", "table", None),
        ("Place", "apple", "table"),
    ]
]


def _episode(n_ok: int, fail_reason: str = "no path: blocked") -> dict:
    subs = [{**PLAN[k], "ok": True, "attempts": [{"ok": True, "reason": ""}]} for k in range(n_ok)]
    if n_ok < len(PLAN):
        subs.append(
            {**PLAN[n_ok], "ok": False, "attempts": [{"ok": False, "reason": fail_reason}] * 2}
        )
    return {"ok": n_ok == len(PLAN), "subtasks": subs, "observations": n_ok}


def test_task_outcomes_split_the_plan_and_the_log():
    tasks = task_outcomes(TASKS, PLAN, _episode(5))
    assert [t["task"] for t in tasks] == [1, 2]
    assert [len(t["subtasks"]) for t in tasks] == [4, 4]
    assert tasks[0]["ok"] is True
    assert tasks[1]["ok"] is False
    second = tasks[1]["subtasks"]
    assert [s["ok"] for s in second] == [True, False, None, None]
    assert second[1]["attempts"] == 2 and second[1]["reason"] == "no path: blocked"
    assert second[1]["reasons"] == ["no path: blocked"] * 2
    assert second[2]["attempts"] == 0 and second[2]["reason"] == ""


def test_task_outcomes_without_a_log_are_unknown_and_verdicts_win():
    assert [t["ok"] for t in task_outcomes(TASKS, PLAN, None)] == [None, None]
    got = task_outcomes(TASKS, PLAN, _episode(8), verdicts=[True, False])
    assert [t["ok"] for t in got] == [True, False]  # the criteria overrule the log
    assert task_outcomes([], PLAN, None) == []


def test_detected_changes_and_status():
    moved = {
        "object": "o3",
        "label": "cup",
        "kind": "moved",
        "old_centroid": [0.1234, 0.5, 0.8],
        "new_centroid": [1.0, -2.0, 0.75],
    }
    reports = [None, {"version_to": 2, "changes": [moved]}, {"version_to": 3, "changes": []}]
    det = detected_changes(reports)
    assert det == [
        {
            "version": 2,
            "object": "o3",
            "label": "cup",
            "kind": "moved",
            "old_parent": None,
            "new_parent": None,
            "old_xyz": [0.123, 0.5, 0.8],
            "new_xyz": [1.0, -2.0, 0.75],
        }
    ]
    ok_tasks = task_outcomes(TASKS, PLAN, _episode(8))
    assert overall_status(ok_tasks, []) == "ok"
    assert overall_status(ok_tasks, [{"stage": "recording", "message": "x"}]) == "partial"
    assert overall_status(task_outcomes(TASKS, PLAN, _episode(2)), []) == "partial"
    assert overall_status([], []) == "partial"
    assert overall_status(ok_tasks, [{"stage": "scan", "message": "x", "fatal": True}]) == "failed"


def _doc(**over) -> dict:
    doc = {
        "run_id": "r1",
        "status": "partial",
        "summary": "1 of 2 tasks succeeded.",
        "instruction": "Please move the cup to the shelf, then move the apple to the table.",
        "tasks": task_outcomes(TASKS, PLAN, _episode(5)),
        "execution": {"mode": "executor", "note": "ran"},
        "changes": {
            "applied": [
                {
                    "object": "body:4",
                    "label": "apple",
                    "kind": "moved",
                    "level": "positional",
                    "old_parent": "body:5",
                    "new_parent": "body:9",
                    "old_parent_label": "shelf",
                    "old_xyz": [1.0, 2.0, 0.5],
                    "new_xyz": [-1.25, 0.0, 0.8],
                }
            ],
            "detected": detected_changes(
                [
                    {
                        "version_to": 2,
                        "changes": [{"object": "o3", "label": "apple", "kind": "moved"}],
                    }
                ]
            ),
            "score": {
                "truth": [["body:4", "moved"]],
                "detected": [["body:4", "moved"]],
                "missed": [],
                "false": [],
            },
        },
        "memory": {
            "path": "m",
            "versions": [
                {"version": 1, "objects": 30, "edges": 30, "changes": 0, "message": "initial"},
                {"version": 2, "objects": 31, "edges": 31, "changes": 1, "message": "update"},
            ],
        },
        "pictures": {"top_view": "top_view.png", "graph_before": "g1.png", "graph_after": "g2.png"},
        "recording": "recording.rrd",
        "failures": [],
        "timings_s": {"scan": 10.0, "memory": 20.5},
        "machine": {"cores": 2, "load_avg": [1.0, 2.0, 3.0], "git": "abc"},
    }
    doc.update(over)
    return doc


def test_markdown_names_tasks_changes_versions_and_outputs():
    sc = {
        "trial": "sim/trials/demo-draw-2",
        "draw": 2,
        "draws": 4,
        "merit": {"labels_in_memory": True, "task2_object_fits": False},
    }
    md = report_markdown(_doc(scenario=sc))
    assert "Trial `sim/trials/demo-draw-2` (draw 2 of 4; falls short of: task2 object fits)." in md
    ex = {"trial": "sim/demo-trials/positional-1", "draw": 1, "executable": True}
    ex |= {"attempts": 25, "start": [1.575, -0.975, 1.29], "merit": {"labels_in_memory": True}}
    text = report_markdown(_doc(scenario=ex))
    assert (
        "Trial `sim/demo-trials/positional-1` (the executable draw's trial 1 of the seed, "
        "found in 25 draw attempts, the robot starting at (1.57, -0.97))." in text
    )
    assert md.startswith("# dovsg run r1")
    assert "**Status: partial.**" in md
    assert "| **2: Move the apple to the table.** | | **no** | | |" in md
    assert "| | Pick up apple | **no** | 2 | no path: blocked |" in md
    row = "| apple (body:4) | moved | positional | shelf (body:5) at (1.00, 2.00, 0.50) "
    assert row + "| body:9 at (-1.25, 0.00, 0.80) |" in md
    assert "| apple (o3) | moved | 2 | - | - |" in md  # no parent, no position: a dash
    assert "by the robot" not in md
    assert "Detected 1 of 1 applied changes; missed: none; false: none." in md
    assert "| 2 | 31 | 31 | 1 | update |" in md
    assert "![top view](top_view.png)" in md and "![graph after](g2.png)" in md
    assert "rerun recording.rrd" in md
    assert "| total | 30.5 |" in md and "load 1.0/2.0/3.0" in md


def test_write_report_round_trips_and_checks(tmp_path):
    doc = _doc(failures=[{"stage": "tasks", "message": "executor not run"}])
    js, md = write_report(tmp_path, doc)
    assert json.loads(js.read_text()) == doc
    assert "## What failed" in md.read_text() and "executor not run" in md.read_text()
    with pytest.raises(ValueError, match="status"):
        check_report(_doc(status="fine"))
    with pytest.raises(ValueError, match="lacks"):
        check_report({"run_id": "x"})
    all_ok = task_outcomes(TASKS, PLAN, _episode(8))
    with pytest.raises(ValueError, match="must say what failed"):
        check_report(_doc(tasks=all_ok, failures=[]))


def test_markdown_numbers_different_reasons_of_the_tries():
    doc = {
        "run_id": "r2",
        "status": "partial",
        "tasks": [
            {
                "task": 1,
                "instruction": "Move the can.",
                "ok": False,
                "subtasks": [
                    {
                        "action": "Go to",
                        "object1": "can",
                        "ok": False,
                        "attempts": 2,
                        "reason": "not found: best match keys",
                        "reasons": ["no path: blocked", "not found: best match keys"],
                    }
                ],
            }
        ],
    }
    text = report_markdown(doc)
    assert "| 2 | 1: no path: blocked; 2: not found: best match keys |" in text


def test_markdown_lists_the_robots_own_changes_apart():
    own = {"version": 4, "object": "o7", "label": "can", "kind": "removed", "by_robot": True}
    doc = _doc()
    doc["changes"]["detected"] = [*doc["changes"]["detected"], own]
    md = report_markdown(doc)
    assert "| can (o7) | removed (by the robot) | 4 | - | - |" in md
    assert "listed, not scored" in md
