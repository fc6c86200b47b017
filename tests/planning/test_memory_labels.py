from __future__ import annotations

import json

import pytest

from dovsg.errors import DatasetError
from dovsg.planning.memory_labels import read_memory_labels


def test_json_list(tmp_path):
    p = tmp_path / "labels.json"
    p.write_text(json.dumps(["Mug", "table", "mug "]))
    assert read_memory_labels(p) == ["mug", "table"]


def test_scene_graph_file_and_memory_folder(tmp_path):
    graph = {
        "schema": "dovsg.scene_graph",
        "version": 1,
        "nodes": [{"id": "floor", "label": "floor"}, {"id": "o1", "label": "cup"},
                  {"id": "o2", "label": "cabinet"}],
        "edges": [],
    }  # fmt: skip
    (tmp_path / "scene_graph.json").write_text(json.dumps(graph))
    assert read_memory_labels(tmp_path / "scene_graph.json") == ["cabinet", "cup"]
    assert read_memory_labels(tmp_path) == ["cabinet", "cup"]
    store = tmp_path / "store"
    for version, label in (("1", "old"), ("2", "new"), ("10", "newest")):
        d = store / "versions" / version
        d.mkdir(parents=True)
        (d / "scene_graph.json").write_text(json.dumps({"nodes": [{"id": "a", "label": label}]}))
    assert read_memory_labels(store) == ["newest"]


def test_labels_object(tmp_path):
    p = tmp_path / "m.json"
    p.write_text(json.dumps({"labels": ["lamp"]}))
    assert read_memory_labels(p) == ["lamp"]


@pytest.mark.parametrize(
    ("content", "message"),
    [("{not json", "not valid JSON"), ('{"a": 1}', "expected a list"), ("[1]", "non-empty")],
)
def test_bad_files_name_the_file(tmp_path, content, message):
    p = tmp_path / "bad.json"
    p.write_text(content)
    with pytest.raises(DatasetError, match=message) as info:
        read_memory_labels(p)
    assert str(p) in str(info.value)


def test_missing(tmp_path):
    with pytest.raises(DatasetError, match="cannot read"):
        read_memory_labels(tmp_path / "nope.json")
    with pytest.raises(DatasetError, match=r"no scene_graph\.json"):
        read_memory_labels(tmp_path)
