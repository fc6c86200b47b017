"""What ``dovsg info`` says about a dataset."""

from __future__ import annotations

from typing import Any

import numpy as np

from dovsg.io.base import DatasetReader


def summarize(reader: DatasetReader, sample_frames: int = 20) -> dict[str, Any]:
    """Format, frame count, resolution, intrinsics, depth range (sampled), poses."""
    n = len(reader)
    intr = reader.intrinsics
    picks = np.unique(np.linspace(0, n - 1, num=min(n, sample_frames)).round().astype(int))
    lo, hi, medians, valid = np.inf, 0.0, [], []
    for i in picks:
        frame = reader.frame(int(i))
        d = frame.depth[frame.valid_depth]
        valid.append(d.size / frame.depth.size)
        if d.size:
            lo, hi = min(lo, float(d.min())), max(hi, float(d.max()))
            medians.append(float(np.median(d)))
    return {
        "path": str(reader.root),
        "format": reader.format_name,
        "frames": n,
        "width": intr.width,
        "height": intr.height,
        "intrinsics": intr.to_dict(),
        "depth_range_m": None if not medians else [round(lo, 4), round(hi, 4)],
        "depth_median_m": None if not medians else round(float(np.median(medians)), 4),
        "valid_depth_fraction": round(float(np.mean(valid)), 4),
        "depth_sampled_frames": len(picks),
        "has_poses": bool(reader.has_poses),
    }


def summary_markdown(s: dict[str, Any]) -> str:
    i = s["intrinsics"]
    rng = s["depth_range_m"]
    lines = [
        f"| dataset | `{s['path']}` |",
        "|---|---|",
        f"| format | {s['format']} |",
        f"| frames | {s['frames']} |",
        f"| resolution | {s['width']}x{s['height']} |",
        f"| intrinsics | fx {i['fx']:.2f}, fy {i['fy']:.2f}, cx {i['cx']:.2f}, cy {i['cy']:.2f} |",
        f"| depth range | {'none' if rng is None else f'{rng[0]:.3f}-{rng[1]:.3f} m'} "
        f"(median {s['depth_median_m']}, {s['depth_sampled_frames']} frames sampled) |",
        f"| valid depth | {100 * s['valid_depth_fraction']:.1f} % of pixels |",
        f"| poses | {'yes' if s['has_poses'] else 'no'} |",
    ]
    return "\n".join(lines) + "\n"
