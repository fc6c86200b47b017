"""Extend the stored relocalisation database with an update's new keyframes.

The paper adds the new views to the memory so that the next relocalisation can match them: a
moved chair or an opened drawer then looks as it does now, not as it did at the scan. Rebuilding
the whole :class:`KeyframeDatabase` would retrain the VLAD vocabulary and change every stored
descriptor, so the new keyframes are described with the **stored** vocabulary instead and their
arrays appended (offset tables shifted). The result equals a database whose vocabulary was
trained on the old keyframes only, which is what makes old and new descriptors comparable.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import RelocConfig
from dovsg.types import RGBDFrame

_PER_KEYFRAME = ("poses", "intrinsics", "global", "vlad")
_SHARED = ("vocabulary",)


def _append_ragged(
    old: dict[str, NDArray[Any]], new: dict[str, NDArray[Any]], prefix: str, fields: Sequence[str]
) -> dict[str, NDArray[Any]]:
    off_old, off_new = old[f"{prefix}_offsets"], new[f"{prefix}_offsets"]
    out = {f"{prefix}_offsets": np.concatenate([off_old, off_new[1:] + off_old[-1]])}
    for name in fields:
        key = f"{prefix}_{name}"
        out[key] = np.concatenate([old[key], new[key].astype(old[key].dtype)])
    return out


def extend_database(
    db: Any, frames: Sequence[RGBDFrame], cfg: RelocConfig, ids: Sequence[str]
) -> Any:
    """A new database holding ``db``'s keyframes followed by the posed ``frames``.

    ``ids`` name the new keyframes (the memory's keyframe ids, so both lists stay aligned).
    ``db`` is not modified. Views without valid depth are skipped: they cannot anchor ICP.
    """
    from dovsg.slam.reloc import KeyframeDatabase
    from dovsg.slam.reloc.database import CLOUD_FIELDS
    from dovsg.slam.reloc.features import extract_sift, vlad

    keep = [(f, i) for f, i in zip(frames, ids, strict=True) if np.any(f.valid_depth)]
    if not keep:
        return db
    old, meta = db.to_arrays()
    fresh, _ = KeyframeDatabase.build([f for f, _ in keep], cfg).to_arrays()
    # the fresh database trained its own vocabulary: describe its views with the stored one
    fresh["vlad"] = np.stack(
        [vlad(extract_sift(f.rgb, cfg).desc, old["vocabulary"]) for f, _ in keep]
    )
    arrays: dict[str, NDArray[Any]] = {k: old[k] for k in _SHARED}
    for k in _PER_KEYFRAME:
        arrays[k] = np.concatenate([old[k], fresh[k].astype(old[k].dtype)])
    arrays.update(_append_ragged(old, fresh, "kp", ("uv", "desc", "xyz")))
    for s in range(len(meta["voxel_sizes_m"])):
        arrays.update(_append_ragged(old, fresh, f"cloud{s}", CLOUD_FIELDS))
    meta = {**meta, "ids": list(meta["ids"]) + [str(i) for _, i in keep]}
    return KeyframeDatabase.from_arrays(arrays, meta)


__all__ = ["extend_database"]
