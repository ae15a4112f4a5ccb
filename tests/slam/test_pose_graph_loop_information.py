"""Loop factors' information from the PnP solver: the analytic Jacobian, and calibration by Monte Carlo."""

import cv2
import gtsam
import numpy as np
import pytest

from simulator.camera import CameraIntrinsics
from simulator.slam.backend import CloudBackend
from simulator.slam.backend_config import BackendConfig, InformationSource
from simulator.slam.loop_closure import LoopResult, pnp_information
from simulator.slam.pose_graph import diagonal_information
from simulator.slam.vocabulary import train_vocabulary

K = CameraIntrinsics(640, 480, 517.3, 516.5, 318.6, 255.3).matrix


def _scene(rng: np.random.Generator, n: int = 120) -> tuple[np.ndarray, np.ndarray]:
    """Points in the candidate camera (1-4 m ahead, in view) and the query pose Z in the candidate frame."""
    depth = rng.uniform(1.0, 4.0, n)
    uv = rng.uniform([20, 20], [620, 460], (n, 2))
    pts = np.column_stack([(uv[:, 0] - K[0, 2]) / K[0, 0] * depth, (uv[:, 1] - K[1, 2]) / K[1, 1] * depth, depth])
    z = gtsam.Pose3.Expmap(np.array([0.05, -0.08, 0.03, 0.10, -0.05, 0.08])).matrix()
    return pts, z


def _project(pts_cand: np.ndarray, t_query_cand: np.ndarray) -> np.ndarray:
    p = pts_cand @ t_query_cand[:3, :3].T + t_query_cand[:3, 3]
    return np.column_stack([K[0, 0] * p[:, 0] / p[:, 2] + K[0, 2], K[1, 1] * p[:, 1] / p[:, 2] + K[1, 2]])


def test_jacobian_matches_numeric_derivative_of_gtsam_retraction():
    rng = np.random.default_rng(0)
    pts, z = _scene(rng, 40)
    uv = _project(pts, np.linalg.inv(z)) + rng.normal(0, 0.8, (40, 2))
    info, sigma = pnp_information(pts, uv, K, np.linalg.inv(z))

    def residual(xi: np.ndarray) -> np.ndarray:
        moved = gtsam.Pose3(z).compose(gtsam.Pose3.Expmap(xi)).matrix()  # Z Exp(xi), GTSAM's tangent
        return (_project(pts, np.linalg.inv(moved)) - uv).ravel()

    h = 1e-6
    J = np.column_stack([(residual(h * e) - residual(-h * e)) / (2 * h) for e in np.eye(6)])
    r0 = residual(np.zeros(6))
    assert sigma == pytest.approx(np.sqrt(r0 @ r0 / (2 * 40 - 6)), rel=1e-12)
    np.testing.assert_allclose(info, J.T @ J / sigma**2, rtol=1e-5, atol=1e-6 * np.abs(info).max())


def _solve(pts: np.ndarray, uv: np.ndarray) -> np.ndarray:
    ok, rvec, tvec = cv2.solvePnP(pts, uv, K, None, flags=cv2.SOLVEPNP_EPNP)
    assert ok
    rvec, tvec = cv2.solvePnPRefineLM(pts, uv, K, None, rvec, tvec)
    t = np.eye(4)
    t[:3, :3] = cv2.Rodrigues(rvec)[0]
    t[:3, 3] = tvec.ravel()
    return t


@pytest.mark.parametrize(("pixel_sigma", "depth_noise"), [(0.7, 0.0), (1.5, 0.0), (0.7, 0.01)])
def test_information_is_calibrated(pixel_sigma, depth_noise):
    # Over repeated noisy PnP problems the error xi = Log(Z_est^-1 Z_true) has Mahalanobis norm
    # xi^T Omega xi with mean 6 (chi² with 6 dof) when Omega is right, whatever the pixel noise. With 1 %
    # depth noise on the 3D points (which Omega does not model; the residual variance absorbs part of it)
    # it stays within 1.5x. Fixed sigmas (0.02 rad, 0.05 m) are off by orders of magnitude.
    rng = np.random.default_rng(1)
    pts, z = _scene(rng)
    fixed = diagonal_information(0.02, 0.05)
    m, m_fixed = [], []
    for _ in range(300):
        uv = _project(pts, np.linalg.inv(z)) + rng.normal(0, pixel_sigma, (len(pts), 2))
        noisy = pts * (1 + rng.normal(0, depth_noise, (len(pts), 1)))
        t = _solve(noisy, uv)
        info, _ = pnp_information(noisy, uv, K, t)
        xi = gtsam.Pose3.Logmap(gtsam.Pose3(np.linalg.inv(t)).between(gtsam.Pose3(z)))
        m.append(xi @ info @ xi)
        m_fixed.append(xi @ fixed @ xi)
    mean = float(np.mean(m))
    if depth_noise == 0:
        assert 5.3 < mean < 6.7, mean  # std of the mean of 300 chi²(6) draws: 0.2
    else:
        assert 4.0 < mean < 9.0, mean
    assert np.mean(m_fixed) < 0.01


def test_backend_loop_factor_uses_the_configured_information():
    voc = train_vocabulary([np.random.default_rng(0).integers(0, 256, (200, 32), dtype=np.uint8)], k=4, depth=2, seed=0)
    info = np.diag([4e4] * 3 + [9e4] * 3)
    res = LoopResult((0, 30), (0, 3), 0.5, True, "ok", 80, 60, np.eye(4), info, 0.6)
    be = CloudBackend(BackendConfig(), voc)
    assert be.config.loop_information == InformationSource.PNP
    np.testing.assert_array_equal(be._loop_spec(res).information, info)
    be = CloudBackend(BackendConfig(loop_information="fixed", loop_sigma_rot_rad=0.1, loop_sigma_trans_m=0.2), voc)
    np.testing.assert_allclose(be._loop_spec(res).information, diagonal_information(0.1, 0.2))
