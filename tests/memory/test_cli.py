from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dovsg.cli import main
from dovsg.graph import build_graph
from dovsg.graph.layouts import kitchen
from dovsg.mapping.objects import MapObject, ObjectMap
from dovsg.memory import save_memory

HASHING = ["--set", "perception.text_encoder=hashing"]


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture
def memory(tmp_path: Path) -> Path:
    root = tmp_path / "room.mem"
    om = ObjectMap()
    for o in kitchen().objects.values():
        om.add(o)
    save_memory(root, om, build_graph(om, version=1), message="initial map")
    om2 = ObjectMap()
    for o in kitchen().objects.values():
        if o.id != "lamp":
            om2.add(o)
    t = np.eye(4)
    t[:3, 3] = [2.0, 0.0, -0.7]  # the mug moves from the table to the floor
    om2.objects["mug"] = MapObject("mug", "mug", om2["mug"].voxels.transformed(t))
    save_memory(root, om2, build_graph(om2, version=2), message="after a change")
    return root


def test_show_tree_and_json(capsys: pytest.CaptureFixture[str], memory: Path) -> None:
    rc, out, _ = run(capsys, "show", str(memory))
    assert rc == 0 and "version 2" in out and "  on     table (table)" in out
    rc, out, _ = run(capsys, "show", str(memory), "--version", "1", "--json")
    doc = json.loads(out)
    assert doc["version"] == 1 and doc["graph"]["schema"] == "dovsg.scene_graph"
    assert any(n["id"] == "lamp" for n in doc["graph"]["nodes"])


def test_history_and_diff(capsys: pytest.CaptureFixture[str], memory: Path) -> None:
    rc, out, _ = run(capsys, "history", str(memory), "--json")
    vs = json.loads(out)["versions"]
    assert [v["version"] for v in vs] == [1, 2] and vs[1]["message"] == "after a change"
    assert vs[1]["counts"]["objects_removed"] == 1 and vs[1]["counts"]["objects_changed"] == 1
    rc, out, _ = run(capsys, "history", str(memory))
    assert rc == 0 and out.count("\n") == 2 and "-1 ~1 objects" in out
    rc, out, _ = run(capsys, "diff", str(memory), "1", "2", "--json")
    d = json.loads(out)
    assert d["objects"]["removed"] == [{"id": "lamp", "label": "lamp"}]
    mug = next(e for e in d["edges"]["changed"] if e["child"] == "mug")
    assert (mug["old_parent"], mug["new_parent"]) == ("table", "floor")
    rc, out, _ = run(capsys, "diff", str(memory), "1", "2")
    assert "- lamp (lamp)" in out and "mug: on table -> on floor" in out
    rc, _, err = run(capsys, "diff", str(memory), "1", "9")
    assert rc == 2 and "no version 9" in err


def test_query_json(capsys: pytest.CaptureFixture[str], memory: Path) -> None:
    rc, out, _ = run(capsys, *HASHING, "query", str(memory), "the cup on the tray", "--json")
    assert rc == 0
    doc = json.loads(out)
    assert doc["target"] == "cup" and doc["anchor"] == "tray" and doc["version"] == 2
    best = doc["results"][0]
    assert best["id"] == "cup" and best["anchor"]["id"] == "tray" and best["graph_link"] == "parent"
    rc, out, _ = run(capsys, *HASHING, "query", str(memory), "bowl")
    assert rc == 0 and out.splitlines()[1].startswith("1. bowl (bowl)")


def test_exports(capsys: pytest.CaptureFixture[str], memory: Path, tmp_path: Path) -> None:
    for fmt, head in (("json", "{"), ("graphml", "<?xml"), ("dot", "digraph")):
        out = tmp_path / f"g.{fmt}"
        assert run(capsys, "export", str(memory), str(out), "--format", fmt)[0] == 0
        assert out.read_text().startswith(head)
    ply = tmp_path / "objects.ply"
    assert (
        run(capsys, "export", str(memory), str(ply), "--format", "ply", "--colour-by", "object")[0]
        == 0
    )
    data = ply.read_bytes()
    header, body = data.split(b"end_header\n", 1)
    n = int(header.split(b"element vertex ")[1].split(b"\n")[0])
    assert n > 1000 and len(body) == n * (3 * 4 + 3 + 4)
    folder = tmp_path / "per"
    assert (
        run(capsys, "export", str(memory), str(folder), "--format", "ply", "--per-object")[0] == 0
    )
    assert (folder / "mug_mug.ply").is_file() and len(list(folder.glob("*.ply"))) == 18
    rc, _, err = run(capsys, "export", str(memory), str(tmp_path / "x"), "--format", "obj")
    assert rc == 2 and "--format must be one of" in err


def test_bad_memory_is_a_clear_error(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    rc, _, err = run(capsys, "show", str(tmp_path))
    assert rc == 2 and "not a dovsg memory" in err
