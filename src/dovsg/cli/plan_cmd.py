"""``dovsg plan INSTRUCTION`` and ``dovsg bench planner``."""

from __future__ import annotations

from pathlib import Path

import typer

from dovsg.cli import app, bench_app
from dovsg.cli.common import emit_json, err_console, resolve_config


@app.command("plan")
def plan(
    ctx: typer.Context,
    instruction: str = typer.Argument(..., help="What the robot should do, in plain English."),
    backend: str = typer.Option(
        None, "--backend", "-b", help="rules | local | openai (default: planner.backend)."
    ),
    memory: Path = typer.Option(
        None,
        "--memory",
        "-m",
        help="Labels to ground names: a memory folder, a scene graph JSON or a JSON list.",
    ),
    as_json: bool = typer.Option(False, "--json", help="Only the plan JSON on stdout."),
) -> None:
    """Split an instruction into Go to / Pick up / Place subtasks (validated)."""
    from dovsg.planning.backends import make_planner
    from dovsg.planning.memory_labels import read_memory_labels

    cfg = resolve_config(ctx)
    name = backend or cfg.planner.backend
    labels = read_memory_labels(memory) if memory is not None else []
    planner = make_planner(name, cfg.planner)
    try:
        result = planner.plan(instruction, labels)
    finally:
        planner.close()
    if as_json:
        emit_json(result.to_dict())
        return
    from rich.console import Console
    from rich.table import Table

    table = Table("#", "action", "object1", "object2", title=f"plan ({name})")
    for i, s in enumerate(result.subtasks, 1):
        table.add_row(str(i), s.action, s.object1, s.object2 or "-")
    Console().print(table)
    if labels:
        err_console.print(f"memory labels: {', '.join(labels)}")


@bench_app.command("planner")
def bench_planner(
    ctx: typer.Context,
    out: Path = typer.Option(
        Path("benchmarks/results/planner.json"), "--json", help="Output JSON (and .md beside)."
    ),
    backends: str = typer.Option("rules,local,openai", help="Comma-separated back ends."),
    instructions: Path = typer.Option(
        None, help="JSONL instruction set (default: the one shipped with dovsg)."
    ),
    sim_run: Path = typer.Option(
        None, help="Folder with simulator trials (trial.json); default: generate a few."
    ),
    sim_per_level: int = typer.Option(2, help="Generated trials per change level and room."),
    model_budget: float = typer.Option(
        600.0, help="Seconds each model back end may spend (it scores what it reached)."
    ),
) -> None:
    """Exact-match plan accuracy per back end on the hand-written and simulator sets."""
    from dovsg.eval.benchio import bench_document, write_bench
    from dovsg.planning.bench import markdown_report, run_planner_benchmark

    cfg = resolve_config(ctx)
    names = [b.strip() for b in backends.split(",") if b.strip()]
    results = run_planner_benchmark(
        cfg,
        names,
        instructions=instructions,
        sim_run=sim_run,
        sim_per_level=sim_per_level,
        model_budget_s=model_budget if model_budget > 0 else None,
    )
    doc = bench_document("planner", results, cfg)
    json_path, md_path = write_bench(out, doc, markdown_report(doc))
    for name, acc in results["accuracy"].items():
        err_console.print(f"{name}: {acc if acc is not None else results['unavailable'][name]}")
    err_console.print(f"wrote {json_path} and {md_path}")
    summary = {k: v for k, v in doc.items() if k not in {"instructions", "config"}}
    emit_json({**summary, "json": str(json_path), "markdown": str(md_path)})
