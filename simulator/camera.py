"""Pinhole camera models shared by the world renderer, the frontend and the backend: RGB-D, and rectified
stereo pairs (the left camera's intrinsics and the baseline)."""

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

TUM_DEPTH_FACTOR = 5000.0  # TUM RGB-D depth PNGs: metres = value / 5000


@dataclass(frozen=True)
class CameraIntrinsics:
    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    depth_factor: float = TUM_DEPTH_FACTOR

    @property
    def matrix(self) -> np.ndarray:
        """The 3x3 calibration matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def backproject(self, uv: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
        """Pixels (N, 2) with depths (N,) in metres -> points (N, 3) in the camera frame (z forward)."""
        z = np.asarray(depth_m, dtype=np.float64)
        x = (uv[:, 0] - self.cx) * z / self.fx
        y = (uv[:, 1] - self.cy) * z / self.fy
        return np.stack([x, y, z], axis=1)

    def project(self, points_cam: np.ndarray) -> np.ndarray:
        """Points (N, 3) in the camera frame -> pixels (N, 2). Points must have z > 0."""
        z = points_cam[:, 2]
        u = self.fx * points_cam[:, 0] / z + self.cx
        v = self.fy * points_cam[:, 1] / z + self.cy
        return np.stack([u, v], axis=1)


class CameraType(StrEnum):
    """What a robot's camera measures: colour and registered depth, or a rectified stereo pair."""

    RGBD = "rgbd"
    STEREO = "stereo"


@dataclass(frozen=True)
class StereoCamera:
    """A rectified stereo pair: both images share `intrinsics` (the left camera's), rows are epipolar lines,
    and the right camera sits `baseline_m` along the left camera's x axis."""

    intrinsics: CameraIntrinsics
    baseline_m: float

    def __post_init__(self) -> None:
        if not self.baseline_m > 0:
            raise ValueError(f"baseline_m must be > 0, got {self.baseline_m}")

    @property
    def bf(self) -> float:
        """baseline x focal length [m px]: depth = bf / disparity."""
        return self.baseline_m * self.intrinsics.fx

    def depth_m(self, disparity_px: np.ndarray) -> np.ndarray:
        """Disparities [px] -> depths [m]; 0 where the disparity is not positive."""
        d = np.asarray(disparity_px, dtype=np.float64)
        return np.divide(self.bf, d, out=np.zeros_like(d), where=d > 0)


# TUM fr1 calibration (the images carry some distortion; see ../shared/guides/conventions.md).
TUM_FR1 = CameraIntrinsics(517.306408, 516.469215, 318.643040, 255.313989, 640, 480)
TUM_DEFAULT = CameraIntrinsics(525.0, 525.0, 319.5, 239.5, 640, 480)

# The Kinect v1 RGB camera of TUM's fr1/fr2/fr3 sequences: a rolling-shutter CMOS streaming 640x480 at
# 30 Hz. Its row readout is not published (by TUM or Microsoft); we take the spec's bound for a sensor
# that reads rows continuously over the frame period, first to last row in 1 / 30 s, with no blanking
# deducted. It is a camera property, not fitted to any trajectory: on fr1_rpy_100 the frontend's APE is
# 0.010-0.035 m over readouts 0-33 ms (README, "Rolling shutter"), and the value that minimised it there
# (20 ms, used before) is not used. Rendered frames are global shutter (pybullet renders an instant).
KINECT_V1_RGB_RATE_HZ = 30.0
KINECT_V1_RGB_READOUT_S = 1.0 / KINECT_V1_RGB_RATE_HZ

# EuRoC MAV's VI-sensor (MT9V034, global shutter): 752x480 grey at 20 Hz, cam0's pinhole intrinsics
# (sensor.yaml of every EuRoC sequence) and the 0.110 m between cam0 and cam1 (the norm of the translation
# between their T_BS). Rendered stereo rigs use it as a preset, without the lenses' distortion.
EUROC_CAM0 = CameraIntrinsics(458.654, 457.296, 367.215, 248.375, 752, 480)
EUROC_BASELINE_M = 0.110
EUROC_RATE_HZ = 20.0
