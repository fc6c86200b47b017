"""``dovsg map SCAN_DIR --out MEMORY_DIR`` and ``dovsg bench mapping``."""

from __future__ import annotations

from pathlib import Path

import typer

from dovsg.cli import app, bench_app
from dovsg.cli.common import emit_json, err_console, resolve_config


@app.command("map")
def map_scan_command(
    ctx: typer.Context,
    scan_dir: Path = typer.Argument(..., help="Scan folder (any supported layout)."),
    out: Path = typer.Option(..., "--out", "-o", help="Folder for the object map."),
    perception: str = typer.Option(
        "oracle", "--perception", "-p", help="oracle (simulator scans) | geometric | transformers"
    ),
    frames: str = typer.Option(
        None, "--frames", help="START:STOP:STRIDE (default: every scan.keyframe_stride-th frame)"
    ),
    floor: str = typer.Option("auto", help="Floor alignment: auto | always | never."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """Build the object map of a scan: poses, floor alignment, perception, mapping."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    from dovsg.io import FrameSelection, open_dataset
    from dovsg.mapping.interim import write_object_map
    from dovsg.mapping.run import map_scan
    from dovsg.memory import write_map

    cfg = resolve_config(ctx)
    reader = open_dataset(scan_dir)
    try:
        sel = (
            FrameSelection.parse(frames)
            if frames
            else FrameSelection(None, None, cfg.scan.keyframe_stride)
        )
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="--frames") from None
    indices = list(sel.indices(len(reader)))
    with Progress(
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        console=err_console,
        transient=True,
    ) as bar:
        task = bar.add_task(f"mapping ({perception})", total=len(indices))
        run = map_scan(
            reader,
            cfg,
            perception,
            indices,
            floor=floor,
            progress=lambda k: bar.update(task, completed=k),
        )
    summary = {"scan": str(scan_dir), "perception": perception, **run.summary()}
    meta = {
        **summary,
        "floor_transform": None if run.floor_transform is None else run.floor_transform.tolist(),
    }
    # the versioned memory store (docs/format.md): objects, scene graph, config, this summary
    version = write_map(out, run.object_map, cfg, report=meta, message=f"dovsg map {scan_dir}")
    path = write_object_map(out, run.object_map, meta)  # interim files, until readers move
    summary["object_map"] = str(path)
    summary["memory_version"] = version
    if as_json:
        emit_json(summary)
    err_console.print(
        f"[green]mapped[/] {run.frames} frames -> {len(run.object_map)} objects: {path}"
    )


@bench_app.command("mapping")
def bench_mapping(
    ctx: typer.Context,
    json_out: Path = typer.Option(
        Path("benchmarks/results/mapping.json"), "--json", help="Result JSON (Markdown beside)."
    ),
    rooms: str = typer.Option(",".join(("kitchen", "living_room", "office", "bedroom"))),
    scans_dir: Path = typer.Option(
        None, help="Keep (or reuse) the simulated scans here instead of a temporary folder."
    ),
    frames: int = typer.Option(None, help="Frames per simulated scan (default sim.frames)."),
    seed: int = typer.Option(0, help="Room generation seed."),
    speed_frames: int = typer.Option(12, help="640x480 frames timed per map size."),
    skip_quality: bool = typer.Option(False, help="Only the speed part."),
    width: int = typer.Option(None, help="Scan image width (default sim.width)."),
    height: int = typer.Option(None, help="Scan image height (default sim.height)."),
) -> None:
    """Map quality on simulated rooms (oracle) and per-frame speed at 10/100/1000 objects."""
    from dovsg.eval.benchio import bench_document, markdown_table, write_bench
    from dovsg.eval.mapping_bench import quality, speed

    cfg = resolve_config(ctx)
    results: dict[str, object] = {}
    if not skip_quality:
        q = quality(
            cfg,
            [r for r in rooms.split(",") if r],
            scans_dir,
            frames,
            seed,
            progress=lambda m: err_console.print(m),
            width=width,
            height=height,
        )
        results.update(q)
    err_console.print("timing the back end at 10/100/1000 objects")
    results.update(speed(cfg, n_frames=speed_frames))
    doc = bench_document("mapping", results, cfg)
    rows = [
        [k, v.get("precision"), v.get("recall"), v.get("oversegmentation"), v.get("label_accuracy")]
        for k, v in dict(results.get("rooms", {})).items()  # type: ignore[call-overload]
        if isinstance(v, dict) and "precision" in v
    ]
    rows.append(
        [
            "all",
            results.get("precision"),
            results.get("recall"),
            results.get("oversegmentation"),
            results.get("label_accuracy"),
        ]
    )
    md = "# dovsg bench mapping\n\n" + markdown_table(
        ["room", "precision", "recall", "over-segmentation", "label accuracy"], rows
    )
    ms: dict[str, float] = results["ms_per_frame"]  # type: ignore[assignment]
    bf: dict[str, float] = results["ms_per_frame_bruteforce"]  # type: ignore[assignment]
    sp: dict[str, float] = results["speedup_vs_bruteforce"]  # type: ignore[assignment]
    cpu: dict[str, float] = results.get("cpu_ms_per_frame", {})  # type: ignore[assignment]
    md += "\n" + markdown_table(
        [
            "map objects",
            "ms/frame (hash)",
            "CPU ms/frame (hash)",
            "ms/frame (k-d tree)",
            "speed-up",
        ],
        [[k, ms[k], cpu.get(k), bf[k], sp[k]] for k in ms],
    )
    write_bench(json_out, doc, md)
    emit_json(doc)
