"""The keyframe: what the edge frontend selects, packs, uploads, and what the cloud backend consumes."""

from dataclasses import dataclass

import numpy as np

from simulator.camera import CameraIntrinsics, CameraType


@dataclass
class Keyframe:
    """One keyframe as the edge sends it.

    `pose_world_cam` is the edge's own estimate (4x4, camera-to-world, in the agent's odometry frame,
    camera axes x right, y down, z forward); never ground truth. A stereo keyframe carries the rectified left
    image and the depth the edge measured from the pair; `intrinsics` and `baseline_m` are the rectified pair's.
    """

    agent_id: int
    seq: int
    timestamp_s: float  # image acquisition time, used for trajectory association
    intrinsics: CameraIntrinsics
    pose_world_cam: np.ndarray  # (4, 4) float64
    rgb: np.ndarray  # (H, W, 3) uint8 colour, or (H, W) uint8 grey
    depth_m: np.ndarray  # (H, W) float32, metres, 0 = no reading
    keypoints_uv: np.ndarray  # (N, 2) float32 pixel coordinates
    descriptors: np.ndarray  # (N, 32) uint8 ORB descriptors
    segment: int = 0  # tracking segment; a new one starts after unrecovered tracking loss
    camera_type: CameraType = CameraType.RGBD  # how the depth was measured
    baseline_m: float = 0.0  # of a stereo camera (0 for RGB-D)
