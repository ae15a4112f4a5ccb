"""The keyframe: what the edge frontend selects, packs, uploads, and what the cloud backend consumes."""

from dataclasses import dataclass

import numpy as np

from simulator.camera import CameraIntrinsics


@dataclass
class Keyframe:
    """One keyframe as the edge sends it.

    `pose_world_cam` is the edge's own estimate (4x4, camera-to-world, in the agent's odometry frame,
    camera axes x right, y down, z forward); never ground truth.
    """

    agent_id: int
    seq: int
    timestamp_s: float  # image acquisition time, used for trajectory association
    intrinsics: CameraIntrinsics
    pose_world_cam: np.ndarray  # (4, 4) float64
    rgb: np.ndarray  # (H, W, 3) uint8
    depth_m: np.ndarray  # (H, W) float32, metres, 0 = no reading
    keypoints_uv: np.ndarray  # (N, 2) float32 pixel coordinates
    descriptors: np.ndarray  # (N, 32) uint8 ORB descriptors
    segment: int = 0  # tracking segment; a new one starts after unrecovered tracking loss
