"""The naive reference odometry of the accuracy benchmark: frame-to-frame PnP, nothing more.

Per frame: OpenCV ORB (1000 features), brute-force Hamming matching with cross-check against the previous
frame, the previous frame's matched keypoints back-projected with its depth, `cv2.solvePnPRansac` (OpenCV's
defaults) for the current camera, and the motion chained onto the previous pose. No local map, no motion
model, no refinement, no keyframes. A frame where PnP fails keeps the previous pose (and becomes the new
reference). Keypoints are undistorted with the sequence's lens model when it has one, as any user of
OpenCV would do; it is the same camera model the frontend gets. Written independently of
`simulator.slam` (it imports only the sequence readers), so it can serve as an outside reference.

On a stereo sequence (rectified pairs) the depth image is OpenCV's block matching of the pair at full
resolution (`cv2.StereoBM`, 64 disparities: depths from 0.75 m at EuRoC's 0.11 m x 436 px; 15 x 15 blocks,
the values of OpenCV's tutorial), depth = fx * baseline / disparity: the naive stereo baseline.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from simulator.camera import StereoCamera
from simulator.world.euroc import StereoSequence
from simulator.world.tum import TumSequence

N_FEATURES = 1000
MIN_DEPTH_M, MAX_DEPTH_M = 0.1, 8.0


@dataclass
class NaiveResult:
    timestamps_s: np.ndarray
    poses: np.ndarray  # (N, 4, 4) camera-to-world, the first frame at `initial_pose`
    failed_frames: int


def _undistort(uv: np.ndarray, K: np.ndarray, dist: np.ndarray | None) -> np.ndarray:
    if dist is None or len(uv) == 0:
        return uv
    return cv2.undistortPoints(uv.reshape(-1, 1, 2), K, dist, P=K).reshape(-1, 2)


def block_matching_depth_m(left: np.ndarray, right: np.ndarray, camera: StereoCamera) -> np.ndarray:
    """(H, W) depth [m] of a rectified grey pair by OpenCV's block matcher, 0 where it finds no disparity."""
    disparity = cv2.StereoBM.create(numDisparities=64, blockSize=15).compute(left, right).astype(np.float64) / 16.0
    return np.where(disparity > 0, camera.bf / np.maximum(disparity, 1e-9), 0.0)


def naive_pnp_odometry(
    seq: TumSequence | StereoSequence, frame_indices: list[int] | None = None, initial_pose: np.ndarray | None = None
) -> NaiveResult:
    """Track the given frames of `seq` (all by default) frame to frame."""
    indices = list(range(len(seq))) if frame_indices is None else list(frame_indices)
    K = seq.intrinsics.matrix
    dist = seq.distortion
    orb = cv2.ORB.create(nfeatures=N_FEATURES)
    matcher = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True)
    pose = np.eye(4) if initial_pose is None else np.asarray(initial_pose, np.float64).copy()
    poses = np.empty((len(indices), 4, 4))
    stamps = np.empty(len(indices))
    prev: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # (uv undistorted, descriptors, depth at uv)
    failed = 0
    for n, i in enumerate(indices):
        frame = seq[i]
        gray = frame.rgb if frame.rgb.ndim == 2 else cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2GRAY)
        if isinstance(seq, StereoSequence):
            right = frame.right if frame.right.ndim == 2 else cv2.cvtColor(frame.right, cv2.COLOR_RGB2GRAY)
            depth_m = block_matching_depth_m(gray, right, seq.camera)
        else:
            depth_m = frame.depth_m
        kps, desc = orb.detectAndCompute(gray, None)
        raw = np.array([k.pt for k in kps], np.float64).reshape(-1, 2)
        px = np.clip(np.rint(raw).astype(int), 0, [gray.shape[1] - 1, gray.shape[0] - 1])
        z = depth_m[px[:, 1], px[:, 0]].astype(np.float64) if len(px) else np.zeros(0)
        uv = _undistort(raw, K, dist)
        if prev is not None and desc is not None and len(prev[1]):
            p_uv, p_desc, p_z = prev
            matches = matcher.match(p_desc, desc)
            a = np.array([m.queryIdx for m in matches], int)
            b = np.array([m.trainIdx for m in matches], int)
            ok = (p_z[a] > MIN_DEPTH_M) & (p_z[a] < MAX_DEPTH_M) if len(a) else np.zeros(0, bool)
            a, b = a[ok], b[ok]
            moved = False
            if len(a) >= 6:
                zp = p_z[a]
                pts = np.stack(
                    [(p_uv[a, 0] - K[0, 2]) * zp / K[0, 0], (p_uv[a, 1] - K[1, 2]) * zp / K[1, 1], zp], axis=1
                )
                found, rvec, tvec, inliers = cv2.solvePnPRansac(pts, uv[b], K, None)
                if found and inliers is not None and len(inliers) >= 6:
                    T_cur_prev = np.eye(4)
                    T_cur_prev[:3, :3], _ = cv2.Rodrigues(rvec)
                    T_cur_prev[:3, 3] = tvec.reshape(3)
                    pose = pose @ np.linalg.inv(T_cur_prev)
                    moved = True
            failed += not moved
        poses[n] = pose
        stamps[n] = frame.timestamp_s
        prev = (uv, desc if desc is not None else np.zeros((0, 32), np.uint8), z)
    return NaiveResult(stamps, poses, failed)
