"""The bundle adjustment against GTSAM's Levenberg-Marquardt on the same factors, and its outlier rounds."""

import math

import gtsam
import numpy as np
import pytest

from simulator.slam.bundle_adjustment import BundleProblem, bundle_adjust, chi2_inliers
from simulator.slam.pose import CHI2_MONO, CHI2_STEREO

FX, FY, CX, CY, BF = 525.0, 520.0, 319.5, 239.5, 0.08 * 525.0


def _pose(yaw: float, x: float) -> np.ndarray:
    T = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    T[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    T[:3, 3] = [x, 0.02 * x, 0.0]
    return T  # camera-to-world


def _problem(seed: int, n_poses: int = 5, n_points: int = 120, outliers: int = 0, sigma: float = 1.0):
    rng = np.random.default_rng(seed)
    T_wc = [_pose(0.05 * i, 0.06 * i) for i in range(n_poses)]
    points = rng.uniform([-1.5, -1.0, 1.5], [1.5, 1.0, 4.0], (n_points, 3))
    pose_i, point_j, uv, ur = [], [], [], []
    for i, T in enumerate(T_wc):
        T_cw = np.linalg.inv(T)
        Xc = points @ T_cw[:3, :3].T + T_cw[:3, 3]
        for j in np.flatnonzero(rng.random(n_points) < 0.7):
            u = FX * Xc[j, 0] / Xc[j, 2] + CX + rng.normal(0, sigma)
            v = FY * Xc[j, 1] / Xc[j, 2] + CY + rng.normal(0, sigma)
            stereo = rng.random() < 0.8
            pose_i.append(i)
            point_j.append(j)
            uv.append((u, v))
            ur.append(FX * Xc[j, 0] / Xc[j, 2] + CX - BF / Xc[j, 2] + rng.normal(0, sigma) if stereo else np.nan)
    uv_a = np.array(uv)
    bad = rng.choice(len(uv_a), outliers, replace=False)
    uv_a[bad] += rng.uniform(20, 40, (outliers, 2))
    fixed = np.zeros(n_poses, bool)
    fixed[:2] = True
    T_cw0 = np.array([np.linalg.inv(T) for T in T_wc])
    for i in range(2, n_poses):  # perturbed initial poses and points
        T_cw0[i, :3, 3] += rng.normal(0, 0.01, 3)
    X0 = points + rng.normal(0, 0.02, points.shape)
    problem = BundleProblem(
        T_cw0, fixed, X0, np.array(pose_i), np.array(point_j), uv_a, np.array(ur), FX, FY, CX, CY, BF, sigma
    )
    return problem, T_wc, points, bad


def _gtsam_solution(p: BundleProblem) -> tuple[np.ndarray, np.ndarray]:
    K = gtsam.Cal3_S2Stereo(p.fx, p.fy, 0.0, p.cx, p.cy, p.bf / p.fx)
    K2 = gtsam.Cal3_S2(p.fx, p.fy, 0.0, p.cx, p.cy)
    stereo_noise = gtsam.noiseModel.Robust.Create(
        gtsam.noiseModel.mEstimator.Huber.Create(math.sqrt(CHI2_STEREO)), gtsam.noiseModel.Isotropic.Sigma(3, p.sigma_px)
    )
    mono_noise = gtsam.noiseModel.Robust.Create(
        gtsam.noiseModel.mEstimator.Huber.Create(math.sqrt(CHI2_MONO)), gtsam.noiseModel.Isotropic.Sigma(2, p.sigma_px)
    )
    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    for i, T in enumerate(p.T_cw):
        pose = gtsam.Pose3(np.linalg.inv(T))
        values.insert(gtsam.symbol("x", i), pose)
        if p.fixed[i]:
            graph.add(gtsam.NonlinearEqualityPose3(gtsam.symbol("x", i), pose))
    for j, X in enumerate(p.points_w):
        values.insert(gtsam.symbol("l", j), X)
    for i, j, (u, v), ur in zip(p.obs_pose, p.obs_point, p.obs_uv, p.obs_u_right, strict=True):
        xk, lk = gtsam.symbol("x", int(i)), gtsam.symbol("l", int(j))
        if np.isfinite(ur):
            graph.add(gtsam.GenericStereoFactor3D(gtsam.StereoPoint2(u, ur, v), stereo_noise, xk, lk, K))
        else:
            graph.add(gtsam.GenericProjectionFactorCal3_S2(np.array([u, v]), mono_noise, xk, lk, K2))
    params = gtsam.LevenbergMarquardtParams()
    params.setRelativeErrorTol(1e-12)
    params.setAbsoluteErrorTol(1e-12)
    params.setMaxIterations(100)
    result = gtsam.LevenbergMarquardtOptimizer(graph, values, params).optimize()
    T = np.array([np.linalg.inv(result.atPose3(gtsam.symbol("x", i)).matrix()) for i in range(len(p.T_cw))])
    X = np.array([result.atPoint3(gtsam.symbol("l", j)) for j in range(len(p.points_w))])
    return T, X


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_optimum_equals_gtsam(seed):
    """One robust round (Huber, stereo and mono factors, two fixed poses) lands on GTSAM LM's optimum."""
    p, _, _, _ = _problem(seed, outliers=6)
    ours = bundle_adjust(p, rounds=1, iterations=100, cost_tolerance=1e-14)
    T_ref, X_ref = _gtsam_solution(p)
    np.testing.assert_allclose(ours.T_cw, T_ref, atol=1e-6)
    # a point seen once without depth lies anywhere on its ray (each solver damps it differently)
    seen = np.bincount(p.obs_point, minlength=len(p.points_w))
    stereo = np.bincount(p.obs_point[np.isfinite(p.obs_u_right)], minlength=len(p.points_w))
    determined = (stereo > 0) | (seen > 1)
    assert determined.mean() > 0.95
    np.testing.assert_allclose(ours.points_w[determined], X_ref[determined], atol=1e-5)
    np.testing.assert_array_equal(ours.T_cw[:2], p.T_cw[:2])  # fixed poses did not move
    assert ours.cost_after < ours.cost_before


def test_outliers_are_found_and_leave_the_solution():
    """Gross outliers fail the chi-square test and the second round solves without them: the free poses
    come back to the truth to within the noise."""
    p, T_wc, points, bad = _problem(5, outliers=10, sigma=0.5)
    res = bundle_adjust(p, rounds=3, iterations=20)
    assert not res.inliers[bad].any()
    assert res.inliers.mean() > 0.92  # the 95 % chi-square test also rejects ~5 % of good ones
    for i in range(2, len(T_wc)):
        err = np.linalg.inv(res.T_cw[i])[:3, 3] - T_wc[i][:3, 3]
        assert np.linalg.norm(err) < 2e-3, (i, err)
    start_err = [np.linalg.norm(np.linalg.inv(p.T_cw[i])[:3, 3] - T_wc[i][:3, 3]) for i in range(2, len(T_wc))]
    assert max(start_err) > 5e-3  # the start was off
    np.testing.assert_array_equal(chi2_inliers(p, res.T_cw, res.points_w), res.inliers)


def test_no_free_pose_moves_points_only():
    p, _, _, _ = _problem(3)
    p.fixed[:] = True
    res = bundle_adjust(p, rounds=1, iterations=30)
    np.testing.assert_array_equal(res.T_cw, p.T_cw)
    assert res.cost_after < res.cost_before
