"""Relocalisation of new views into the stored memory (method step 10), CPU only.

>>> from dovsg.slam.reloc import FeatureRelocaliser, KeyframeDatabase  # doctest: +SKIP
>>> db = KeyframeDatabase.build(map_frames, cfg.reloc)                  # doctest: +SKIP
>>> result = FeatureRelocaliser(db, cfg.reloc).relocalise([view])        # doctest: +SKIP
"""

from dovsg.slam.reloc.database import KeyframeDatabase, KeyframeDatabaseError
from dovsg.slam.reloc.relocaliser import FeatureRelocaliser
from dovsg.slam.reloc.result import (
    FailureReason,
    Relocaliser,
    RelocConfidence,
    RelocFailure,
    RelocResult,
)

__all__ = [
    "FailureReason",
    "FeatureRelocaliser",
    "KeyframeDatabase",
    "KeyframeDatabaseError",
    "RelocConfidence",
    "RelocFailure",
    "RelocResult",
    "Relocaliser",
]
