"""Where a frame's keypoints get their depth: the frontend's one sensor-specific step.

An RGB-D camera reads it from the registered depth image (`DepthImageKeypoints`, with the depth
discontinuity test of `measurements.DepthSampler`); a stereo camera matches the keypoints along the
epipolar lines of its rectified pair (`simulator.slam.stereo.StereoKeypoints`). Everything after this step
(tracking, the keyframe rule, map points, packets) is the same for both.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from simulator.camera import CameraType
from simulator.slam.features import Features
from simulator.slam.measurements import DepthSampler

if TYPE_CHECKING:
    from simulator.slam.frontend import TrackingWork


@dataclass(frozen=True)
class SensorImages:
    """One frame's images: the grey (left) image, and the registered depth (RGB-D) or the rectified right
    image (stereo)."""

    gray: np.ndarray
    depth_m: np.ndarray | None = None
    right: np.ndarray | None = None


class FrameDepth(Protocol):
    """One frame's depth measurement."""

    @property
    def keypoint_depth_m(self) -> np.ndarray:
        """(N,) depth of each keypoint [m], 0 = none."""
        ...

    def image(self, work: TrackingWork) -> np.ndarray:
        """The (H, W) float32 depth image [m] (0 = none) a keyframe made at this frame carries."""
        ...


class KeypointDepth(Protocol):
    camera_type: CameraType
    baseline_m: float  # the stereo baseline a keyframe packet records (0 for RGB-D)

    def measure(self, feats: Features, images: SensorImages, work: TrackingWork) -> FrameDepth:
        """Depths of `feats` (pixels as extracted, before undistortion) of `images.gray`, from the registered
        depth image (RGB-D) or the rectified right image (stereo)."""
        ...


class _ImageDepth:
    def __init__(self, keypoint_depth_m: np.ndarray, depth_m: np.ndarray) -> None:
        self.keypoint_depth_m = keypoint_depth_m
        self._depth_m = depth_m

    def image(self, work: TrackingWork) -> np.ndarray:
        return self._depth_m


class DepthImageKeypoints:
    """RGB-D: the depth image at each keypoint, 0 on depth discontinuities."""

    camera_type = CameraType.RGBD
    baseline_m = 0.0

    def __init__(self, sampler: DepthSampler) -> None:
        self.sampler = sampler

    def measure(self, feats: Features, images: SensorImages, work: TrackingWork) -> FrameDepth:
        if images.depth_m is None:
            raise ValueError("an RGB-D frontend needs the frame's depth image")
        return _ImageDepth(self.sampler.sample(feats.uv, images.depth_m), images.depth_m)
