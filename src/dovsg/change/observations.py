"""Reading and relocalising the observation folders of an update, and the memory's
relocaliser (its stored keyframe index and every update's part)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from dovsg.change.reloc_index import concat_databases
from dovsg.config import Config
from dovsg.errors import DatasetError, DovsgError
from dovsg.perception.base import Detection
from dovsg.types import RGBDFrame

RELOC_EXTRA = "reloc"  # the stored extra holding the keyframe index (its parts: reloc.<version>)

FramePerception = Callable[[RGBDFrame], list[Detection]]


# ---- observation folders ----------------------------------------------------------------
def observation_folders(obs_dir: str | Path) -> list[Path]:
    """``obs_dir`` itself when it is a scan folder, else its scan sub-folders (sorted)."""
    root = Path(obs_dir)
    if (root / "scan.json").is_file():
        return [root]
    if not root.is_dir():
        raise DatasetError(root, "no such observation folder")
    subs = sorted(p for p in root.iterdir() if (p / "scan.json").is_file())
    if not subs:
        raise DatasetError(root, "neither an observation folder (scan.json) nor a folder of them")
    return subs


@dataclass
class Observation:
    """One stop's views (poses stripped: they come from relocalisation) and its perception."""

    folder: Path
    views: list[RGBDFrame]
    perceive: FramePerception | None


def read_observations(
    obs_dir: str | Path, cfg: Config, perception: str | None = "oracle"
) -> list[Observation]:
    from dovsg.io import open_dataset
    from dovsg.mapping.run import build_perception

    out = []
    for folder in observation_folders(obs_dir):
        reader = open_dataset(folder)
        views = [reader.frame(i).with_pose(None) for i in range(len(reader))]
        if not views:
            raise DatasetError(folder, "the observation holds no views")
        perceive = None if perception is None else build_perception(perception, reader, cfg)
        out.append(Observation(folder, views, perceive))
    return out


def relocalise_observations(
    observations: Sequence[Observation],
    relocaliser: Any,
    fallback: Callable[[Sequence[RGBDFrame]], tuple[list[RGBDFrame], dict[str, Any]] | None]
    | None = None,
) -> tuple[list[RGBDFrame], list[dict[str, Any]], str | None]:
    """Posed views of every observation, the relocalisation summaries, and the first failure.

    ``fallback`` (views -> posed views and a summary, or None) poses an observation whose
    relocalisation failed; its summary goes under ``fallback`` and the observation counts as
    relocalised (``ok``)."""
    posed: list[RGBDFrame] = []
    summaries = []
    failure = None
    for obs in observations:
        res = relocaliser.relocalise(obs.views)
        summary = {"observation": obs.folder.name, **res.to_dict()}
        summaries.append(summary)
        got = fallback(obs.views) if not res.ok and fallback is not None else None
        if got is not None:
            posed += got[0]
            summary["fallback"] = got[1]
            summary["ok"] = True
            continue
        if not res.ok:
            failure = failure or (
                f"{obs.folder}: relocalisation failed ({res.failure.reason.value}: "
                f"{res.failure.message})"
            )
            continue
        posed += [v.with_pose(p) for v, p in zip(obs.views, res.camera_poses, strict=True)]
    return posed, summaries, failure


def reloc_summary(summaries: list[dict[str, Any]]) -> dict[str, Any]:
    """The change report's ``relocalisation`` entry: ok, worst fitness/rmse, per observation."""
    ok = all(s.get("ok") for s in summaries)
    fit = [s["fitness"] for s in summaries if "fitness" in s]
    rmse = [s["rmse"] for s in summaries if "rmse" in s]
    return {
        "ok": ok,
        "fitness": min(fit) if fit else None,
        "rmse": max(rmse) if rmse else None,
        "observations": summaries,
    }


# ---- the memory -------------------------------------------------------------------------
def reloc_parts(extras: dict[str, Any]) -> list[str]:
    """Names of the per-update index parts (``reloc.<version>``), in version order."""
    pre = RELOC_EXTRA + "."
    names = [k for k in extras if k.startswith(pre) and k[len(pre) :].isdigit()]
    return sorted(names, key=lambda k: int(k[len(pre) :]))


def relocaliser_for(snapshot: Any, cfg: Config) -> Any:
    """The stored keyframe database, with every update's part appended (built from the
    keyframes when the memory has none)."""
    from dovsg.slam.reloc import FeatureRelocaliser, KeyframeDatabase

    extra = snapshot.extras.get(RELOC_EXTRA)
    if extra is None and not snapshot.keyframes:
        return NoKeyframes()
    if extra is not None:
        # the memory loads extras read-only: the database can view them without a copy
        db = KeyframeDatabase.from_arrays(*extra, copy=False)
        parts = [
            KeyframeDatabase.from_arrays(*snapshot.extras[k], copy=False)
            for k in reloc_parts(snapshot.extras)
        ]
        db = concat_databases(db, parts)
    else:
        frames = [k.to_frame(i) for i, k in enumerate(snapshot.keyframes)]
        db = KeyframeDatabase.build(frames, cfg.reloc)
    return FeatureRelocaliser(db, stop_reloc_config(cfg))


def stop_reloc_config(cfg: Config) -> Any:
    """``cfg.reloc`` with the update's ICP fitness threshold (``change.reloc_min_icp_fitness``)."""
    return replace(cfg.reloc, min_icp_fitness=cfg.change.reloc_min_icp_fitness)


def _base_of(db: Any, n: int) -> Any:
    """``db`` itself (built from all ``n`` stored keyframes), checked."""
    if len(db) != n:
        raise DovsgError(f"relocalisation index holds {len(db)} keyframes, the memory {n}")
    return db


class NoKeyframes:
    """The relocaliser of a memory without keyframes: every observation is refused."""

    def relocalise(self, views: Sequence[RGBDFrame], prior: Any = None) -> Any:
        from dovsg.slam.reloc import FailureReason, RelocResult

        return RelocResult.failed(FailureReason.EMPTY_MEMORY, "the memory holds no keyframes")
