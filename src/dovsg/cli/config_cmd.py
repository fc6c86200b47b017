"""``dovsg config``: every parameter, its value and where its default comes from."""

from __future__ import annotations

import typer

from dovsg.cli import app
from dovsg.cli.common import emit_json, resolve_config


@app.command("config")
def show_config(
    ctx: typer.Context,
    as_json: bool = typer.Option(False, "--json", help="The resolved config as JSON."),
    sources: bool = typer.Option(False, "--sources", help="List each parameter with its source."),
) -> None:
    """Print the resolved configuration (defaults + --config file + --set overrides)."""
    cfg = resolve_config(ctx)
    if as_json:
        emit_json(cfg.describe() if sources else cfg.to_dict())
        return
    from rich.console import Console
    from rich.table import Table

    table = Table("parameter", "value", "source", "meaning")
    for row in cfg.describe():
        table.add_row(row["key"], repr(row["value"]), row["source"], row["doc"])
    Console().print(table)
