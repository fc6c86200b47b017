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
    reference_every: int = typer.Option(
        1,
        "--reference-every",
        help="Every n-th query is also scored against the map-consistent reference (0: off).",
    ),
    colour_calibration: str = typer.Option(
        "auto",
        "--colour-calibration",
        help="Register colour to the depth camera first: auto (7scenes for 7-Scenes data), "
        "7scenes, none.",
    ),
) -> None:
    """Success rate (< 5 cm, < 5 deg), median errors and seconds per query."""
    from dovsg.errors import DatasetError
    from dovsg.eval.benchio import bench_document, write_bench
    from dovsg.io import FrameSelection, open_dataset
    from dovsg.slam.reloc.bench import markdown, run_reloc_benchmark
    from dovsg.slam.reloc.registration import CALIBRATIONS

    cfg = resolve_config(ctx)
    scan = open_dataset(data)
    if not scan.has_poses:
        raise DatasetError(data, "the benchmark needs ground-truth poses for every frame")
    try:
        map_sel, query_sel = FrameSelection.parse(map_frames), FrameSelection.parse(query_frames)
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None
    name = colour_calibration
    if name == "auto":
        name = "7scenes" if scan.format_name == "7scenes" else "none"
    if name not in CALIBRATIONS:
        raise typer.BadParameter(f"--colour-calibration: one of auto, {', '.join(CALIBRATIONS)}")
    keyframes = list(scan.frames(map_sel))
    err_console.print(f"{len(keyframes)} keyframes from {data}; relocalising {query_sel}")
    results = run_reloc_benchmark(
        keyframes,
        lambda: scan.frames(query_sel),
        cfg.reloc,
        reference_every=reference_every,
        calibration=CALIBRATIONS[name],
    )
    results.update(
        data=str(data),
        map_frames=str(map_sel),
        query_frames=str(query_sel),
        colour_calibration=name,
    )
    command = (
        f"dovsg bench reloc --data {data} --map-frames {map_frames} "
        f"--query-frames {query_frames} --reference-every {reference_every} "
        f"--colour-calibration {colour_calibration} --json {out}"
    )
    doc = bench_document("reloc", results, cfg)
    json_path, md_path = write_bench(out, doc, markdown(results, command))
    err_console.print(f"wrote {json_path} and {md_path}")
    emit_json(doc)
