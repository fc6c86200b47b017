"""The main job behind ``make demo``: the embedded default, end to end, with no downloads.

Stages (each timed in the run record):
  1. generate and scan a simulated room (PyBullet, procedural textures, noisy depth, gt sidecar);
  2. read it back through the dataset readers (``dovsg info``);
  3. map it with the oracle perception back end (realism noise on by default);
  4. build the scene graph and store the memory as version 1 of a versioned store;
  5. score the map against the simulator's ground truth;
  6. pictures: the simulated scene, a top view of the map, the scene graph.
Later stages of the method (scene changes, memory updates, tasks) extend this orchestration.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dovsg.config import Config
from dovsg.fsutil import atomic_write_json, atomic_write_text
from dovsg.runs import RunRecorder

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DemoOptions:
    room: str = "kitchen"
    seed: int = 0
    frames: int = 60
    width: int = 320
    height: int = 240
    map_stride: int = 2


def run_demo(
    config: Config, runs_dir: Path, options: DemoOptions | None = None
) -> tuple[Path, dict[str, Any]]:
    from dovsg.eval.mapping_quality import ground_truth_instances, score_map
    from dovsg.graph.export import tree_lines
    from dovsg.io import open_dataset
    from dovsg.io.summary import summarize, summary_markdown
    from dovsg.mapping.run import map_scan
    from dovsg.memory import load_memory, write_map
    from dovsg.sim.scan import scan_room
    from dovsg.sim.show import show_run
    from dovsg.viz.graph_plot import plot_graph
    from dovsg.viz.topview import plot_top_view

    opt = options or DemoOptions()
    rec = RunRecorder("demo", config, runs_dir=runs_dir)
    sim_dir, mem_dir = rec.path / "sim", rec.path / "memory"

    log.info("1/6 scanning a simulated %s (seed %d, %d frames)", opt.room, opt.seed, opt.frames)
    with rec.stage("sim_scan"):
        scan_room(
            opt.room,
            opt.seed,
            sim_dir,
            config,
            frames=opt.frames,
            width=opt.width,
            height=opt.height,
        )
    with rec.stage("info"):
        reader = open_dataset(sim_dir)
        summary = summarize(reader)

    log.info("3/6 mapping with oracle perception")
    indices = list(range(0, len(reader), opt.map_stride))
    with rec.stage("map"):
        run = map_scan(reader, config, "oracle", indices)
    with rec.stage("memory"):
        version = write_map(
            mem_dir, run.object_map, config, report=run.summary(), message="demo: initial map"
        )
        snap = load_memory(mem_dir, keyframes=False)

    log.info("5/6 scoring against the simulator's ground truth")
    with rec.stage("score"):
        gt = reader.gt_instances  # type: ignore[attr-defined]
        views = ((reader.frame(i), reader.gt_instance_mask(i)) for i in indices)  # type: ignore[attr-defined]
        truth = ground_truth_instances(views, gt, config)
        scores = score_map(run.object_map, truth)

    with rec.stage("pictures"):
        pictures = {
            "scene": show_run(sim_dir, rec.path / "scene.png", config).name,
            "map_top_view": plot_top_view(snap.objects, rec.path / "map_top_view.png").name,
            "scene_graph": plot_graph(snap.graph, rec.path / "scene_graph.png").name,
        }

    relations: dict[str, int] = {}
    for e in snap.graph.edges.values():
        relations[e.relation.value] = relations.get(e.relation.value, 0) + 1
    report = {
        "run_id": rec.run_id,
        "room": opt.room,
        "seed": opt.seed,
        "scan": summary,
        "mapping": run.summary(),
        "memory": {"path": str(mem_dir), "version": version, "objects": len(snap.objects)},
        "graph": {"nodes": len(snap.graph.nodes), "relations": relations},
        "quality": scores.as_dict(),
        "pictures": pictures,
        "timings_s": {k: round(v, 3) for k, v in rec.timings.items()},
    }
    atomic_write_json(rec.path / "report.json", report)
    atomic_write_text(
        rec.path / "report.md", _markdown(report, summary_markdown(summary), tree_lines(snap.graph))
    )
    rec.finish(extra={"report": "report.md"})
    return rec.path, report


def _markdown(report: dict[str, Any], scan_table: str, tree: list[str]) -> str:
    q = report["quality"]
    m = report["mapping"]
    rel = ", ".join(f"{k}: {v}" for k, v in sorted(report["graph"]["relations"].items()))
    lines = [
        "# dovsg demo",
        "",
        f"A simulated **{report['room']}** (seed {report['seed']}) scanned, mapped with the oracle "
        "perception back end at default realism, and stored as a versioned memory.",
        "",
        "![scene](scene.png)",
        "",
        "## Scan",
        "",
        scan_table,
        "## Map",
        "",
        f"- {m['frames']} frames, {m['detections']} detections -> **{m['objects']} objects** "
        f"({m['merges']} merges, {m['removed']} filtered)",
        f"- against the simulator's ground truth ({q['n_instances']} instances seen in >= 3 "
        f"frames): precision **{q['precision']:.2f}**, recall **{q['recall']:.2f}**, "
        f"over-segmentation {q['oversegmentation']:.2f}, label accuracy {q['label_accuracy']:.2f}",
        f"- memory version {report['memory']['version']} at `{report['memory']['path']}`",
        "",
        "![map](map_top_view.png)",
        "",
        "## Scene graph",
        "",
        f"{report['graph']['nodes'] - 1} objects under the floor; relations: {rel}.",
        "",
        "![graph](scene_graph.png)",
        "",
        "```",
        *tree,
        "```",
        "",
        "## Timings",
        "",
        "| stage | seconds |",
        "|---|---|",
        *[f"| {k} | {v:.2f} |" for k, v in report["timings_s"].items()],
        "",
    ]
    return "\n".join(lines)
