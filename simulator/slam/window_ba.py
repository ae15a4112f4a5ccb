"""The edge's local bundle adjustment: poses and points of the sliding window, adjusted together at each keyframe.

Tracking estimates each frame against the window's points with the pose alone free; the points keep the
position their first keyframe's depth gave them, so a point's error is every later frame's error, and the
map changes abruptly when a new keyframe adds its own (differently wrong) points. ORB-SLAM's local mapping
answers with a local bundle adjustment after each keyframe; this is that step over the window:

- the observations are the ones each window keyframe made when it was created (`local_map.Observations`:
  the features matched to existing points and the ones that made new points), with the point ids the
  window keeps through ownership hand-overs;
- the points seen by at least two window keyframes take part (a point seen once adds nothing to the poses);
- the oldest `fixed_keyframes` keyframes hold the gauge (RGB-D fixes the scale), the others are free;
- residuals, robust kernel and outlier rounds as `bundle_adjustment.bundle_adjust` (stereo-style depth
  residual with the tracking's virtual baseline, sigma of the pyramid level); outlier observations leave
  their keyframe's list so later adjustments do not see them.

Nothing here reads ground truth. `WindowBAWork` counts the work for the compute-time cost model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simulator.slam.bundle_adjustment import BundleProblem, bundle_adjust
from simulator.slam.local_map import LocalMap

MIN_OBSERVATIONS = 20  # per free keyframe; fewer and the adjustment is skipped (the pose would be weak)


@dataclass
class WindowBAWork:
    keyframes_free: int = 0
    keyframes_fixed: int = 0
    points: int = 0
    observations: int = 0
    iterations: int = 0  # Levenberg-Marquardt iterations over all rounds
    outliers: int = 0  # observations dropped by the chi-square test


def adjust_window(
    local_map: LocalMap,
    K: np.ndarray,
    baseline_m: float,
    level_sigma_px: np.ndarray,
    fixed_keyframes: int = 1,
    rounds: int = 2,
    iterations: int = 10,
) -> WindowBAWork:
    """Adjust the window's free keyframe poses and its multiply-seen points in place (see module docstring)."""
    work = WindowBAWork()
    entries = local_map.keyframes
    if len(entries) <= fixed_keyframes:
        return work
    points, _, _ = local_map.arrays()
    ids = local_map.point_ids()
    order = np.argsort(ids, kind="stable")
    sorted_ids = ids[order]
    pose_l, point_l, uv_l, z_l, level_l = [], [], [], [], []
    for i, e in enumerate(entries):
        obs = e.observations
        if obs is None or len(obs.point_id) == 0 or len(sorted_ids) == 0:
            continue
        pos = np.minimum(np.searchsorted(sorted_ids, obs.point_id), len(sorted_ids) - 1)
        live = sorted_ids[pos] == obs.point_id  # the point is still in the window
        pose_l.append(np.full(int(live.sum()), i))
        point_l.append(order[pos[live]])
        uv_l.append(obs.uv[live])
        z_l.append(obs.z_m[live])
        level_l.append(obs.level[live])
    if not pose_l:
        return work
    pose_idx, point_idx = np.concatenate(pose_l), np.concatenate(point_l)
    uv, z = np.concatenate(uv_l).astype(np.float64), np.concatenate(z_l).astype(np.float64)
    level = np.concatenate(level_l)
    multi = np.bincount(point_idx, minlength=len(points))[point_idx] >= 2
    pose_idx, point_idx, uv, z, level = pose_idx[multi], point_idx[multi], uv[multi], z[multi], level[multi]
    free_counts = np.bincount(pose_idx, minlength=len(entries))[fixed_keyframes:]
    if len(free_counts) == 0 or free_counts.min() < MIN_OBSERVATIONS:
        return work
    used, dense = np.unique(point_idx, return_inverse=True)
    fx = float(K[0, 0])
    bf = baseline_m * fx
    has_z = z > 0
    u_right = np.where(has_z, uv[:, 0] - bf / np.where(has_z, z, 1.0), np.nan)
    fixed = np.arange(len(entries)) < fixed_keyframes
    problem = BundleProblem(
        T_cw=np.array([np.linalg.inv(e.pose_world_cam) for e in entries]),
        fixed=fixed,
        points_w=points[used],
        obs_pose=pose_idx,
        obs_point=dense,
        obs_uv=uv,
        obs_u_right=u_right,
        fx=fx,
        fy=float(K[1, 1]),
        cx=float(K[0, 2]),
        cy=float(K[1, 2]),
        bf=bf,
        obs_sigma_px=np.asarray(level_sigma_px, np.float64)[level],
    )
    result = bundle_adjust(problem, rounds, iterations)
    for i, e in enumerate(entries):
        if not fixed[i]:
            e.pose_world_cam = np.linalg.inv(result.T_cw[i])
    local_map.set_points(used, result.points_w.astype(np.float32))
    bad_ids = ids[point_idx[~result.inliers]]
    bad_pose = pose_idx[~result.inliers]
    for i, e in enumerate(entries):
        obs = e.observations
        mine = bad_ids[bad_pose == i]
        if obs is None or len(mine) == 0:
            continue
        keep = ~np.isin(obs.point_id, mine)
        obs.point_id, obs.uv, obs.z_m, obs.level = obs.point_id[keep], obs.uv[keep], obs.z_m[keep], obs.level[keep]
    work.keyframes_free = int((~fixed).sum())
    work.keyframes_fixed = int(fixed.sum())
    work.points = len(used)
    work.observations = len(pose_idx)
    work.iterations = result.iterations
    work.outliers = int((~result.inliers).sum())
    return work
