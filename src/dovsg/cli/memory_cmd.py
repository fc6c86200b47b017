"""Memory commands: ``show``, ``query``, ``history``, ``diff``, ``export``, ``bench relations``."""

from __future__ import annotations

from pathlib import Path

import typer

from dovsg.cli import app, bench_app
from dovsg.cli.common import emit_json, err_console, resolve_config

_VERSION = typer.Option(None, "--version", "-V", help="Version to read (default: the latest).")


@app.command("show")
def show(
    memory: Path = typer.Argument(..., help="A memory folder."),
    version: int = _VERSION,
    as_json: bool = typer.Option(False, "--json", help="The scene graph JSON."),
) -> None:
    """The scene graph as an indented tree of relations."""
    from dovsg.graph.export import tree_lines
    from dovsg.memory import MemoryStore

    store = MemoryStore(memory)
    info = store.info(version)
    graph = store.graph(info.version)
    if as_json:
        emit_json({"version": info.version, "graph": graph.to_dict()})
        return
    typer.echo(f"{memory} version {info.version}: {len(graph)} objects {graph.relation_counts()}")
    for line in tree_lines(graph):
        typer.echo(line)


@app.command("query")
def query(
    ctx: typer.Context,
    memory: Path = typer.Argument(..., help="A memory folder."),
    text: str = typer.Argument(..., help='What to find, e.g. "the mug on the table".'),
    version: int = _VERSION,
    limit: int = typer.Option(5, help="Candidates to list."),
    as_json: bool = typer.Option(False, "--json", help="One JSON document on stdout."),
) -> None:
    """Ranked objects for a phrase ("A on B": top-3 A x top-5 B, graph-linked pairs first)."""
    from dovsg.graph.query import query_objects
    from dovsg.memory import MemoryStore
    from dovsg.perception.text import build_text_encoder

    cfg = resolve_config(ctx)
    snap = MemoryStore(memory).load(version, keyframes=False)
    encoder = build_text_encoder(cfg.perception)
    result = query_objects(text, snap.objects, snap.graph, encoder, cfg.grounding, limit, cfg.graph)
    doc = {"version": snap.version, **result.to_dict()}
    if as_json:
        emit_json(doc)
        return
    p = result.parsed
    typer.echo(f"target {p.target!r}" + (f", {p.relation} {p.anchor!r}" if p.anchor else ""))
    for i, c in enumerate(result.candidates, 1):
        line = f"{i}. {c.label} ({c.id})  score {c.score:.3f}"
        if c.anchor:
            line += f"  with {c.anchor['label']} ({c.anchor['id']}), {c.distance_m:.2f} m"
            line += f", graph: {c.link or 'no link'}"
        typer.echo(line)


@app.command("history")
def history(
    memory: Path = typer.Argument(..., help="A memory folder."),
    as_json: bool = typer.Option(False, "--json", help="One JSON document on stdout."),
) -> None:
    """Every version with when it was written and what changed."""
    from dovsg.memory import MemoryStore

    hist = MemoryStore(memory).history()
    if as_json:
        emit_json({"versions": [h.to_dict() for h in hist]})
        return
    for h in hist:
        c = h.counts
        typer.echo(
            f"v{h.version}  {h.created}  {c.get('objects', 0)} objects, {c.get('edges', 0)} edges, "
            f"{c.get('keyframes', 0)} keyframes | +{c.get('objects_added', 0)} "
            f"-{c.get('objects_removed', 0)} ~{c.get('objects_changed', 0)} objects, "
            f"{c.get('edges_changed', 0)} edges changed  {h.message}"
        )


@app.command("diff")
def diff(
    memory: Path = typer.Argument(..., help="A memory folder."),
    v1: int = typer.Argument(..., help="Older version."),
    v2: int = typer.Argument(..., help="Newer version."),
    as_json: bool = typer.Option(False, "--json", help="One JSON document on stdout."),
) -> None:
    """Objects added, removed or changed and edges changed between two versions."""
    from dovsg.memory import MemoryStore
    from dovsg.memory.diff import diff_versions

    store = MemoryStore(memory)
    d = diff_versions(
        store.object_records(v1), store.graph(v1), store.object_records(v2), store.graph(v2)
    )
    if as_json:
        emit_json({"from": v1, "to": v2, **d})
        return
    o, e = d["objects"], d["edges"]
    for r in o["added"]:
        typer.echo(f"+ {r['label']} ({r['id']})")
    for r in o["removed"]:
        typer.echo(f"- {r['label']} ({r['id']})")
    for r in o["changed"]:
        moved = f", moved {r['moved_m']:.3f} m" if "moved_m" in r else ""
        typer.echo(f"~ {r['label']} ({r['id']}): {', '.join(r['what'])}{moved}")
    for r in e["changed"]:
        was, now = (
            f"{r['old_relation']} {r['old_parent']}",
            f"{r['new_relation']} {r['new_parent']}",
        )
        typer.echo(f"  {r['child']}: {was} -> {now}")
    for r in e["added"]:
        typer.echo(f"  {r['child']}: new edge {r['relation']} {r['parent']}")
    for r in e["removed"]:
        typer.echo(f"  {r['child']}: edge {r['relation']} {r['parent']} gone")
    if not any(o.values()) and not any(e.values()):
        typer.echo("no differences")


