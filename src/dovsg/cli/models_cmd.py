"""``dovsg models check|download`` and ``dovsg bench perception``."""

from __future__ import annotations

from pathlib import Path

import typer

from dovsg.cli import app, bench_app
from dovsg.cli.common import emit_json, err_console, resolve_config
from dovsg.config import Config

models_app = typer.Typer(help="Perception models: what is configured, whether it loads, download.")
app.add_typer(models_app, name="models")


def _config(ctx: typer.Context, config: str | None) -> Config:
    if config is None:
        return resolve_config(ctx)
    obj = ctx.find_root().obj or {}
    return Config.load(config).apply_overrides(obj.get("overrides", []))


@models_app.command("check")
def check(
    ctx: typer.Context,
    config: str = typer.Option(None, "--config", help="Config file (else the global --config)."),
    load: bool = typer.Option(True, "--load/--no-load", help="Try to load each model."),
    as_json: bool = typer.Option(False, "--json", help="One JSON document on stdout."),
) -> None:
    """Which back ends are configured, where their weights are, whether they load, and where.

    Exit status 1 when a configured model does not load.
    """
    from rich.console import Console
    from rich.table import Table

    from dovsg.perception.models import check_models

    cfg = _config(ctx, config)
    rows = check_models(cfg.perception, load=load)
    if as_json:
        emit_json({"perception_backend": cfg.perception.backend, "stages": rows})
    else:
        table = Table(title=f"perception models (perception.backend={cfg.perception.backend})")
        for col in ("stage", "back end", "model", "weights", "loads", "device / error"):
            table.add_column(col, overflow="fold")
        for r in rows:
            where = r["path"] or ("via encoder" if r["kind"] == "encoder" else "not downloaded")
            loads = "-" if "loads" not in r else ("yes" if r["loads"] else "no")
            detail = r.get("device", "") if r.get("loads") else r.get("error", "")
            if r.get("half"):
                detail += " fp16"
            table.add_row(r["stage"], r["backend"], r["model"] or "-", where, loads, detail)
        Console().print(table)
    if load and not all(r["loads"] for r in rows):
        raise typer.Exit(1)


@models_app.command("download")
def download(
    ctx: typer.Context,
    name: str = typer.Argument(
        ..., help="detector | segmenter | encoder | tagger (the configured model) or a hub id."
    ),
    to: Path = typer.Option(..., "--to", help="Folder to write the snapshot into."),
) -> None:
    """Download a model snapshot from the Hugging Face hub (needs internet).

    Then point the config at it, e.g. ``--set perception.detector_model=DIR``.
    """
    from dovsg.perception.models import STAGE_MODELS, download_model

    cfg = resolve_config(ctx)
    path = download_model(name, to, cfg.perception)
    key = STAGE_MODELS.get(name, "<stage>_model")
    err_console.print(f"downloaded to {path}; use it with --set perception.{key}={path}")


@bench_app.command("perception")
def bench_perception(
    ctx: typer.Context,
    json_out: Path = typer.Option(..., "--json", help="Output JSON (a .md table beside it)."),
    images: int = typer.Option(5, help="Timed images (plus one warm-up)."),
    models: str = typer.Option(
        "auto",
        help="configured | tiny | full-random (published architectures, random weights) | "
        "auto (configured, else tiny random-weight models).",
    ),
    frames: str = typer.Option(
        None, "--frames", help="Scan folder to take images from (default: the shared kitchen)."
    ),
    threads: int = typer.Option(0, help="torch CPU threads (0: torch's default)."),
) -> None:
    """Seconds per image for each perception stage with the configured models on this machine."""
    from dovsg.eval.benchio import bench_document, markdown_table, write_bench
    from dovsg.perception.models import bench_perception as run

    cfg = resolve_config(ctx)
    results = run(cfg, images=images, models=models, source=frames, threads=threads)
    if results["configured_load_error"]:
        err_console.print(
            f"configured models did not load ({results['configured_load_error']}); "
            "timed tiny random-weight models instead"
        )
    doc = bench_document("perception", results, cfg)
    rows = [[stage, secs] for stage, secs in results["seconds_per_image"].items()]
    md = (
        f"# dovsg bench perception\n\ndevice `{results['device']}`, weights "
        f"`{results['weights']}`, {results['torch_threads']} torch threads, "
        f"{results['images']} images {results['image_size']} from "
        f"{results['image_source']}, {results['detections_per_image']:.1f} detections/image\n\n"
        + markdown_table(["stage", "seconds per image"], rows)
    )
    write_bench(json_out, doc, md)
    err_console.print(f"wrote {json_out} and {json_out.with_suffix('.md')}")
