"""Extend the stored relocalisation database with an update's new keyframes.

The paper adds the new views to the memory so that the next relocalisation can match them: a
moved chair or an opened drawer then looks as it does now, not as it did at the scan. Rebuilding
the whole :class:`KeyframeDatabase` would retrain the VLAD vocabulary and change every stored
descriptor, so the new keyframes are described with the **stored** vocabulary instead and
joined behind the stored ones (:meth:`KeyframeDatabase.joined`: keypoints and clouds stay in
their parts, only the per-keyframe descriptors are concatenated, so extending an index of
hundreds of MB costs what the new keyframes cost, not a copy of it). The result equals a
database whose vocabulary was trained on the old keyframes only, which is what makes old and
new descriptors comparable.

Stored per version as a *part* (only that update's keyframes, extra ``reloc.<version>``) next
to the unchanged version-1 ``reloc`` extra: content-addressed blobs then share the base index
between versions instead of writing the whole index again on every update.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from dovsg.config import RelocConfig
from dovsg.types import RGBDFrame


def describe_keyframes(
    db: Any, frames: Sequence[RGBDFrame], cfg: RelocConfig, ids: Sequence[str]
) -> Any:
    """A database of the posed ``frames`` alone, described with ``db``'s vocabulary.

    ``ids`` name the new keyframes (the memory's keyframe ids, so both lists stay aligned).
    Views without valid depth are skipped (they cannot anchor ICP); None when none is left.
    """
    from dovsg.slam.reloc import KeyframeDatabase

    keep = [(f, i) for f, i in zip(frames, ids, strict=True) if np.any(f.valid_depth)]
    if not keep:
        return None
    fresh, meta = KeyframeDatabase.build(
        [f for f, _ in keep], cfg, vocabulary=db.vocabulary
    ).to_arrays(copy=False)
    return KeyframeDatabase.from_arrays(
        fresh, {**meta, "ids": [str(i) for _, i in keep]}, copy=False
    )


def concat_databases(base: Any, parts: Sequence[Any]) -> Any:
    """``base``'s keyframes followed by each part's (all described with ``base``'s vocabulary)."""
    from dovsg.slam.reloc import KeyframeDatabase, KeyframeDatabaseError

    if not parts:
        return base
    try:  # no copy of the index: an update's part is joined as a segment
        return KeyframeDatabase.joined(base, parts)
    except KeyframeDatabaseError as exc:
        raise ValueError(str(exc)) from None


def extend_database(
    db: Any, frames: Sequence[RGBDFrame], cfg: RelocConfig, ids: Sequence[str]
) -> Any:
    """A new database holding ``db``'s keyframes followed by the posed ``frames`` (``db`` is
    not modified; views without valid depth are skipped)."""
    part = describe_keyframes(db, frames, cfg, ids)
    return db if part is None else concat_databases(db, [part])


__all__ = ["concat_databases", "describe_keyframes", "extend_database"]
