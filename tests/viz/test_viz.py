from __future__ import annotations

import numpy as np
import pytest

from dovsg.geometry.voxels import VoxelSet
from dovsg.graph import build_graph
from dovsg.mapping.objects import MapObject, ObjectMap
from dovsg.types import FLOOR_ID
from dovsg.viz.graph_plot import plot_graph
from dovsg.viz.recording import VersionView, graph_segments, write_recording
from dovsg.viz.topview import plot_top_view

PNG = b"\x89PNG\r\n\x1a\n"


def _box(lo, hi, step=0.02):
    axes = [np.arange(a, b, step) for a, b in zip(lo, hi, strict=True)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def _scene() -> ObjectMap:
    table = MapObject(
        "o1", "table", VoxelSet.from_points(_box((0, 0, 0), (1.0, 0.6, 0.75)), size=0.02)
    )
    cup = MapObject(
        "o2", "cup", VoxelSet.from_points(_box((0.4, 0.2, 0.76), (0.5, 0.3, 0.86)), size=0.02)
    )
    omap = ObjectMap()
    omap.add(table)
    omap.add(cup)
    return omap


def test_top_view_with_path_stops_and_arrows(tmp_path):
    omap = _scene()
    plain = plot_top_view(omap, tmp_path / "plain.png")
    full = plot_top_view(
        omap,
        tmp_path / "full.png",
        highlight={"o2"},
        path_xy=[np.array([-1.0, -1.0]), np.array([0.0, -0.5]), np.array([0.4, -0.4])],
        stops_xy=[np.array([0.4, -0.4])],
        arrows=[((0.45, 0.25), (0.9, 0.5), "cup (positional)")],
    )
    for p in (plain, full):
        data = p.read_bytes()
        assert data[:8] == PNG and len(data) > 10_000
    # the overlays change the picture
    assert plain.read_bytes() != full.read_bytes()


def test_graph_plot_highlight(tmp_path):
    omap = _scene()
    graph = build_graph({o.id: o for o in omap})
    assert graph.edges["o2"].parent == "o1"
    a = plot_graph(graph, tmp_path / "a.png")
    b = plot_graph(graph, tmp_path / "b.png", highlight={"o2"})
    assert a.read_bytes()[:8] == PNG and b.read_bytes() != a.read_bytes()


def test_graph_segments_follow_edges():
    omap = _scene()
    graph = build_graph({o.id: o for o in omap})
    cents = {o.id: o.centroid() for o in omap}
    strips, colours = graph_segments(graph, cents)
    assert len(strips) == len(colours) == 2  # cup -> table, table -> floor
    by_start = {tuple(np.round(s[0], 4)): s for s in strips}
    cup = by_start[tuple(np.round(cents["o2"], 4).astype(np.float32))]
    assert np.allclose(cup[1], cents["o1"], atol=1e-5)
    table = by_start[tuple(np.round(cents["o1"], 4).astype(np.float32))]
    assert table[1][2] == 0.0  # the floor: straight down
    assert graph.edges["o1"].parent == FLOOR_ID


def test_rerun_recording_holds_frames_objects_graph_and_path(tmp_path, synthetic):
    pytest.importorskip("rerun")
    frames, _ = synthetic
    omap = _scene()
    graph = build_graph({o.id: o for o in omap})
    after = ObjectMap()
    after.add(omap["o1"])  # the cup left: v2 must clear it
    views = [
        VersionView(1, list(omap), graph),
        VersionView(2, list(after), build_graph({"o1": omap["o1"]}), {"o1"}),
    ]
    path = np.array([[0.0, 0.0, 0.05], [1.0, 0.0, 0.05], [1.0, 1.0, 0.05]])
    out = write_recording(tmp_path / "r.rrd", frames[:3], views, path_xyz=path, stops_xyz=path[-1:])
    data = out.read_bytes()
    assert data[:4] == b"RRF2"
    assert len(data) > 5_000
    for entity in (
        b"world/camera/image/rgb",
        b"world/camera/image/depth",
        b"world/objects/o1",
        b"world/objects/o2",
        b"world/graph",
        b"world/robot/path",
        b"world/robot/stops",
    ):
        assert entity in data, entity
    assert not (tmp_path / "r.rrd.tmp").exists()


def test_recording_refuses_unposed_frames(tmp_path, synthetic):
    pytest.importorskip("rerun")
    frames, _ = synthetic
    with pytest.raises(ValueError, match="posed"):
        write_recording(tmp_path / "r.rrd", [frames[0].with_pose(None)], [])


def test_missing_rerun_is_a_clear_error(monkeypatch, tmp_path):
    import builtins

    from dovsg.viz import recording

    real = builtins.__import__

    def no_rerun(name, *a, **k):
        if name == "rerun" or name.startswith("rerun."):
            raise ImportError("No module named 'rerun'")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_rerun)
    with pytest.raises(recording.RerunMissing, match=r"pip install 'dovsg\[viz\]'"):
        recording.write_recording(tmp_path / "r.rrd", [], [])
