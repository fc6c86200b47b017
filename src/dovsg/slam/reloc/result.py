"""What a relocaliser returns: a base pose with its confidence, or a failure with its reason."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any, Protocol

import numpy as np

from dovsg.types import Pose, RGBDFrame


class FailureReason(StrEnum):
    """Why no pose came back. Each is a refusal: the caller must not update the map."""

    NO_VIEWS = "no_views"
    MISSING_INTRINSICS = "missing_intrinsics"
    SIZE_MISMATCH = "size_mismatch"
    EMPTY_DEPTH = "empty_depth"
    MIXED_OBSERVATIONS = "mixed_observations"
    BAD_CAMERA_TO_BASE = "bad_camera_to_base"
    EMPTY_MEMORY = "empty_memory"
    TOO_FEW_MATCHES = "too_few_matches"
    ICP_NOT_CONVERGED = "icp_not_converged"
    ICP_FITNESS_LOW = "icp_fitness_low"
    INCONSISTENT = "features_disagree_with_icp"
    DEGENERATE = "geometry_degenerate"


@dataclass(frozen=True)
class RelocFailure:
    reason: FailureReason
    message: str

    def to_dict(self) -> dict[str, str]:
        return {"reason": self.reason.value, "message": self.message}


@dataclass(frozen=True)
class RelocConfidence:
    """``inliers``: PnP inliers over all views; ``fitness``/``rmse``: finest ICP scale;
    ``verified_inliers``: feature matches that still agree with the ICP-refined pose."""

    inliers: int
    fitness: float
    rmse: float
    icp_scales_used: int
    keyframes: tuple[str, ...]
    verified_inliers: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {
            "inliers": self.inliers,
            "fitness": self.fitness,
            "rmse": self.rmse,
            "icp_scales_used": self.icp_scales_used,
            "keyframes": list(self.keyframes),
            "verified_inliers": self.verified_inliers,
        }


@dataclass(frozen=True)
class RelocResult:
    """``base_pose`` is base-to-world; ``camera_poses`` are camera-to-world, one per view."""

    base_pose: Pose | None
    camera_poses: tuple[Pose, ...] = ()
    confidence: RelocConfidence | None = None
    failure: RelocFailure | None = None
    timings_s: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.failure is None and self.base_pose is not None

    @classmethod
    def failed(cls, reason: FailureReason, message: str, **timings: float) -> RelocResult:
        return cls(None, failure=RelocFailure(reason, message), timings_s=dict(timings))

    def to_dict(self) -> dict[str, Any]:
        """JSON-able summary (the change report's ``relocalisation`` entry, formats.md)."""
        out: dict[str, Any] = {"ok": self.ok}
        if self.confidence is not None:
            out.update(self.confidence.to_dict())
        if self.base_pose is not None:
            out["base_pose"] = np.asarray(self.base_pose).tolist()
        if self.failure is not None:
            out["failure"] = self.failure.to_dict()
        out["timings_s"] = dict(self.timings_s)
        return out


class Relocaliser(Protocol):
    """Places the views of one observation (one shared base pose) into the stored memory."""

    def relocalise(self, views: Sequence[RGBDFrame], prior: Pose | None = None) -> RelocResult:
        """``prior``: an optional base-to-world guess, used to find candidates, never trusted."""
        ...
