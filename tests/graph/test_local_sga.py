"""Local SGA: the focus set and the per-trial score on small hand-made graphs."""

from __future__ import annotations

from dovsg.eval.local_sga import focus_objects, local_sga, sga_summary
from dovsg.graph.scene_graph import Node, SceneGraph
from dovsg.types import Edge, Relation

ON, IN = Relation.ON, Relation.INSIDE


def _graph(edges: dict[str, tuple[str, Relation]]) -> SceneGraph:
    ids = {"floor", *edges, *(p for p, _ in edges.values())}
    return SceneGraph(
        {n: Node(n, n) for n in ids}, {c: Edge(c, p, r, "t") for c, (p, r) in edges.items()}
    )


BEFORE = _graph({"table": ("floor", ON), "cup": ("table", ON), "tray": ("table", ON)})
# the cup moved from the table onto the tray
AFTER = _graph({"table": ("floor", ON), "tray": ("table", ON), "cup": ("tray", ON)})
MATCH = {"o1": "table", "o2": "cup", "o3": "tray"}


def test_focus_holds_changed_and_reparented_objects() -> None:
    assert focus_objects(BEFORE, AFTER, []) == {"cup"}
    assert focus_objects(BEFORE, AFTER, ["tray"]) == {"cup", "tray"}


def test_right_parent_scores_one() -> None:
    pred = _graph({"o1": ("floor", ON), "o3": ("o1", ON), "o2": ("o3", ON)})
    trial = local_sga(pred, MATCH, BEFORE, AFTER, ["cup"])
    assert (trial.score, trial.errors) == (1, [])
    # a second fragment of the table is an equally right parent
    pred2 = _graph({"o1": ("floor", ON), "o9": ("floor", ON), "o3": ("o9", ON), "o2": ("o3", ON)})
    assert local_sga(pred2, {**MATCH, "o9": "table"}, BEFORE, AFTER, ["cup"]).score == 1


def test_stale_parent_or_relation_scores_zero() -> None:
    stale = _graph({"o1": ("floor", ON), "o3": ("o1", ON), "o2": ("o1", ON)})
    trial = local_sga(stale, MATCH, BEFORE, AFTER, ["cup"])
    assert trial.score == 0 and trial.errors[0]["truth"] == ["tray", "on"]
    wrong_rel = _graph({"o1": ("floor", ON), "o3": ("o1", ON), "o2": ("o3", IN)})
    assert local_sga(wrong_rel, MATCH, BEFORE, AFTER, ["cup"]).score == 0


def test_unmapped_focus_and_wrong_child_edges_score_zero() -> None:
    pred = _graph({"o1": ("floor", ON), "o3": ("o1", ON)})
    trial = local_sga(pred, {"o1": "table", "o3": "tray"}, BEFORE, AFTER, ["cup"])
    assert trial.score == 0 and trial.errors == [{"instance": "cup", "error": "not mapped"}]
    # an unmatched fragment hanging on the moved cup is a wrong edge touching it
    frag = _graph({"o1": ("floor", ON), "o3": ("o1", ON), "o2": ("o3", ON), "o7": ("o2", ON)})
    trial = local_sga(frag, MATCH, BEFORE, AFTER, ["cup"])
    assert trial.score == 0 and trial.errors[0]["object"] == "o7"


def test_removed_object_must_be_gone() -> None:
    after = _graph({"table": ("floor", ON), "tray": ("table", ON)})
    kept = _graph({"o1": ("floor", ON), "o3": ("o1", ON), "o2": ("o1", ON)})
    assert local_sga(kept, MATCH, BEFORE, after, ["cup"]).score == 0
    gone = _graph({"o1": ("floor", ON), "o3": ("o1", ON)})
    assert local_sga(gone, {"o1": "table", "o3": "tray"}, BEFORE, after, ["cup"]).score == 1


def test_focus_object_the_new_observation_never_saw_is_not_judged_on_being_mapped() -> None:
    pred = _graph({"o1": ("floor", ON), "o3": ("o1", ON)})
    match = {"o1": "table", "o3": "tray"}
    # without the observed set the unmapped cup fails the trial
    assert local_sga(pred, match, BEFORE, AFTER, ["cup"]).score == 0
    unseen = local_sga(pred, match, BEFORE, AFTER, ["cup"], observed=["table", "tray"])
    assert (unseen.score, unseen.unobserved, unseen.errors) == (1, ["cup"], [])
    # seen but not mapped still fails
    seen = local_sga(pred, match, BEFORE, AFTER, ["cup"], observed=["table", "tray", "cup"])
    assert seen.score == 0 and seen.errors == [{"instance": "cup", "error": "not mapped"}]
    # an unseen focus object that is mapped is still judged: its wrong edge fails the trial
    stale = _graph({"o1": ("floor", ON), "o3": ("o1", ON), "o2": ("o1", ON)})
    assert local_sga(stale, MATCH, BEFORE, AFTER, ["cup"], observed=["table", "tray"]).score == 0


