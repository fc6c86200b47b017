from __future__ import annotations

import json

from dovsg.config import Config
from dovsg.eval.benchio import bench_document, markdown_table, work_folder, write_bench


def test_work_folder_kept_when_given_and_removed_when_temporary(tmp_path):
    with work_folder(tmp_path / "w", "x-") as w:
        (w / "f").write_text("1")
    assert (tmp_path / "w" / "f").read_text() == "1"
    with work_folder(None, "dovsg-test-") as w:
        assert w.name.startswith("dovsg-test-")
        (w / "f").write_text("1")
    assert not w.exists()


def test_bench_output_has_machine_config_and_markdown(tmp_path):
    doc = bench_document("demo", {"value": 1.5}, Config())
    assert {"cores", "load_avg", "python", "dovsg_version", "git"} <= set(doc["machine"])
    assert doc["config"] == Config().to_dict() and doc["value"] == 1.5
    out, md = write_bench(tmp_path / "r.json", doc, markdown_table(["a", "b"], [[1, None]]))
    assert json.loads(out.read_text())["benchmark"] == "demo"
    text = md.read_text()
    assert "| a | b |" in text and "| 1 | n/a |" in text and "_machine:" in text
