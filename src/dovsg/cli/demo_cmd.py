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
    frames: int = typer.Option(12, help="Frames of the synthetic scan."),
    as_json: bool = typer.Option(False, "--json", help="Print the report as JSON."),
) -> None:
    """Run the main job on the embedded default and write runs/<run-id>/report.md|json."""
    from dovsg.demo import run_demo

    path, report = run_demo(resolve_config(ctx), runs_dir, frames=frames)
    if as_json:
        emit_json(report)
    err_console.print(f"[green]demo finished[/]: report at {path / 'report.md'}")
