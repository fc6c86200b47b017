"""``dovsg sim ...``: the simulator world (scan, change, trials, show) and ``dovsg bench sim``."""

from __future__ import annotations

from pathlib import Path

import typer

from dovsg.cli import app, bench_app
from dovsg.cli.common import emit_json, err_console, resolve_config

sim_app = typer.Typer(
    help="Simulated homes (PyBullet): scans with ground truth, scene changes, trials.",
    no_args_is_help=True,
)
app.add_typer(sim_app, name="sim")


@sim_app.command("scan")
def scan(
    ctx: typer.Context,
    room: str = typer.Option("kitchen", help="kitchen | living_room | office | bedroom"),
    seed: int = typer.Option(0, help="World and trajectory seed."),
    out: Path = typer.Option(..., "--out", help="New run folder (a native scan folder + gt/)."),
    frames: int = typer.Option(None, help="Frames of the scan (default: sim.frames)."),
    width: int = typer.Option(None, help="Image width (default: sim.width)."),
    height: int = typer.Option(None, help="Image height (default: sim.height)."),
    area: float = typer.Option(None, help="Floor area in m2 (default: sim.area_m2)."),
    noise: bool = typer.Option(
        None, "--noise/--no-noise", help="Depth noise model (default: sim.depth_noise)."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print a summary as JSON."),
) -> None:
    """Generate a room, let physics settle, and scan it with a hand-held camera."""
    from dovsg.sim.scan import read_manifest, scan_room

    path = scan_room(
        room,
        seed,
        out,
        resolve_config(ctx),
        frames=frames,
        width=width,
        height=height,
        area_m2=area,
        noise=noise,
    )
    if as_json:
        emit_json({"run": str(path), **read_manifest(path)})
    err_console.print(f"[green]scanned[/] {room} (seed {seed}) into {path}")


@sim_app.command("change")
def change(
    ctx: typer.Context,
    run: Path = typer.Argument(..., help="Run folder made by `dovsg sim scan`."),
    level: str = typer.Option(..., help="minor | appearance | positional"),
    seed: int = typer.Option(0, help="Seed of the change."),
    as_json: bool = typer.Option(
        False, "--json", help="Print the ground-truth change list as JSON."
    ),
) -> None:
    """Apply one scene change to the newest state of RUN; writes RUN/changes/N/."""
    import json

    from dovsg.sim.changes import apply_change

    folder = apply_change(run, level, seed, resolve_config(ctx))
    entries = json.loads((folder / "change.json").read_text(encoding="utf-8"))
    if as_json:
        emit_json({"folder": str(folder), "changes": entries})
    for e in entries:
        err_console.print(
            f"{e['kind']}: {e['label']} ({e['object']}) "
            f"{e.get('old_parent')} -> {e.get('new_parent')}"
        )
    err_console.print(f"[green]change written[/] to {folder}")


@sim_app.command("trials")
def trials(
    ctx: typer.Context,
    run: Path = typer.Argument(..., help="Run folder made by `dovsg sim scan`."),
    level: str = typer.Option(..., help="minor | appearance | positional"),
    count: int = typer.Option(1, help="Trials to generate."),
    seed: int = typer.Option(0, help="Seed of the first draw."),
    as_json: bool = typer.Option(False, "--json", help="Print the trials as JSON."),
) -> None:
    """Generate long-term two-task trials (RUN/trials/<level>-<k>/)."""
    import json

    from dovsg.sim.trials import generate_trials

    paths = generate_trials(run, level, count, seed, resolve_config(ctx))
    docs = [json.loads(p.read_text(encoding="utf-8")) for p in paths]
    if as_json:
        emit_json({"trials": [str(p) for p in paths], "documents": docs})
    for d in docs:
        err_console.print(d["instruction"])


@sim_app.command("show")
def show(
    ctx: typer.Context,
    run: Path = typer.Argument(..., help="Run folder made by `dovsg sim scan`."),
    out: Path = typer.Option(None, "--out", help="PNG to write (default RUN/show.png)."),
    change_index: int = typer.Option(None, "--change", help="Show the state after change N."),
) -> None:
    """Write a PNG: labelled top view of the world and a few camera views."""
    from dovsg.sim.show import show_run

    path = show_run(run, out, resolve_config(ctx), change_index)
    err_console.print(f"[green]picture written[/] to {path}")


@bench_app.command("sim")
def bench_sim(
    ctx: typer.Context,
    out: Path = typer.Option(Path("benchmarks/results/sim.json"), "--json", help="Output JSON."),
    frames: int = typer.Option(20, help="Frames rendered per resolution."),
    room: str = typer.Option("kitchen", help="Room type to time."),
) -> None:
    """Simulator speed: frames per second at 320x240 and 640x480, seconds to generate a room."""
    from dovsg.sim.bench import run_bench

    doc = run_bench(resolve_config(ctx), out, frames=frames, room=room)
    emit_json(doc)
