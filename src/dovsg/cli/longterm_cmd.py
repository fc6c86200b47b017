"""``dovsg bench longterm``: the paper's long-term protocol in simulation (issue 13, item 2)."""

from __future__ import annotations

from pathlib import Path

import typer

from dovsg.cli import bench_app
from dovsg.cli.common import emit_json, err_console, resolve_config


@bench_app.command("longterm")
def bench_longterm(
    ctx: typer.Context,
    json_out: Path = typer.Option(
        Path("benchmarks/results/longterm.json"), "--json", help="Result JSON (Markdown beside)."
    ),
    rooms: int = typer.Option(
        4, help="Rooms: the first N of kitchen, living_room, office, bedroom."
    ),
    trials: int = typer.Option(2, help="Trials per room and level (the paper: 20)."),
    levels: str = typer.Option("minor,appearance,positional", help="Change levels."),
    methods: str = typer.Option("dovsg,static,rebuild", help="Methods to compare."),
    workers: int = typer.Option(2, help="Parallel worker processes."),
    budget_minutes: float = typer.Option(
        None, help="Start no new episode after this many minutes; report what finished."
    ),
    work_dir: Path = typer.Option(
        Path("runs/bench-longterm"), help="Scans, memories, trials and episode logs (resumable)."
    ),
    seed: int = typer.Option(0, help="Room and trial seed."),
    frames: int = typer.Option(60, help="Frames per simulated scan (initial and rebuild)."),
    width: int = typer.Option(320),
    height: int = typer.Option(240),
    map_stride: int = typer.Option(2, help="Map every n-th scan frame."),
    localisation: str = typer.Option(
        "oracle", help="oracle (true poses, shared by all methods) or feature (relocaliser)."
    ),
) -> None:
    """DovSG vs static (OK-Robot) vs rebuild (ConceptGraphs-style) on the same seeded
    two-task trials: SCDA, SGA, nav/pick/place/long-term success, memory and update time."""
    from dovsg.eval.benchio import bench_document, write_bench
    from dovsg.eval.longterm.plots import plot_success
    from dovsg.eval.longterm.report import markdown, results_document
    from dovsg.eval.longterm.runner import run_longterm
    from dovsg.eval.longterm.trialset import ScanOptions, parse_levels, room_list

    cfg = resolve_config(ctx)
    lv = parse_levels(levels)
    ms = [m.strip() for m in methods.split(",") if m.strip()]
    scan = ScanOptions(frames, width, height, map_stride)
    run = run_longterm(
        cfg,
        room_list(rooms),
        lv,
        trials,
        work_dir,
        methods=ms,
        workers=workers,
        seed=seed,
        budget_minutes=budget_minutes,
        scan=scan,
        localisation=localisation,
        progress=lambda m: err_console.print(m, highlight=False, soft_wrap=True),
    )
    options = {
        "rooms": room_list(rooms),
        "trials_per_room_level": trials,
        "levels": lv,
        "methods": ms,
        "workers": workers,
        "budget_minutes": budget_minutes,
        "seed": seed,
        "scan": {"frames": frames, "width": width, "height": height, "map_stride": map_stride},
        "localisation": localisation,
        "perception": "oracle (default realism)",
        "work_dir": str(work_dir),
    }
    results = results_document(run, lv, ms, options)
    results["command"] = (
        f"dovsg bench longterm --rooms {rooms} --trials {trials} --levels {','.join(lv)} "
        f"--methods {','.join(ms)} --workers {workers}"
        + (f" --budget-minutes {budget_minutes:g}" if budget_minutes is not None else "")
        + f" --work-dir {work_dir} --seed {seed} --frames {frames} --width {width} "
        f"--height {height} --map-stride {map_stride} --localisation {localisation} "
        f"--json {json_out}"
    )
    png = plot_success(results, ms, Path(json_out).with_suffix(".png"))
    results["plot"] = str(png)
    doc = bench_document("longterm", results, cfg)
    write_bench(json_out, doc, markdown(results, ms) + f"\n![success by level]({png.name})\n")
    emit_json(doc)
