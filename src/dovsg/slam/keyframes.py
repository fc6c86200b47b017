"""When a tracked frame becomes the new keyframe (pure)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import OdometryConfig
from dovsg.geometry.transforms import rotation_angle_deg


@dataclass(frozen=True)
class KeyframePolicy:
    translation_m: float
    rotation_deg: float
    min_overlap: float

    @classmethod
    def from_config(cls, cfg: OdometryConfig) -> KeyframePolicy:
        return cls(cfg.keyframe_translation_m, cfg.keyframe_rotation_deg, cfg.keyframe_min_overlap)

    def is_new_keyframe(self, frame_to_keyframe: NDArray[Any], overlap: float) -> bool:
        """Far enough from the keyframe, turned far enough, or sharing too little with it."""
        t = float(np.linalg.norm(np.asarray(frame_to_keyframe)[:3, 3]))
        r = rotation_angle_deg(np.eye(4), frame_to_keyframe)
        return t > self.translation_m or r > self.rotation_deg or overlap < self.min_overlap