def test_summary_is_the_share_of_right_trials() -> None:
    pred = _graph({"o1": ("floor", ON), "o3": ("o1", ON), "o2": ("o3", ON)})
    good = local_sga(pred, MATCH, BEFORE, AFTER, ["cup"])
    bad = local_sga(pred, {"o1": "table", "o3": "tray"}, BEFORE, AFTER, ["cup"])  # cup unmapped
    assert sga_summary([good, bad, good]) == {"sga": 2 / 3, "trials": 3}
    assert sga_summary([])["sga"] is None


def test_relations_bench_reads_local_sga_of_a_changes_result(tmp_path) -> None:
    import json

    import pytest

    from dovsg.errors import DatasetError
    from dovsg.eval.relations_sga import local_sga_of_changes

    doc = {
        "benchmark": "changes",
        "local_sga": {"minor": 0.5, "appearance": 0.0, "positional": 1.0},
        "trials": {"minor": 2, "appearance": 1, "positional": 1},
        "scda": {"minor": 0.5},
        "rooms": ["kitchen"],
        "records": [{"room": "kitchen", "level": "minor", "trial": "minor-0", "sga": {"score": 1}}],
        "machine": {"git": "abc"},
    }
    path = tmp_path / "changes.json"
    path.write_text(json.dumps(doc))
    block = local_sga_of_changes(path)
    assert block["sga"] == doc["local_sga"] and block["source_git"] == "abc"
    assert block["per_trial"][0]["sga"] == {"score": 1}
    path.write_text("{}")
    with pytest.raises(DatasetError, match="local SGA"):
        local_sga_of_changes(path)


def test_bench_scoring_treats_a_changed_instance_with_no_new_voxels_as_unobserved() -> None:
    from types import SimpleNamespace

    import numpy as np

    from dovsg.eval.change_bench import score_sga
    from dovsg.geometry.voxels import VoxelSet

    def box(x: float, z: float) -> VoxelSet:
        g = np.stack(np.meshgrid(*[np.arange(0, 0.1, 0.02)] * 3), -1).reshape(-1, 3)
        return VoxelSet.from_points(g + np.array([x, 0.0, z]), size=0.02)

    scan = {"table": box(0.0, 0.6), "tray": box(0.3, 0.7), "cup": box(0.0, 0.7)}
    objects = [
        SimpleNamespace(id="o1", voxels=scan["table"]),
        SimpleNamespace(id="o3", voxels=scan["tray"]),
    ]
    pred = _graph({"o1": ("floor", ON), "o3": ("o1", ON)})
    # the moved cup left its scan place and the stop's views saw none of it
    unseen = score_sga(pred, objects, scan, {}, BEFORE, AFTER, ["cup"])
    assert (unseen.score, unseen.unobserved) == (1, ["cup"])
    # seen at its new place but not in the map: a failure
    seen = score_sga(pred, objects, scan, {"cup": box(0.3, 0.8)}, BEFORE, AFTER, ["cup"])
    assert seen.score == 0 and seen.errors == [{"instance": "cup", "error": "not mapped"}]


def test_map_object_of_a_changed_instance_the_stop_never_saw_is_matched_by_its_scan_voxels() -> (
    None
):
    from types import SimpleNamespace

    import numpy as np

    from dovsg.eval.change_detection import match_objects
    from dovsg.eval.local_sga import score_trial, sga_truth
    from dovsg.geometry.voxels import VoxelSet

    BL = Relation.BELONG

    def box(x: float, y: float, z: float, n: int = 5) -> VoxelSet:
        g = np.stack(np.meshgrid(*[np.arange(0, n * 0.02, 0.02)] * 3), -1).reshape(-1, 3)
        return VoxelSet.from_points(g + np.array([x, y, z]), size=0.02)

    # the drawer was pulled out of the cabinet with its handle; the stop saw the drawer at its
    # new place but not the handle (its new place faces away): the map keeps the handle where
    # the drawer was closed, still belonging to the (moved) drawer
    scan = {"cab": box(0.0, 0.0, 0.0, 10), "drawer": box(0.0, -0.1, 0.0), "handle": box(0, -0.2, 0)}
    new = {"drawer": box(0.0, -0.5, 0.0)}
    before = _graph({"cab": ("floor", ON), "drawer": ("cab", BL), "handle": ("drawer", BL)})
    after = before  # the same edges after the change
    changed = ["drawer", "handle"]
    objects = [
        SimpleNamespace(id="o1", voxels=scan["cab"]),
        SimpleNamespace(id="o2", voxels=new["drawer"]),
        SimpleNamespace(id="o3", voxels=scan["handle"]),
    ]
    pred = _graph({"o1": ("floor", ON), "o2": ("o1", BL), "o3": ("o2", BL)})
    truth, observed = sga_truth(scan, new, changed, after.object_ids())
    assert observed == {"cab", "drawer"} and truth["handle"] is scan["handle"]
    trial = score_trial(pred, objects, scan, new, before, after, changed)
    assert (trial.score, trial.errors) == (1, [])
    # the change bench's matching (direct overlap first) gives the same identities here
    exact = score_trial(
        pred, objects, scan, new, before, after, changed, prefer_exact=True, neighbour_weight=0.25
    )
    assert (exact.score, exact.errors) == (1, [])
    # matched against the changed instances' new voxels alone, the kept handle matches nothing
    # and its right edge counts as a wrong edge on the drawer (the scoring before score_trial)
    alone = {n: v for n, v in truth.items() if n != "handle"}
    bare = local_sga(pred, match_objects(objects, alone), before, after, changed, observed)
    assert bare.score == 0 and bare.errors[0]["why"] == "child of a focus object"
    # the kept handle hanging on the wrong object is judged, and fails
    wrong = _graph({"o1": ("floor", ON), "o2": ("o1", BL), "o3": ("o1", BL)})
    bad = score_trial(wrong, objects, scan, new, before, after, changed)
    assert bad.score == 0 and bad.errors[0]["object"] == "o3"
    # a map that dropped the handle is not judged on it (the stop never saw it)
    gone = score_trial(
        _graph({"o1": ("floor", ON), "o2": ("o1", BL)}),
        objects[:2],
        scan,
        new,
        before,
        after,
        changed,
    )
    assert (gone.score, gone.unobserved) == (1, ["handle"])
    # an instance that left the scene keeps no voxels: nothing is matched to it
    left = _graph({"cab": ("floor", ON), "drawer": ("cab", BL)})
    assert "handle" not in sga_truth(scan, new, changed, left.object_ids())[0]


