"""``dovsg demo``: the embedded end-to-end job (no downloads)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from dovsg.cli import app
from dovsg.cli.common import emit_json, err_console, resolve_config


class RichListener:
    """One line per stage on stderr: a spinner with the elapsed time while it runs."""

    def __init__(self, progress: Any) -> None:
        self.progress = progress
        self.task: Any = None

    def begin(self, index: int, total: int, text: str) -> None:
        self.task = self.progress.add_task(f"[{index}/{total}] {text}", total=1)

    def end(self, index: int, total: int, text: str, seconds: float, ok: bool) -> None:
        mark = "[green]done[/]" if ok else "[red]failed[/]"
        self.progress.update(
            self.task,
            completed=1,
            description=f"[{index}/{total}] {text}: {mark} ({seconds:.0f} s)",
        )


@app.command("demo")
def demo(
    ctx: typer.Context,
    runs_dir: Path = typer.Option(Path("runs"), "--runs-dir", help="Where run folders go."),
    room: str = typer.Option("kitchen", help="kitchen | living_room | office | bedroom"),
    seed: int = typer.Option(0, help="Room seed."),
    trial: int = typer.Option(
        1, help="Which executable trial of the seed to run (kitchen seed 0: 1 completes both)."
    ),
    frames: int = typer.Option(60, help="Frames of the simulated scan."),
    width: int = typer.Option(320, help="Image width."),
    height: int = typer.Option(240, help="Image height."),
    execute: bool = typer.Option(
        True, "--execute/--no-execute", help="Run the tasks on the simulated robot."
    ),
    recording: bool = typer.Option(
        True, "--recording/--no-recording", help="Write the rerun recording (extra viz)."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the report as JSON on stdout."),
) -> None:
    """Scan, map, change the room, run a two-task instruction with memory updates; write
    runs/<run-id>/ with report.md|json, pictures and a rerun recording."""
    import logging

    from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    from dovsg.demo import DemoOptions, run_demo

    logging.getLogger("dovsg.demo").setLevel(logging.WARNING)
    opts = DemoOptions(
        room=room,
        seed=seed,
        trial=trial,
        frames=frames,
        width=width,
        height=height,
        execute=execute,
        recording=recording,
    )
    columns = (SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn())
    with Progress(*columns, console=err_console, transient=False) as progress:
        path, report = run_demo(resolve_config(ctx), runs_dir, opts, RichListener(progress))
    if as_json:
        emit_json(report)
    colour = {"ok": "green", "partial": "yellow"}.get(report["status"], "red")
    lines = [
        f"[{colour}]demo {report['status']}[/] in {sum(report['timings_s'].values()):.0f} s: "
        + report["summary"]
    ]
    lines += [f"  [red]failed[/] {f['stage']}: {f['message']}" for f in report["failures"]]
    lines += [
        f"  report     {path / 'report.md'} (and report.json)",
        "  pictures   " + ", ".join(str(path / p) for p in report["pictures"].values()),
        f"  recording  {path / report['recording']} (rerun {path / report['recording']})"
        if report["recording"]
        else "  recording  none",
        f"  memory     {report['memory']['path']} ({len(report['memory']['versions'])} versions)",
    ]
    err_console.print("\n".join(lines))
    if report["status"] == "failed":
        raise typer.Exit(1)
