"""The cache of trial draws in a trial's folder: which version of the draw's checks made a
trial (``trial.json``'s ``draw_version``), and the draw seeds an executable draw rejected
before (``failed-draws.json``, keyed by those checks and the map). Stale entries expire, so a
change of the checks never leaves old draws in use. No simulation here: the long-term runner
reads it to decide which episode logs still hold."""

from __future__ import annotations

import json
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from dovsg.fsutil import atomic_write_json

# bump when a draw's checks change: cached failures expire and trials drawn before are drawn
# again (8: colour + support names; 9: a change must show in two views of its stop)
DRAW_VERSION = 9
FAILED_DRAWS = "failed-draws.json"


def current_trial(folder: Path) -> bool:
    """Does ``folder`` hold a trial drawn by this version's checks? A trial drawn by older
    checks is deleted with its change folder (so stale stops cannot linger) to be drawn again."""
    path = Path(folder) / "trial.json"
    if not path.is_file():
        return False
    try:
        version = json.loads(path.read_text(encoding="utf-8")).get("draw_version")
    except (OSError, ValueError):
        version = None
    if version == DRAW_VERSION:
        return True
    shutil.rmtree(folder)
    return False


def draw_key(nav_voxels: Sequence[Any] | None, nav_floor: Any = None) -> str:
    """What a cached rejection depends on besides the seed: the checks and the map."""
    if nav_voxels is None:
        return f"v{DRAW_VERSION}"
    key = f"v{DRAW_VERSION}:{len(nav_voxels)}:{sum(len(v) for v in nav_voxels)}"
    return key if nav_floor is None else f"{key}:{len(nav_floor)}"


def failed_draws(out: Path, key: str) -> dict[str, dict[str, int]]:
    """draw seed -> the rejections that ended it, cached in the trial's folder by an earlier
    run of the same draw on the same map (each retry of an executable draw costs seconds)."""
    try:
        data = json.loads((out / FAILED_DRAWS).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    if data.get("key") != key:
        return {}
    rejected = data.get("rejected", {})
    return {
        str(k): {str(r): int(n) for r, n in v.items()}
        for k, v in rejected.items()
        if isinstance(v, dict)
    }


def save_failed_draws(out: Path, key: str, failed: dict[str, dict[str, int]]) -> None:
    atomic_write_json(out / FAILED_DRAWS, {"key": key, "rejected": failed})


__all__ = [
    "DRAW_VERSION",
    "FAILED_DRAWS",
    "current_trial",
    "draw_key",
    "failed_draws",
    "save_failed_draws",
]
