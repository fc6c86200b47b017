"""``dovsg poses``, ``dovsg bench geometry`` and ``dovsg bench odometry``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from dovsg.cli import app, bench_app
from dovsg.cli.common import emit_json, err_console, resolve_config


def _read_transform(path: Path) -> Any:
    import json

    import numpy as np

    from dovsg.errors import DatasetError
    from dovsg.geometry.transforms import is_rigid

    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise DatasetError(path, f"cannot read the floor transform ({exc.strerror})") from None
    try:
        data = json.loads(text) if path.suffix == ".json" else np.loadtxt(path.open())
        m = np.asarray(data, dtype=np.float64)
    except (ValueError, json.JSONDecodeError) as exc:
        raise DatasetError(path, f"not a 4x4 matrix ({exc})") from None
    if m.shape != (4, 4) or not is_rigid(m, atol=1e-4):
        raise DatasetError(path, f"floor transform must be a rigid 4x4 matrix, got {m.shape}")
    return m


@app.command("poses")
def poses(
    ctx: typer.Context,
    path: str = typer.Argument(..., help="A scan folder (any supported layout)."),
    out: Path = typer.Option(..., "--out", help="Native scan folder to write with the poses."),
    frames: str = typer.Option(None, "--frames", help="START:STOP:STRIDE of the frames to use."),
    format: str = typer.Option(None, "--format", help="Skip detection and read as this layout."),
    floor_transform: Path = typer.Option(
        None, "--floor-transform", help="4x4 world -> floor-aligned matrix (text or JSON)."
    ),
    as_json: bool = typer.Option(False, "--json", help="One JSON summary on stdout."),
) -> None:
    """Estimate camera poses (RGB-D odometry + loop closure), floor-align, write a scan."""
    from dovsg.io import open_dataset
    from dovsg.slam.scan_poses import estimate_scan_poses, write_posed_scan

    cfg = resolve_config(ctx)
    reader = open_dataset(path, format)
    transform = _read_transform(floor_transform) if floor_transform else None
    err_console.print(f"tracking {path} ...")
    result = estimate_scan_poses(reader, cfg, frames, transform)
    index = write_posed_scan(reader, result, out)
    summary = {
        "out": str(index.parent),
        "frames": len(result.indices),
        "keyframes": len(result.trajectory.keyframes),
        "loop_edges": result.trajectory.loop_edges,
        "tracking_failures": result.trajectory.tracking_failures,
        "floor_transform": result.floor_transform.tolist(),
        "camera_height_m": None if result.floor is None else result.floor.camera_height_m,
    }
    if as_json:
        emit_json(summary)
    else:
        err_console.print(
            f"wrote {summary['frames']} posed frames to {index.parent} "
            f"({summary['keyframes']} keyframes, {summary['loop_edges']} loop/local edges)"
        )


@bench_app.command("geometry")
def bench_geometry(
    ctx: typer.Context,
    json_out: Path = typer.Option(..., "--json", help="Write the results JSON here."),
    voxels: int = typer.Option(1_000_000, help="Voxels per set for union/difference."),
    repeats: int = typer.Option(3, help="Best of this many runs."),
) -> None:
    """Voxel hash speed: a 640x480 frame, 1M-voxel set algebra, 27-neighbour lookups."""
    from dovsg.eval.benchio import bench_document, markdown_table, write_bench
    from dovsg.geometry.bench import run_geometry_bench

    cfg = resolve_config(ctx)
    res = run_geometry_bench(cfg.voxel.size_m, voxels, repeats)
    md = "# Geometry: voxel hash\n\n" + markdown_table(
        ["operation", "wall s", "CPU s", "rate (wall)"],
        [
            [
                "voxelise 640x480 frame",
                res["voxelise_frame_s"],
                res["voxelise_frame_cpu_s"],
                f"{res['voxelise_points_per_s']:.3g} pts/s",
            ],
            [f"union of 2 x {voxels} voxels", res["union_s"], res["union_cpu_s"], ""],
            [
                f"difference of 2 x {voxels} voxels",
                res["difference_s"],
                res["difference_cpu_s"],
                "",
            ],
            [
                f"membership of {voxels} keys",
                res["membership_s"],
                res["membership_cpu_s"],
                f"{res['membership_queries_per_s']:.3g} /s",
            ],
            [
                f"27-neighbour test of {voxels} voxels",
                res["neighbour27_s"],
                res["neighbour27_cpu_s"],
                f"{res['neighbour27_queries_per_s']:.3g} /s",
            ],
        ],
    )
    doc = bench_document("geometry", res, cfg)
    write_bench(json_out, doc, md)
    emit_json(doc)


@bench_app.command("odometry")
def bench_odometry(
    ctx: typer.Context,
    data: str = typer.Option(..., "--data", help="A scan folder with ground-truth poses."),
    frames: str = typer.Option("0:600:2", "--frames", help="START:STOP:STRIDE."),
    json_out: Path = typer.Option(..., "--json", help="Write the results JSON here."),
    baseline: bool = typer.Option(True, help="Also run plain frame-to-frame odometry."),
    parallel: bool = typer.Option(False, help="Run the method and the baseline at once."),
) -> None:
    """ATE RMSE (after rigid alignment), frames/s and peak memory of pose estimation."""
    from dovsg.eval.benchio import bench_document, write_bench
    from dovsg.io import open_dataset
    from dovsg.slam.bench import odometry_markdown, run_odometry_bench

    cfg = resolve_config(ctx)
    res = run_odometry_bench(open_dataset(data), frames, cfg.odometry, baseline, parallel)
    doc = bench_document("odometry", res, cfg)
    write_bench(json_out, doc, odometry_markdown(res))
    emit_json(doc)
