"""The paper's keyframe rule (section 3.1): a new keyframe when the translation since the last keyframe
exceeds Δd_th, the rotation exceeds Δθ_th, or the tracking inlier ratio falls below τ_track."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np


class KeyframeReason(StrEnum):
    NONE = "none"
    FIRST = "first"  # first frame of a segment (start, or after unrecovered tracking loss)
    TRANSLATION = "translation"
    ROTATION = "rotation"
    INLIER_RATIO = "inlier_ratio"


def relative_motion(pose_a: np.ndarray, pose_b: np.ndarray) -> tuple[float, float]:
    """Translation [m] and rotation angle [deg] of pose_b relative to pose_a (both camera-to-world)."""
    rel = np.linalg.inv(pose_a) @ pose_b
    translation = float(np.linalg.norm(rel[:3, 3]))
    cos_angle = np.clip((np.trace(rel[:3, :3]) - 1.0) / 2.0, -1.0, 1.0)
    return translation, float(np.degrees(np.arccos(cos_angle)))


@dataclass(frozen=True)
class KeyframeRule:
    translation_m: float  # Δd_th
    rotation_deg: float  # Δθ_th
    tau_track: float  # τ_track

    def decide(self, last_kf_pose: np.ndarray, pose: np.ndarray, inlier_ratio: float) -> KeyframeReason:
        translation, rotation = relative_motion(last_kf_pose, pose)
        if translation > self.translation_m:
            return KeyframeReason.TRANSLATION
        if rotation > self.rotation_deg:
            return KeyframeReason.ROTATION
        if inlier_ratio < self.tau_track:
            return KeyframeReason.INLIER_RATIO
        return KeyframeReason.NONE
