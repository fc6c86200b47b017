from __future__ import annotations

import json

from dovsg.config import Config
from dovsg.demo import DemoOptions, run_demo


def test_demo_end_to_end_on_a_small_room(tmp_path):
    opts = DemoOptions(frames=16, width=160, height=120, map_stride=1)
    path, report = run_demo(Config(), tmp_path / "runs", opts)
    md = (path / "report.md").read_text()
    assert md.startswith("# dovsg demo")
    doc = json.loads((path / "report.json").read_text())
    assert doc == json.loads(json.dumps(report))
    assert doc["scan"]["frames"] == 16 and doc["scan"]["format"] == "native"
    assert doc["scan"]["has_poses"] is True
    # the map holds objects, the graph is a tree over them, and the store has version 1
    assert doc["memory"]["version"] == 1
    assert doc["memory"]["objects"] >= 5
    assert doc["graph"]["nodes"] == doc["memory"]["objects"] + 1
    assert sum(doc["graph"]["relations"].values()) == doc["memory"]["objects"]
    assert 0.0 <= doc["quality"]["precision"] <= 1.0 and doc["quality"]["n_instances"] > 0
    for name in doc["pictures"].values():
        assert (path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    run = json.loads((path / "run.json").read_text())
    assert run["status"] == "ok"
    assert {"sim_scan", "map", "memory", "score", "pictures"} <= set(run["timings_s"])
    assert {"cores", "load_avg", "python", "dovsg_version", "git"} <= set(run["machine"])
    assert json.loads((path / "config.json").read_text()) == Config().to_dict()