def test_an_unseen_slid_handle_is_matched_where_its_drawer_took_it() -> None:
    from types import SimpleNamespace
    from typing import Any

    import numpy as np

    from dovsg.eval.local_sga import score_trial, slid_translations
    from dovsg.geometry.voxels import VoxelSet

    BL = Relation.BELONG

    def box(x: float, y: float, z: float, n: int = 5) -> VoxelSet:
        g = np.stack(np.meshgrid(*[np.arange(0, n * 0.02, 0.02)] * 3), -1).reshape(-1, 3)
        return VoxelSet.from_points(g + np.array([x, y, z]), size=0.02)

    def graph(dy: float, turned: bool = False) -> SceneGraph:
        """The truth with the drawer and its handle pulled ``dy`` along y (boxes as the
        simulator writes them); ``turned``: the handle's box changed shape."""
        g = _graph({"cab": ("floor", ON), "drawer": ("cab", BL), "handle": ("drawer", BL)})
        for name, (x, y, z, n) in {
            "cab": (0.0, 0.0, 0.0, 10),
            "drawer": (0.0, -0.1 + dy, 0.0, 5),
            "handle": (0.0, -0.2 + dy, 0.0, 5),
        }.items():
            lo = (x, y, z)
            hi = (
                x + n * 0.02,
                y + n * 0.02 + (0.05 if turned and name == "handle" else 0),
                z + n * 0.02,
            )
            g.nodes[name] = Node(name, name, bbox_min=lo, bbox_max=hi)
        return g

    scan = {"cab": box(0.0, 0.0, 0.0, 10), "drawer": box(0.0, -0.1, 0.0), "handle": box(0, -0.2, 0)}
    new = {"drawer": box(0.0, -0.5, 0.0)}  # the stop saw the drawer, not its handle
    before, after = graph(0.0), graph(-0.4)
    changed = ["drawer", "handle"]
    slid = slid_translations(before, after, changed)
    np.testing.assert_allclose(slid["handle"], (0.0, -0.4, 0.0), atol=1e-9)
    assert "handle" not in slid_translations(before, graph(-0.4, turned=True), changed)
    pred = _graph({"o1": ("floor", ON), "o2": ("o1", BL), "o3": ("o2", BL)})
    carried = [
        SimpleNamespace(id="o1", voxels=scan["cab"]),
        SimpleNamespace(id="o2", voxels=new["drawer"]),
        SimpleNamespace(id="o3", voxels=box(0.0, -0.6, 0.0)),
    ]
    ghost = [*carried[:2], SimpleNamespace(id="o3", voxels=scan["handle"])]

    def score(objects: list[SimpleNamespace], truth_after: SceneGraph) -> Any:
        return score_trial(
            pred, objects, scan, new, before, truth_after, changed, True, neighbour_weight=0.25
        )

    # the handle carried with its drawer is right; before, its scan voxels stayed at the closed
    # drawer's place, so it matched nothing there and its edge was a wrong edge on the drawer
    right = score(carried, after)
    assert (right.score, right.errors, right.unobserved) == (1, [], [])
    # the one left where the drawer was closed stands for nothing now: a wrong edge
    left = score(ghost, after)
    assert left.score == 0 and left.errors[0]["object"] == "o3"
    assert left.errors[0]["why"] == "child of a focus object"
    # a turned handle keeps its scan voxels in place (no translation stands for a turn)
    turned = graph(-0.4, turned=True)
    assert score(ghost, turned).score == 1
