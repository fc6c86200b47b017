"""``dovsg demo``: the embedded end-to-end job (no downloads)."""

from __future__ import annotations

from pathlib import Path

import typer

from dovsg.cli import app
from dovsg.cli.common import emit_json, err_console, resolve_config


@app.command("demo")
def demo(
    ctx: typer.Context,
    runs_dir: Path = typer.Option(Path("runs"), "--runs-dir", help="Where run folders go."),
    room: str = typer.Option("kitchen", help="kitchen | living_room | office | bedroom"),
    seed: int = typer.Option(0, help="Room seed."),
    frames: int = typer.Option(60, help="Frames of the simulated scan."),
    width: int = typer.Option(320, help="Image width."),
    height: int = typer.Option(240, help="Image height."),
    as_json: bool = typer.Option(False, "--json", help="Print the report as JSON."),
) -> None:
    """Run the main job on the embedded default and write runs/<run-id>/report.md|json."""
    import logging

    from dovsg.demo import DemoOptions, run_demo

    logging.getLogger("dovsg.demo").setLevel(logging.INFO)
    opts = DemoOptions(room=room, seed=seed, frames=frames, width=width, height=height)
    path, report = run_demo(resolve_config(ctx), runs_dir, opts)
    if as_json:
        emit_json(report)
    q = report["quality"]
    err_console.print(
        f"[green]demo finished[/] in {sum(report['timings_s'].values()):.0f} s: "
        f"{report['memory']['objects']} objects (precision {q['precision']:.2f}, "
        f"recall {q['recall']:.2f}).\n  report   {path / 'report.md'}\n  pictures "
        + ", ".join(str(path / p) for p in report["pictures"].values())
        + f"\n  memory   {report['memory']['path']}"
    )
