"""``dovsg run MEMORY INSTRUCTION --sim RUN``: a language task in the simulator, end to end."""

from __future__ import annotations

from pathlib import Path

import typer

from dovsg.cli import app
from dovsg.cli.common import emit_json, err_console, resolve_config


def _start(text: str | None) -> tuple[float, float, float] | None:
    if not text:
        return None
    try:
        x, y, yaw = (float(v) for v in text.split(","))
    except ValueError:
        raise typer.BadParameter(f"--start wants x,y,yaw (metres, radians), got {text!r}") from None
    return x, y, yaw


@app.command("run")
def run(
    ctx: typer.Context,
    memory: Path = typer.Argument(
        ..., help="Memory store; mapped from the run's scan first when it does not exist."
    ),
    instruction: str = typer.Argument(..., help="What the robot should do, in plain English."),
    sim: Path = typer.Option(..., "--sim", help="Simulator run folder (dovsg sim scan RUN)."),
    static: bool = typer.Option(
        False, "--static", help="Baseline: no memory updates, no relocalisation (odometry)."
    ),
    live_grasp: bool = typer.Option(
        None,
        "--live-grasp/--memory-grasp",
        help="Grasp from what the robot sees now (default) or from the memory's points.",
    ),
    backend: str = typer.Option(
        None, "--planner", "-b", help="rules | local | openai (default: planner.backend)."
    ),
    perception: str = typer.Option("oracle", help="Perception back end for the new views."),
    start: str = typer.Option(None, help="Start pose x,y,yaw; default: a seeded free cell."),
    seed: int = typer.Option(0, help="Seeds the start pose and the robot's odometry drift."),
    log: Path = typer.Option(
        None, "--log", help="Episode JSON (default: RUN/episodes/<time>.json)."
    ),
    as_json: bool = typer.Option(False, "--json", help="Only the episode JSON on stdout."),
) -> None:
    """Plan the instruction, execute it on the simulated robot with memory updates (new
    memory versions in MEMORY), print what happened and write the episode log."""
    from datetime import UTC, datetime

    from dovsg.fsutil import atomic_write_json
    from dovsg.robot.pipeline_updater import load_store_memory
    from dovsg.robot.task import episode_text, run_task
    from dovsg.sim.robot_session import ensure_memory, open_run_world, place_robot

    cfg = resolve_config(ctx)
    mapped = ensure_memory(sim, memory, cfg, perception)
    if mapped is not None:
        err_console.print(
            f"mapped {sim} into {memory}: {mapped['objects']} objects, {mapped['frames']} frames"
        )
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    out = log or sim / "episodes" / f"{stamp}.json"
    work = out.with_suffix("")
    with open_run_world(sim) as world:
        robot, profile = place_robot(
            world, load_store_memory(memory, cfg), cfg, start=_start(start), seed=seed
        )
        doc = run_task(
            memory,
            robot,
            instruction,
            cfg,
            work,
            static=static,
            live_grasp=live_grasp,
            perception=perception,
            planner=backend,
            profile=profile,
        )
        doc["sim"] = {"run": str(sim), "seed": seed, "held_at_end": robot.held_object}
    atomic_write_json(out, doc)
    if as_json:
        emit_json(doc)
    else:
        typer.echo(episode_text(doc))
    err_console.print(f"episode log: {out}")
