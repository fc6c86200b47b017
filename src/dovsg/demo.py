"""The main job behind ``make demo``.

Today it generates the embedded synthetic RGB-D fixture, writes it as a native scan, reads it
back through the dataset readers and reports what it found. Later stages (mapping, the scene
graph, scene changes, tasks) extend this orchestration; it never needs a download.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from dovsg.config import Config
from dovsg.fsutil import atomic_write_json, atomic_write_text
from dovsg.runs import RunRecorder

log = logging.getLogger(__name__)


def run_demo(config: Config, runs_dir: Path, frames: int = 12) -> tuple[Path, dict[str, Any]]:
    from dovsg.fixtures import LABELS, synthetic_scan
    from dovsg.io import NativeScanWriter, open_dataset
    from dovsg.io.summary import summarize, summary_markdown

    rec = RunRecorder("demo", config, runs_dir=runs_dir)
    scan_dir = rec.path / "scan"
    with rec.stage("generate_scan"):
        scan_frames, masks = synthetic_scan(n_frames=frames)
        with NativeScanWriter(scan_dir, meta={"source": "dovsg synthetic fixture"}) as writer:
            for f, m in zip(scan_frames, masks, strict=True):
                writer.add(f, gt_mask=m)
            writer.set_gt_instances({k: {"label": v} for k, v in LABELS.items()})
    log.info("wrote %d synthetic frames to %s", frames, scan_dir)
    with rec.stage("info"):
        summary = summarize(open_dataset(scan_dir))
    report = {
        "run_id": rec.run_id,
        "scan": summary,
        "stages": ["generate_scan", "info"],
        "timings_s": dict(rec.timings),
    }
    md = (
        "# dovsg demo\n\n"
        "Embedded synthetic room scan (ray-cast, no downloads), read back through the dataset "
        "readers.\n\n"
        + summary_markdown(summary)
        + "\n## Timings\n\n| stage | seconds |\n|---|---|\n"
        + "".join(f"| {k} | {v:.3f} |\n" for k, v in rec.timings.items())
    )
    atomic_write_json(rec.path / "report.json", report)
    atomic_write_text(rec.path / "report.md", md)
    rec.finish(extra={"report": "report.md"})
    return rec.path, report
