"""``dovsg init-memory``, ``dovsg update`` and the benchmarks ``changes`` and ``update``."""

from __future__ import annotations

from pathlib import Path

import typer

from dovsg.cli import app, bench_app
from dovsg.cli.common import emit_json, err_console, resolve_config


@app.command("init-memory")
def init_memory_command(
    ctx: typer.Context,
    scan_dir: Path = typer.Argument(..., help="Scan folder (any supported layout)."),
    memory: Path = typer.Argument(..., help="Memory folder to create (version 1)."),
    perception: str = typer.Option(
        "oracle", "--perception", "-p", help="oracle | geometric | transformers"
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """Map a scan and store it as version 1 of a memory (objects, graph, keyframes, reloc index)."""
    from dovsg.change.bootstrap import init_memory
    from dovsg.io import open_dataset

    cfg = resolve_config(ctx)
    version, summary = init_memory(open_dataset(scan_dir), memory, cfg, perception)
    doc = {"memory": str(memory), "version": version, **summary}
    if as_json:
        emit_json(doc)
    err_console.print(f"[green]memory[/] {memory} version {version}: {summary['objects']} objects")


@app.command("update")
def update_command(
    ctx: typer.Context,
    memory: Path = typer.Argument(..., help="Memory folder (dovsg init-memory)."),
    obs_dir: Path = typer.Argument(..., help="An observation folder, or a folder of them."),
    perception: str = typer.Option(
        "oracle", "--perception", "-p", help="oracle | geometric | transformers"
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the change report as JSON."),
) -> None:
    """Relocalise the views, remove what is gone, map what is new: a new memory version."""
    from dovsg.change.report import report_text
    from dovsg.change.update import UpdateRefused, update_memory

    cfg = resolve_config(ctx)
    try:
        result = update_memory(memory, obs_dir, cfg, perception)
    except UpdateRefused as exc:
        if as_json:
            emit_json(exc.report)
        err_console.print(report_text(exc.report))
        raise
    if as_json:
        emit_json({**result.report, "seconds": result.seconds})
    err_console.print(report_text(result.report))


@bench_app.command("changes")
def bench_changes(
    ctx: typer.Context,
    json_out: Path = typer.Option(
        Path("benchmarks/results/changes.json"), "--json", help="Result JSON (Markdown beside)."
    ),
    rooms: str = typer.Option(
        "kitchen,living_room,office,bedroom",
        help="Comma-separated room types (one scan + map each, reused from --work-dir).",
    ),
    levels: str = typer.Option("minor,appearance,positional"),
    trials: int = typer.Option(
        13,
        help="Trials per level and room (default: 4 rooms x 13 = 52 per level; the issue "
        "asks >= 50; the paper ran 20 per room).",
    ),
    frames: int = typer.Option(60, help="Frames per simulated scan."),
    width: int = typer.Option(320),
    height: int = typer.Option(240),
    seed: int = typer.Option(0, help="Room and trial seed."),
    work_dir: Path = typer.Option(None, help="Keep (or reuse) scans, memories and trials here."),
    keyframe_stride: int = typer.Option(
        1, help="Map every n-th scan frame (1: 20 keyframes of 60 miss small objects)."
    ),
    only: str = typer.Option(
        "", help="Comma-separated trials to run alone (level-k or room/level-k): diagnosis."
    ),
    workers: int = typer.Option(
        2, help="Processes that scan, map, draw and update in parallel (results do not change)."
    ),
) -> None:
    """SCDA per level on simulated rooms (oracle perception), false changes per update.

    Scans, memories and trials are cached in --work-dir: a first run also scans and maps each
    room and draws its trials (~15 s per trial here), a later one only updates.
    --workers N runs rooms and trials in N processes; the scores do not depend on it."""
    from dovsg.eval.benchio import bench_document, write_bench
    from dovsg.eval.change_bench import markdown, run_change_bench

    cfg = resolve_config(ctx)
    results = run_change_bench(
        cfg,
        [r for r in rooms.split(",") if r],
        [lv for lv in levels.split(",") if lv],
        trials,
        frames,
        width,
        height,
        seed,
        work_dir,
        progress=lambda m: err_console.print(m),
        keyframe_stride=keyframe_stride,
        only=[t for t in only.split(",") if t],
        workers=workers,
    )
    results["command"] = (
        f"dovsg bench changes --keyframe-stride {keyframe_stride} --rooms {rooms} "
        f"--workers {workers} "
        f"--levels {levels} --trials {trials} "
        f"--frames {frames} --width {width} --height {height} --seed {seed} --json {json_out}"
        + (f" --only {only}" if only else "")
    )
    doc = bench_document("changes", results, cfg)
    write_bench(json_out, doc, markdown(results))
    emit_json(doc)


@bench_app.command("update")
def bench_update(
    ctx: typer.Context,
    json_out: Path = typer.Option(
        Path("benchmarks/results/update.json"), "--json", help="Result JSON (Markdown beside)."
    ),
    room: str = typer.Option("living_room"),
    area: float = typer.Option(40.0, help="Floor area in m2 (the paper's room: ~40)."),
    frames: int = typer.Option(1200, help="Scan frames (every scan.keyframe_stride-th mapped)."),
    width: int = typer.Option(320),
    height: int = typer.Option(240),
    seed: int = typer.Option(0),
    level: str = typer.Option("minor", help="The change observed by the local update."),
    perception_s: float = typer.Option(0.5, help="Charged perception seconds per frame."),
    work_dir: Path = typer.Option(None, help="Keep (or reuse) the scan, memory and change here."),
) -> None:
    """Local update from one stop vs full rebuild; peak RAM; stored size per m2."""
    from dovsg.eval.benchio import bench_document, write_bench
    from dovsg.eval.update_bench import markdown, run_update_bench

    cfg = resolve_config(ctx)
    results = run_update_bench(
        cfg,
        room,
        area,
        frames,
        width,
        height,
        seed,
        level,
        perception_s,
        work_dir,
        progress=lambda m: err_console.print(m),
    )
    results["command"] = (
        f"dovsg bench update --room {room} --area {area} --frames {frames} --width {width} "
        f"--height {height} --seed {seed} --level {level} --perception-s {perception_s} "
        f"--json {json_out}"
    )
    doc = bench_document("update", results, cfg)
    write_bench(json_out, doc, markdown(results))
    emit_json(doc)
