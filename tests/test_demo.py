from __future__ import annotations

import json

import numpy as np
import pytest

from dovsg.config import Config
from dovsg.demo import STAGES, DemoOptions, run_demo


class Recorder:
    def __init__(self) -> None:
        self.events: list[tuple[str, int, int]] = []

    def begin(self, index: int, total: int, text: str) -> None:
        self.events.append(("begin", index, total))

    def end(self, index: int, total: int, text: str, seconds: float, ok: bool) -> None:
        self.events.append(("end", index, total))


@pytest.mark.slow
def test_demo_end_to_end_on_a_small_room(tmp_path):
    # the plain trial draw (the executable one finds no trial on a map this sparse) and no
    # executor: the fallback path of the demo
    opts = DemoOptions(
        frames=24,
        width=320,
        height=240,
        keyframe_stride=2,
        execute=False,
        trial_draws=1,
        executable_trial=False,
    )
    listener = Recorder()
    path, report = run_demo(Config(), tmp_path / "runs", opts, listener)
    # progress: every stage began and ended, in order
    assert listener.events == [
        (kind, i, len(STAGES)) for i in range(1, len(STAGES) + 1) for kind in ("begin", "end")
    ]
    doc = json.loads((path / "report.json").read_text())
    assert doc == json.loads(json.dumps(report))
    assert doc["schema"] == "dovsg.run_report"
    md = (path / "report.md").read_text()
    assert md.startswith(f"# dovsg run {doc['run_id']}")
    # the executor was switched off: the task-1 observations updated the memory instead,
    # the tasks are reported as not run and the report says why
    assert doc["execution"]["mode"] == "scripted"
    assert doc["status"] == "partial"
    assert any(f["stage"] == "tasks" for f in doc["failures"])
    assert [t["ok"] for t in doc["tasks"]] == [None, None]
    assert [len(t["subtasks"]) for t in doc["tasks"]] == [4, 4]
    assert doc["instruction"].startswith("Please move the ")
    assert doc["scenario"]["draw"] == 0 and doc["scenario"]["draws"] == 1
    assert set(doc["scenario"]["merit"]) == {
        "labels_in_memory",
        "named_by_class",
        "task1_object_fits",
        "task2_object_fits",
    }
    assert (path / doc["scenario"]["trial"] / "trial.json").is_file()
    # two changes applied before task 1: the positional move, then the second one
    levels = [a["level"] for a in doc["changes"]["applied"]]
    assert levels[0] == "positional" and len(levels) == 2
    # memory: version 1 from the scan, version 2 from the update
    versions = [v["version"] for v in doc["memory"]["versions"]]
    assert versions == [1, 2]
    assert doc["memory"]["versions"][0]["objects"] == doc["mapping"]["objects"] >= 5
    score = doc["changes"]["score"]
    assert len(score["truth"]) == 2
    assert len(score["detected"]) + len(score["missed"]) == 2
    assert all(d["version"] == 2 for d in doc["changes"]["detected"])
    # pictures and the recording exist and are what they claim
    assert set(doc["pictures"]) == {"top_view", "changes", "graph_before", "graph_after"}
    for name in doc["pictures"].values():
        assert (path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rrd = (path / doc["recording"]).read_bytes()
    assert rrd[:4] == b"RRF2" and b"world/objects/" in rrd and b"world/robot/stops" in rrd
    run = json.loads((path / "run.json").read_text())
    assert run["status"] == "partial"
    assert set(STAGES) <= set(run["timings_s"])
    assert {"cores", "load_avg", "python", "dovsg_version", "git"} <= set(doc["machine"])
    cfg = json.loads((path / "config.json").read_text())
    assert cfg["robot"]["observation_width"] == 320 and cfg["robot"]["observation_height"] == 240
    assert {k: v for k, v in cfg.items() if k != "robot"} == {
        k: v for k, v in Config().to_dict().items() if k != "robot"
    }


@pytest.mark.slow
def test_the_default_demo_completes_its_instruction(tmp_path):
    """`dovsg demo` as the README runs it (the embedded kitchen, the executable trial, the
    executor with memory updates), judged by the simulator's success criteria."""
    path, doc = run_demo(Config(), tmp_path / "runs", DemoOptions(recording=False))
    assert doc["scenario"]["executable"] and doc["scenario"]["merit"] == {
        "labels_in_memory": True,
        "named_by_class": True,
        "task1_object_fits": True,
        "task2_object_fits": True,
    }
    assert doc["execution"]["mode"] == "executor" and doc["execution"]["error"] is None
    episode = json.loads((path / "episode.json").read_text())
    assert episode["subtasks_planned"] == 8
    # both tasks done: every subtask ran and the criteria found both objects resting on
    # their destinations
    assert [t["ok"] for t in doc["tasks"]] == [True, True], report_text(path)
    assert all(s["ok"] for t in doc["tasks"] for s in t["subtasks"])
    assert [c["ok"] for c in episode["criteria"]] == [True, True]
    assert doc["status"] == "ok" and doc["failures"] == []
    # the positional move was detected by a memory update during task 1 (before task 2
    # looked for the object)
    score = doc["changes"]["score"]
    truth = doc["changes"]["applied"][0]
    assert [truth["object"], "moved"] in score["detected"]
    assert len(doc["memory"]["versions"]) >= 5  # every arrival, pick and place observed
    # the robot's path and stops are in the top view's data; its own pick is not a change
    assert doc["execution"]["path_points"] > 10
    picked = {r["object"] for r in doc["changes"]["detected"] if r.get("by_robot")}
    assert all(f["object"] not in picked for f in score["false"])
    md = (path / "report.md").read_text()
    assert "**Status: ok.** 2 of 2 tasks succeeded" in md


def report_text(path) -> str:
    return (path / "report.md").read_text()[:3000]


def test_names_by_class_tells_colour_qualified_names():
    from dovsg.demo.scenario import names_by_class

    def trial(*pairs):
        return {
            "tasks": [
                {"object_label": label, "instruction": f"Move the {name} to the shelf."}
                for label, name in pairs
            ]
        }

    assert names_by_class(trial(("cup", "cup"), ("apple", "apple")))
    assert not names_by_class(trial(("cup", "cup"), ("pepper", "green pepper")))


def _two_rooms():
    """A 2 m x 1 m grid (5 cm cells): room A (x < 0.95 m), a wall, room B (x > 1.05 m); the
    cells next to the wall are free but not turn-safe."""
    from dovsg.navigation.grid import OccupancyGrid, RobotMasks

    blocked = np.zeros((20, 40), dtype=bool)
    blocked[:, 19:21] = True
    grid = OccupancyGrid(np.zeros(2), 0.05, blocked, ~blocked)
    free = ~blocked
    turn = free.copy()
    turn[:, 17:23] = False
    return RobotMasks(grid, free, turn)


def test_reaching_starts_moves_the_start_into_the_targets_component():
    from dovsg.demo.start import goal_components, reaching_starts

    masks = _two_rooms()
    in_b = np.array([[1.6, 0.5, 0.9], [1.7, 0.6, 0.9]])
    also_b = np.array([[1.9, 0.1]])
    in_a = np.array([[0.2, 0.5]])
    assert len(goal_components(masks, in_b, 0.3)) == 1
    assert goal_components(masks, in_a, 0.3) != goal_components(masks, in_b, 0.3)
    # from room A: the starts are in room B, nearest to the preferred place first
    starts = reaching_starts(masks, [in_b, also_b], (0.5, 0.5), 0.3)
    assert len(starts) == 20 and np.all(starts[:, 0] > 1.05)
    d = np.linalg.norm(starts - [0.5, 0.5], axis=1)
    assert np.all(np.diff(d) >= -1e-9)
    assert masks.turn_free[tuple(masks.grid.cell_of(starts[0]))]
    # a preferred start that already reaches everything is kept, first
    ok = reaching_starts(masks, [in_b, also_b], (1.52, 0.52), 0.3)
    assert np.allclose(ok[0], (1.52, 0.52))
    # targets in both rooms: no single start serves them
    assert len(reaching_starts(masks, [in_a, in_b], (0.5, 0.5), 0.3)) == 0
    # a goal must be turn-safe and within the distance: none lies 0.1 m from the wall
    assert not goal_components(masks, np.array([[1.0, 0.5]]), 0.1)
