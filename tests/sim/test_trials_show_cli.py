from __future__ import annotations

import json
import shutil

import numpy as np
from PIL import Image

from dovsg.cli import main
from dovsg.sim.robot import load_robot
from dovsg.sim.show import show_run
from dovsg.sim.trials import generate_trials


def test_provisional_robot_description_loads():
    robot = load_robot()
    assert robot.base_radius_m > 0 and robot.camera.width == 640
    assert len(robot.observation_poses) >= 2
    for m in robot.observation_poses.values():
        assert m[2, 3] > 0.5  # the camera is above the base


def test_a_trial_has_two_tasks_a_plan_and_an_observable_change(kitchen_run, sim_cfg, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(kitchen_run, run)
    (path,) = generate_trials(run, "minor", 1, 0, sim_cfg)
    trial = json.loads(path.read_text())
    assert trial["level"] == "minor" and len(trial["tasks"]) == 2
    steps = trial["plan"]["subtasks"]
    assert [s["action"] for s in steps] == ["Go to", "Pick up", "Go to", "Place"] * 2
    change = json.loads((path.parent / "change" / "change.json").read_text())
    assert trial["modified_object"] in {c["object"] for c in change}
    assert trial["tasks"][1]["object"] == trial["modified_object"]
    assert trial["observable_from"]["pixels"] > 0
    assert {s["task"] for s in trial["success"]} == {1, 2}


def test_show_writes_a_top_view_png(kitchen_run, tmp_path):
    out = show_run(kitchen_run, tmp_path / "show.png")
    with Image.open(out) as im:
        assert im.size[0] > 600 and im.size[1] > 600
        assert len(np.unique(np.asarray(im.convert("L")))) > 50  # a picture, not a blank page


def test_cli_scan_and_errors(tmp_path, capsys):
    out = tmp_path / "cli-run"
    argv = ["sim", "scan", "--room", "bedroom", "--seed", "1", "--out", str(out), "--frames", "2"]
    rc = main([*argv, "--width", "64", "--height", "48", "--json"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["room"] == "bedroom" and doc["frames"] == 2 and (out / "scan.json").is_file()
    assert main(["sim", "scan", "--room", "garage", "--out", str(tmp_path / "x")]) == 2
    assert main(["sim", "change", str(tmp_path), "--level", "minor"]) == 2


def test_bench_sim_writes_the_issue_keys(tmp_path, capsys):
    out = tmp_path / "sim.json"
    assert main(["bench", "sim", "--json", str(out), "--frames", "1", "--room", "office"]) == 0
    doc = json.loads(capsys.readouterr().out)
    for key in ("fps_320x240", "fps_640x480", "room_seconds"):
        assert doc[key] > 0
    assert doc["machine"]["cores"] >= 1 and "sim" in doc["config"]
    assert out.is_file() and out.with_suffix(".md").is_file()


def test_unreadable_worlds_are_reported_with_the_file(tmp_path):
    import pytest

    from dovsg.sim.scan import load_world
    from dovsg.sim.spec import SimError, WorldSpec

    bad = tmp_path / "world.json"
    bad.write_text("{not json")
    with pytest.raises(SimError, match=r"world\.json"):
        load_world(bad)
    bad.write_text(json.dumps({"schema": "something.else"}))
    with pytest.raises(SimError, match="not a simulator world"):
        load_world(bad)
    with pytest.raises(SimError, match="invalid world"):
        WorldSpec.from_dict({"schema": "dovsg.sim_world", "version": 1, "room": {}})
