"""``dovsg robot ...``: check a robot description, run the simulated pick-and-place demo;
``dovsg bench robot``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from dovsg.cli import app, bench_app
from dovsg.cli.common import emit_json, err_console, resolve_config

robot_app = typer.Typer(
    help="The robot: its description file and the simulated mobile manipulator.",
    no_args_is_help=True,
)
app.add_typer(robot_app, name="robot")


@robot_app.command("check")
def check(
    ctx: typer.Context,
    path: Path = typer.Argument(
        None, help="Robot description (YAML/JSON); default: robot.description or the shipped one."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the parsed summary as JSON."),
) -> None:
    """Validate a robot description file and summarise it."""
    from dovsg.robot.description import load_description

    cfg = resolve_config(ctx)
    d = load_description(path or (cfg.robot.description or None))
    summary: dict[str, Any] = {
        "file": d.source,
        "name": d.name,
        "base_radius_m": d.base_radius_m,
        "camera": d.camera.to_dict(),
        "camera_mount": "wrist" if d.camera_to_gripper is not None else "base",
        "arm_dof": d.dof,
        "observation_poses": [o.name for o in d.observation_poses],
        "gripper_width_m": d.gripper_width_m,
        "reach_m": d.reach_m,
        "simulated": d.sim is not None,
    }
    if as_json:
        emit_json(summary)
    err_console.print(
        f"[green]ok[/] {d.source}: {d.name}, {len(d.observation_poses)} observation poses, "
        f"{d.camera.width}x{d.camera.height} {summary['camera_mount']} camera"
    )


@robot_app.command("demo")
def demo(
    ctx: typer.Context,
    out: Path = typer.Option(..., "--out", help="New folder for the observations and report."),
    seed: int = typer.Option(0, help="Seed of the odometry drift and depth noise."),
    width: int = typer.Option(320, help="Observation image width."),
    height: int = typer.Option(240, help="Observation image height."),
    as_json: bool = typer.Option(False, "--json", help="Print the report as JSON."),
) -> None:
    """Simulated pick-and-place: a mug from a table into a tray, observing before and after."""
    import numpy as np

    from dovsg.errors import DovsgError
    from dovsg.fsutil import atomic_write_json
    from dovsg.sim.robot_demo import START, pick_and_place, pick_place_world
    from dovsg.sim.sim_robot import SimRobot
    from dovsg.sim.world import SimWorld

    if (out / "report.json").exists():
        raise DovsgError(f"{out}: already holds a demo; choose a new folder")
    cfg = resolve_config(ctx)
    cfg.robot.observation_width, cfg.robot.observation_height = width, height
    with SimWorld(pick_place_world()) as world:
        world.settle(cfg.sim.settle_steps)
        robot = SimRobot(world, cfg=cfg, start=START, seed=seed)
        before = robot.capture_observations(out / "obs" / "start", "start")
        report = pick_and_place(robot, world)
        after = robot.capture_observations(out / "obs" / "after-place", "after-place")
        est, true = robot.base_pose(), robot.true_base_pose()
        doc = {
            **report.to_dict(),
            "seed": seed,
            "observations": [str(before.folder), str(after.folder)],
            "skipped_views": before.skipped + after.skipped,
            "base_pose_estimate": est.round(5).tolist(),
            "base_pose_true": true.round(5).tolist(),
            "odometry_error_m": round(float(np.linalg.norm(est[:2, 3] - true[:2, 3])), 4),
            "mug_position": world.object_pose("mug")[:3, 3].round(4).tolist(),
        }
        atomic_write_json(out / "report.json", doc)
    if as_json:
        emit_json(doc)
    colour = "green" if report.ok else "red"
    err_console.print(
        f"[{colour}]{'done' if report.ok else 'failed: ' + str(report.failed_step())}[/]; "
        f"odometry error {doc['odometry_error_m']} m; observations and report in {out}"
    )
    if not report.ok:
        raise typer.Exit(1)


@bench_app.command("robot")
def bench_robot(
    ctx: typer.Context,
    out: Path = typer.Option(Path("benchmarks/results/robot.json"), "--json", help="Output JSON."),
    seeds: int = typer.Option(200, help="Seeded robots per drift statistic."),
    pick_seeds: int = typer.Option(20, help="Seeded pick-and-place runs."),
    reloc: bool = typer.Option(
        True, "--reloc/--no-reloc", help="Also relocalise drifted observations (~1-2 min)."
    ),
) -> None:
    """Odometry drift per path, swept-collision/IK/capture speed, pick-and-place success,
    closed-loop relocalisation of drifted observations."""
    from dovsg.sim.robot_bench import run_bench

    doc = run_bench(resolve_config(ctx), out, seeds=seeds, pick_seeds=pick_seeds, reloc=reloc)
    emit_json(doc)
