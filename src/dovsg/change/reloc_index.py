"""Extend the stored relocalisation database with an update's new keyframes.

The paper adds the new views to the memory so that the next relocalisation can match them: a
moved chair or an opened drawer then looks as it does now, not as it did at the scan. Rebuilding
the whole :class:`KeyframeDatabase` would retrain the VLAD vocabulary and change every stored
descriptor, so the new keyframes are described with the **stored** vocabulary instead and their
arrays appended (offset tables shifted). The result equals a database whose vocabulary was
trained on the old keyframes only, which is what makes old and new descriptors comparable.

Stored per version as a *part* (only that update's keyframes, extra ``reloc.<version>``) next
to the unchanged version-1 ``reloc`` extra: content-addressed blobs then share the base index
between versions instead of writing the whole index again on every update.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import RelocConfig
from dovsg.types import RGBDFrame

_PER_KEYFRAME = ("poses", "intrinsics", "global", "vlad")


def _append_ragged(
    old: dict[str, NDArray[Any]], new: dict[str, NDArray[Any]], prefix: str, fields: Sequence[str]
) -> dict[str, NDArray[Any]]:
    off_old, off_new = old[f"{prefix}_offsets"], new[f"{prefix}_offsets"]
    out = {f"{prefix}_offsets": np.concatenate([off_old, off_new[1:] + off_old[-1]])}
    for name in fields:
        key = f"{prefix}_{name}"
        out[key] = np.concatenate([old[key], new[key].astype(old[key].dtype)])
    return out


def describe_keyframes(
    db: Any, frames: Sequence[RGBDFrame], cfg: RelocConfig, ids: Sequence[str]
) -> Any:
    """A database of the posed ``frames`` alone, described with ``db``'s vocabulary.

    ``ids`` name the new keyframes (the memory's keyframe ids, so both lists stay aligned).
    Views without valid depth are skipped (they cannot anchor ICP); None when none is left.
    """
    from dovsg.slam.reloc import KeyframeDatabase
    from dovsg.slam.reloc.features import extract_sift, vlad

    keep = [(f, i) for f, i in zip(frames, ids, strict=True) if np.any(f.valid_depth)]
    if not keep:
        return None
    fresh, meta = KeyframeDatabase.build([f for f, _ in keep], cfg).to_arrays()
    vocabulary = db.vocabulary
    # the fresh database trained its own vocabulary: describe its views with the stored one
    fresh["vocabulary"] = np.array(vocabulary)
    fresh["vlad"] = np.stack([vlad(extract_sift(f.rgb, cfg).desc, vocabulary) for f, _ in keep])
    return KeyframeDatabase.from_arrays(fresh, {**meta, "ids": [str(i) for _, i in keep]})


def concat_databases(base: Any, parts: Sequence[Any]) -> Any:
    """``base``'s keyframes followed by each part's (all described with ``base``'s vocabulary)."""
    from dovsg.slam.reloc import KeyframeDatabase
    from dovsg.slam.reloc.database import CLOUD_FIELDS

    if not parts:
        return base
    arrays, meta = base.to_arrays()
    for part in parts:
        new, new_meta = part.to_arrays()
        if not np.array_equal(new["vocabulary"], arrays["vocabulary"]):
            raise ValueError("a keyframe part was described with another vocabulary")
        for k in _PER_KEYFRAME:
            arrays[k] = np.concatenate([arrays[k], new[k].astype(arrays[k].dtype)])
        arrays.update(_append_ragged(arrays, new, "kp", ("uv", "desc", "xyz")))
        for s in range(len(meta["voxel_sizes_m"])):
            arrays.update(_append_ragged(arrays, new, f"cloud{s}", CLOUD_FIELDS))
        meta = {**meta, "ids": list(meta["ids"]) + list(new_meta["ids"])}
    return KeyframeDatabase.from_arrays(arrays, meta)


def extend_database(
    db: Any, frames: Sequence[RGBDFrame], cfg: RelocConfig, ids: Sequence[str]
) -> Any:
    """A new database holding ``db``'s keyframes followed by the posed ``frames`` (``db`` is
    not modified; views without valid depth are skipped)."""
    part = describe_keyframes(db, frames, cfg, ids)
    return db if part is None else concat_databases(db, [part])


__all__ = ["concat_databases", "describe_keyframes", "extend_database"]
