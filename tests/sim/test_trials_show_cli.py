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
