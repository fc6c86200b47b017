from __future__ import annotations

import json

import pytest

from dovsg.cli import main
from dovsg.io import open_dataset


def run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_check_shipped_and_bad_descriptions(capsys, tmp_path):
    rc, out, _ = run(capsys, "robot", "check", "--json")
    assert rc == 0
    doc = json.loads(out)
    assert doc["name"] == "sim-xarm6-mobile" and len(doc["observation_poses"]) == 9
    assert doc["camera_mount"] == "wrist" and doc["simulated"] is True
    bad = tmp_path / "bad.yaml"
    bad.write_text("schema: dovsg.robot\nversion: 1\nname: x\n")
    rc, out, err = run(capsys, "robot", "check", str(bad), "--json")
    assert rc == 2 and out == ""
    assert "bad.yaml" in err and "Traceback" not in err


def test_demo_moves_the_mug_and_writes_observations(capsys, tmp_path):
    pytest.importorskip("pybullet")
    out_dir = tmp_path / "demo"
    rc, out, _ = run(
        capsys, "robot", "demo", "--out", str(out_dir), "--width", "80", "--height", "60", "--json"
    )
    assert rc == 0
    doc = json.loads(out)
    assert doc["ok"] and all(s["ok"] for s in doc["steps"])
    assert 0.0 < doc["odometry_error_m"] < 0.2
    assert json.loads((out_dir / "report.json").read_text()) == doc
    for folder in doc["observations"]:
        ds = open_dataset(folder)
        assert len(ds) == 9 and ds.frame(0).robot_mask is not None
    rc, _, err = run(capsys, "robot", "demo", "--out", str(out_dir))
    assert rc == 2 and "already holds a demo" in err
