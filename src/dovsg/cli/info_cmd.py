"""``dovsg info PATH``: what a dataset folder holds."""

from __future__ import annotations

import typer

from dovsg.cli import app
from dovsg.cli.common import emit_json


@app.command("info")
def info(
    path: str = typer.Argument(..., help="A scan folder in any supported layout."),
    format: str = typer.Option(None, "--format", help="Skip detection and read as this layout."),
    as_json: bool = typer.Option(False, "--json", help="One JSON document on stdout."),
    sample: int = typer.Option(20, help="Frames sampled for the depth range."),
) -> None:
    """Format, frame count, resolution, intrinsics, depth range and whether poses exist."""
    from rich.console import Console
    from rich.markdown import Markdown

    from dovsg.io import open_dataset
    from dovsg.io.summary import summarize, summary_markdown

    summary = summarize(open_dataset(path, format), sample_frames=sample)
    if as_json:
        emit_json(summary)
    else:
        Console().print(Markdown(summary_markdown(summary)))
