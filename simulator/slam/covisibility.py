"""Covisibility constraints of the cloud: each new keyframe registered against its covisible predecessors.

The edge's odometry links a keyframe only to the one before it, through the sliding window's tracking;
the cloud holds every keyframe's keypoints, descriptors and depth, so it can relate a keyframe directly
to the earlier keyframes that see the same scene, as RGB-D SLAM systems do (RGBDSLAM's pairwise edges;
ORB-SLAM's covisibility graph). For the new keyframe b and each of the last `window` keyframes a of the
same agent and tracking segment:

1. a's keypoints with depth (3D in a's camera) are projected into b with the edge's relative pose
   T_b_a (odometry frame) and matched to b's keypoints within `radius_px` (`matching.guided_match`);
2. T_b_a is refined by the frontend's robust motion-only Gauss-Newton (reprojection + disparity
   residuals, Huber, chi-square re-classification, `pose.refine_pose`) over those matches;
3. with at least `min_inliers` inliers, the edge Z_ab = T_a_b enters the pose graph as a between factor
   whose information is the solver's J^T W J at the solution (`pose.pose_information`), scaled by
   `information_scale` (< 1 because the matches of a pair are not independent: a's map noise is shared).

The twist of the refinement is a left perturbation of T_b_a, which is a right perturbation of
Z_ab = T_b_a^-1 in the same [omega, v] order, so the information is GTSAM's Pose3 tangent's directly.
Nothing here reads ground truth. `CovisibilityWork` counts the work for the compute-time model.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from simulator.slam.keyframe_db import StoredKeyframe
from simulator.slam.matching import guided_match
from simulator.slam.pose import pose_information, refine_pose

# Pixel sigma of every keypoint: keyframe packets carry no pyramid level, so level 0's sigma (1 px).
_SIGMA_PX = 1.0


@dataclass(frozen=True)
class CovisibilityConfig:
    window: int = 6  # earlier keyframes of the same segment each new keyframe is registered against
    radius_px: float = 12.0  # guided search radius around a's projected points
    max_hamming: int = 50  # descriptor match threshold [bits] (ORB-SLAM's TH_LOW)
    ratio: float = 0.9  # best / second-best distance in the guided search
    min_inliers: int = 40  # fewer inliers than this: no edge
    depth_baseline_m: float = 0.08  # virtual stereo baseline weighting the depth residual (as the frontend)
    refine_rounds: int = 3
    refine_iterations: int = 8
    information_scale: float = 0.1  # see the module docstring
    max_correction_m: float = 0.2  # an edge that moves the odometry guess farther than this is rejected


@dataclass
class CovisibilityEdge:
    entries: tuple[int, int]  # (a, b) keyframe database entries, a earlier
    relative_pose: np.ndarray  # Z_ab = T_a^-1 T_b, 4x4
    information: np.ndarray  # (6, 6), GTSAM Pose3 tangent order [rot, trans]
    inliers: int


@dataclass
class CovisibilityWork:
    pairs_tried: int = 0
    points_projected: int = 0
    descriptors_compared: int = 0
    refine_iterations: int = 0
    edges: int = 0


@dataclass
class CovisibilityResult:
    edges: list[CovisibilityEdge] = field(default_factory=list)
    work: CovisibilityWork = field(default_factory=CovisibilityWork)


def _project(points_cam: np.ndarray, rec: StoredKeyframe) -> tuple[np.ndarray, np.ndarray]:
    """Pixels of camera-frame points in `rec`'s image, and the indices of those in front and inside."""
    intr = rec.intrinsics
    front = np.flatnonzero(points_cam[:, 2] > 0.05)
    uv = intr.project(points_cam[front])
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < intr.width) & (uv[:, 1] >= 0) & (uv[:, 1] < intr.height)
    return uv[inside], front[inside]


def register_pair(
    a: StoredKeyframe, b: StoredKeyframe, config: CovisibilityConfig, work: CovisibilityWork
) -> CovisibilityEdge | None:
    """The covisibility edge a -> b, or None if they share too few inlier matches."""
    work.pairs_tried += 1
    valid = np.flatnonzero(np.isfinite(a.points_cam[:, 0]))
    if len(valid) < config.min_inliers or len(b.keypoints_uv) < config.min_inliers:
        return None
    T_b_a = np.linalg.inv(b.pose_odom_cam) @ a.pose_odom_cam  # the edge's guess
    pts_a = a.points_cam[valid].astype(np.float64)
    uv, idx = _project(pts_a @ T_b_a[:3, :3].T + T_b_a[:3, 3], b)
    work.points_projected += len(idx)
    m = guided_match(
        uv, idx, a.descriptors[valid], b.keypoints_uv, b.descriptors, config.radius_px, config.max_hamming,
        config.ratio,
    )
    work.descriptors_compared += m.pairs_compared
    if len(m) < config.min_inliers:
        return None
    points = pts_a[m.map_idx]
    uv_b = b.keypoints_uv[m.feature_idx].astype(np.float64)
    z_b = np.nan_to_num(b.points_cam[m.feature_idx, 2].astype(np.float64), nan=0.0)
    sigma = np.full(len(m), _SIGMA_PX)
    K = b.intrinsics.matrix
    ref = refine_pose(
        T_b_a, points, uv_b, sigma, z_b, K, config.depth_baseline_m, np.ones(len(m), bool), config.refine_rounds,
        config.refine_iterations,
    )
    work.refine_iterations += ref.iterations
    n = int(ref.inlier_mask.sum())
    if n < config.min_inliers:
        return None
    correction = np.linalg.inv(T_b_a) @ ref.T_cw
    if np.linalg.norm(correction[:3, 3]) > config.max_correction_m:
        return None
    keep = ref.inlier_mask
    info = pose_information(ref.T_cw, points[keep], uv_b[keep], sigma[keep], z_b[keep], K, config.depth_baseline_m)
    work.edges += 1
    return CovisibilityEdge(
        (a.entry, b.entry), np.linalg.inv(ref.T_cw), config.information_scale * 0.5 * (info + info.T), n
    )


def covisibility_edges(
    new: StoredKeyframe, earlier: list[StoredKeyframe], config: CovisibilityConfig
) -> CovisibilityResult:
    """Edges from the last `config.window` records of `earlier` (same agent and segment, in order) to `new`."""
    result = CovisibilityResult()
    for a in earlier[-config.window :]:
        edge = register_pair(a, new, config, result.work)
        if edge is not None:
            result.edges.append(edge)
    return result