@app.command("export")
def export(
    memory: Path = typer.Argument(..., help="A memory folder."),
    out: Path = typer.Argument(..., help="Output file (or folder with --per-object)."),
    fmt: str = typer.Option("json", "--format", "-f", help="json | graphml | dot | ply"),
    version: int = _VERSION,
    colour_by: str = typer.Option("voxel", help="ply: voxel (observed colour) | object"),
    per_object: bool = typer.Option(False, help="ply: one file per object in the folder OUT."),
) -> None:
    """Export a version's graph (JSON, GraphML, DOT) or its objects as a coloured PLY cloud."""
    from dovsg.errors import DovsgError
    from dovsg.memory import MemoryStore
    from dovsg.memory.export import GRAPH_FORMATS, export_graph, export_ply

    store = MemoryStore(memory)
    if fmt == "ply":
        if colour_by not in ("voxel", "object"):
            raise DovsgError(f"--colour-by must be voxel or object, got {colour_by!r}")
        snap = store.load(version, keyframes=False)
        paths = export_ply(snap.objects, out, colour_by, per_object)
    elif fmt in GRAPH_FORMATS:
        paths = [export_graph(store.graph(store.info(version).version), out, fmt)]
    else:
        raise DovsgError(f"--format must be one of json, graphml, dot, ply; got {fmt!r}")
    err_console.print(f"wrote {len(paths)} file(s): {paths[0] if len(paths) == 1 else out}")


@bench_app.command("relations")
def bench_relations(
    ctx: typer.Context,
    out: Path = typer.Option(
        Path("benchmarks/results/relations.json"), "--json", help="Output JSON."
    ),
    layouts: int = typer.Option(8, help="Procedural layouts (with known relations) to score."),
    sim_rooms: int = typer.Option(
        8, help="Simulated rooms (2 of each type) for gt-object scores; 0 skips."
    ),
    mapped_rooms: int = typer.Option(
        4, help="Of those rooms, how many to also map and score (the first 4: one of each type)."
    ),
    sizes: str = typer.Option("50,200,1000", help="Object counts for the speed measurement."),
    seed: int = typer.Option(0, help="Seed of the layouts and rooms."),
    sga_trials: int = typer.Option(
        4, help="Change trials per level for local SGA after the update (0 skips)."
    ),
    sga_rooms: str = typer.Option("kitchen", help="Rooms of the SGA trials (one map each)."),
    sga_work_dir: Path = typer.Option(
        None, help="Keep (or reuse) the SGA trials' scans, memories and trials here."
    ),
    sga_from: Path = typer.Option(
        None, help="Take local SGA from a `dovsg bench changes` result JSON (same trials)."
    ),
) -> None:
    """Relation precision/recall (procedural layouts, simulated rooms), local SGA after
    change + update, and graph speed."""
    from dovsg.eval.benchio import bench_document, write_bench
    from dovsg.eval.relations_bench import markdown, run_relations_bench

    cfg = resolve_config(ctx)
    results = run_relations_bench(
        cfg,
        layouts=layouts,
        sim_rooms=sim_rooms,
        sizes=[int(s) for s in sizes.split(",") if s],
        seed=seed,
        mapped_rooms=mapped_rooms,
        sga_trials=sga_trials,
        sga_rooms=[r for r in sga_rooms.split(",") if r],
        sga_work_dir=sga_work_dir,
        sga_from=sga_from,
    )
    doc = bench_document("relations", results, cfg)
    json_path, md_path = write_bench(out, doc, markdown(results))
    err_console.print(f"wrote {json_path} and {md_path}")
    emit_json(doc)
