"""``dovsg bench reloc``: relocalisation of held-out frames into keyframes of the same scan."""

from __future__ import annotations

from pathlib import Path

import typer

from dovsg.cli import bench_app
from dovsg.cli.common import emit_json, err_console, resolve_config


@bench_app.command("reloc")
def bench_reloc(
    ctx: typer.Context,
    data: Path = typer.Option(
        Path("../shared/data/7scenes-redkitchen"), "--data", help="A posed RGB-D scan folder."
    ),
    map_frames: str = typer.Option(
        "0:300:5", "--map-frames", help="Keyframes START:STOP:STRIDE (GT poses kept)."
    ),
    query_frames: str = typer.Option(
        "300:600:2",
        "--query-frames",
        help="Queries START:STOP:STRIDE, relocalised from RGB-D alone.",
    ),
    out: Path = typer.Option(Path("benchmarks/results/reloc.json"), "--json", help="Output JSON."),
    gt_drift_every: int = typer.Option(
        10, help="Every n-th query also measures how far ICP moves its ground truth (0: off)."
    ),
) -> None:
    """Success rate (< 5 cm, < 5 deg), median errors and seconds per query."""
    from dovsg.errors import DatasetError
    from dovsg.eval.benchio import bench_document, write_bench
    from dovsg.io import FrameSelection, open_dataset
    from dovsg.slam.reloc.bench import markdown, run_reloc_benchmark

    cfg = resolve_config(ctx)
    scan = open_dataset(data)
    if not scan.has_poses:
        raise DatasetError(data, "the benchmark needs ground-truth poses for every frame")
    try:
        map_sel, query_sel = FrameSelection.parse(map_frames), FrameSelection.parse(query_frames)
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None
    keyframes = list(scan.frames(map_sel))
    err_console.print(f"{len(keyframes)} keyframes from {data}; relocalising {query_sel}")
    results = run_reloc_benchmark(
        keyframes, lambda: scan.frames(query_sel), cfg.reloc, gt_drift_every=gt_drift_every
    )
    results.update(data=str(data), map_frames=str(map_sel), query_frames=str(query_sel))
    command = (
        f"dovsg bench reloc --data {data} --map-frames {map_frames} "
        f"--query-frames {query_frames} --gt-drift-every {gt_drift_every} --json {out}"
    )
    doc = bench_document("reloc", results, cfg)
    json_path, md_path = write_bench(out, doc, markdown(results, command))
    err_console.print(f"wrote {json_path} and {md_path}")
    emit_json(doc)
