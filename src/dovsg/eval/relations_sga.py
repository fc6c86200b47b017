"""Local scene-graph accuracy for ``dovsg bench relations``: from the change benchmark's trials,
run here or read from a ``dovsg bench changes`` result."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from dovsg.config import Config

log = logging.getLogger(__name__)


def score_local_sga(
    cfg: Config, rooms: list[str], trials: int, seed: int, work_dir: Path | None
) -> dict[str, Any] | None:
    """Local SGA per level from the change benchmark's trials (None when ``trials`` is 0)."""
    if trials <= 0:
        return None
    from dovsg.eval.change_bench import run_change_bench

    res = run_change_bench(
        cfg,
        rooms,
        ["minor", "appearance", "positional"],
        trials,
        frames=60,
        width=320,
        height=240,
        seed=seed,
        work_dir=work_dir,
        progress=lambda m: log.info("relations bench sga: %s", m),
        keyframe_stride=1,
    )
    return _sga_block(res, rooms)


def _sga_block(res: dict[str, Any], rooms: list[str]) -> dict[str, Any]:
    return {
        "sga": res["local_sga"],
        "trials": res["trials"],
        "rooms": rooms,
        "scda": res["scda"],
        "per_trial": [
            {k: r[k] for k in ("room", "level", "trial", "sga") if k in r} for r in res["records"]
        ],
    }


def local_sga_of_changes(path: Path) -> dict[str, Any]:
    """The local SGA a ``dovsg bench changes`` result holds (the same trials and updates; the
    relations benchmark then need not run them again)."""
    import json

    from dovsg.errors import DatasetError

    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
        res = doc.get("results", doc)
        block = _sga_block(res, list(res["rooms"]))
    except (OSError, ValueError, KeyError, AttributeError) as exc:
        raise DatasetError(path, f"not a bench changes result with local SGA ({exc})") from None
    block["source"] = str(path)
    block["source_git"] = doc.get("machine", {}).get("git") if isinstance(doc, dict) else None
    return block


__all__ = ["local_sga_of_changes", "score_local_sga"]
