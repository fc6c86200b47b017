"""``dovsg bench navigation``: planning speed and closed-loop navigation success."""

from __future__ import annotations

from pathlib import Path

import typer

from dovsg.cli import bench_app
from dovsg.cli.common import emit_json, err_console, resolve_config


@bench_app.command("navigation")
def bench_navigation(
    ctx: typer.Context,
    out: Path = typer.Option(
        Path("benchmarks/results/navigation.json"), "--json", help="Output JSON."
    ),
    pairs: int = typer.Option(4, help="Targets tried per room (one random start each)."),
    seed: int = typer.Option(0, help="Room and start seed."),
    rooms: str = typer.Option(
        "kitchen,living_room,office,bedroom", help="Comma-separated room types."
    ),
) -> None:
    """plan_ms: A* on a 10 m x 10 m grid; success_rate: start/target pairs in simulated rooms
    (stop within 0.6 m of the target's nearest surface point, facing it within 15 deg, no
    collision)."""
    from dovsg.navigation.bench import run_navigation_bench, write_navigation_bench

    cfg = resolve_config(ctx)
    names = tuple(r.strip() for r in rooms.split(",") if r.strip())
    results = run_navigation_bench(cfg, rooms=names, seed=seed, pairs=pairs)
    doc = write_navigation_bench(out, results, cfg)
    err_console.print(
        f"plan_ms {results['plan_ms']:.1f}, success_rate {results['success_rate']:.2f} "
        f"({results['episodes_run']} episodes), unreachable {len(results['unreachable_targets'])}"
    )
    emit_json(doc)
