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


@bench_app.command("skills")
def bench_skills(
    ctx: typer.Context,
    out: Path = typer.Option(Path("benchmarks/results/skills.json"), "--json", help="Output JSON."),
    seeds: int = typer.Option(5, help="Seeds per room."),
    rooms: str = typer.Option("office,kitchen", help="Comma-separated room types."),
    memory: str = typer.Option(
        "oracle",
        help="oracle (simulator memory, oracle relocalisation) | mapped (scan -> map -> "
        "memory store, the real update with relocalisation from the observations).",
    ),
    live_grasp: bool = typer.Option(False, "--live-grasp", help="Grasp from live perception."),
    work_dir: Path = typer.Option(None, help="Keep scans, memories and observations here."),
    frames: int = typer.Option(60, help="mapped: frames of each room's scan."),
    width: int = typer.Option(320, help="mapped: scan and observation image width."),
    height: int = typer.Option(240, help="mapped: scan and observation image height."),
) -> None:
    """nav / pick / place success of Go to -> Pick up -> Go to -> Place episodes on SimRobot,
    one chosen episode per room and seed (item 6's criteria on the simulator's truth)."""
    from dovsg.eval.benchio import bench_document, markdown_table, write_bench
    from dovsg.eval.skills import run_skills_bench

    cfg = resolve_config(ctx)
    if memory == "mapped":
        cfg.robot.observation_width, cfg.robot.observation_height = width, height
    names = tuple(r.strip() for r in rooms.split(",") if r.strip())
    results = run_skills_bench(
        cfg,
        rooms=names,
        seeds=seeds,
        memory=memory,
        work=work_dir,
        frames=frames,
        width=width,
        height=height,
        live=live_grasp,
    )
    doc = bench_document("skills", results, cfg)
    rows = [
        [
            e["room"],
            e["seed"],
            e.get("object"),
            e.get("target"),
            e.get("nav"),
            e.get("pick"),
            e.get("place"),
        ]
        for e in results["episodes"]
    ]
    head = (
        f"# Skills benchmark\n\nnav {results['nav']}, pick {results['pick']}, place "
        f"{results['place']} over {results['episodes_run']} episodes ({memory} memory, "
        f"relocalisation: {results['relocalisation']}, live grasp: {live_grasp}; no episode "
        f"found: {', '.join(results['no_episode']) or 'none'}).\n\nPer room: "
        + ", ".join(
            f"{r} nav {v['nav']:.2f} pick {v['pick']:.2f} place {v['place']:.2f}"
            for r, v in results["per_room"].items()
        )
        + "\n\n"
    )
    table = markdown_table(["room", "seed", "object", "target", "nav", "pick", "place"], rows)
    write_bench(out, doc, head + table + "\n")
    err_console.print(f"nav {results['nav']}, pick {results['pick']}, place {results['place']}")
    emit_json(doc)
