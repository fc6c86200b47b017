from __future__ import annotations

import json

from dovsg.config import Config
from dovsg.demo import run_demo


def test_demo_writes_report_and_run_record(tmp_path):
    path, _ = run_demo(Config(), tmp_path / "runs", frames=4)
    assert (path / "report.md").read_text().startswith("# dovsg demo")
    doc = json.loads((path / "report.json").read_text())
    assert doc["scan"]["frames"] == 4 and doc["scan"]["format"] == "native"
    assert doc["scan"]["has_poses"] is True
    run = json.loads((path / "run.json").read_text())
    assert run["status"] == "ok"
    assert set(run["timings_s"]) == {"generate_scan", "info"}
    assert {"cores", "load_avg", "python", "dovsg_version", "git"} <= set(run["machine"])
    cfg = json.loads((path / "config.json").read_text())
    assert cfg == Config().to_dict()
