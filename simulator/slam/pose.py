"""Camera pose from 2D-3D matches: PnP RANSAC (OpenCV) and a robust motion-only refinement.

Poses here are world-to-camera `T_cw` (OpenCV's rvec/tvec convention, X_c = R X_w + t). The refinement
is Gauss-Newton on SE(3) (left perturbation) with a Huber kernel, like ORB-SLAM2's motion-only BA for
RGB-D: every match has a reprojection residual (u, v) [px], and matches whose current feature has a valid
depth also a disparity residual bf/z_pred - bf/z_meas [px] of a virtual stereo rig with baseline b, so
the current depth constrains the pose too. Residuals are whitened by the pyramid level's pixel sigma;
after each round the inliers are re-classified by chi-square (5.991 for 2 dof, 7.815 for 3 dof).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

CHI2_MONO = 5.991
CHI2_STEREO = 7.815


def to_rvec_tvec(T_cw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    rvec, _ = cv2.Rodrigues(T_cw[:3, :3])
    return rvec.reshape(3, 1), T_cw[:3, 3].reshape(3, 1).copy()


def from_rvec_tvec(rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], _ = cv2.Rodrigues(np.asarray(rvec, np.float64).reshape(3, 1))
    T[:3, 3] = np.asarray(tvec, np.float64).reshape(3)
    return T


def se3_exp(xi: np.ndarray) -> np.ndarray:
    """exp of a twist [omega, v] -> 4x4 (first-order translation is fine for small GN steps)."""
    omega, v = xi[:3], xi[3:]
    theta = float(np.linalg.norm(omega))
    K = np.array([[0.0, -omega[2], omega[1]], [omega[2], 0.0, -omega[0]], [-omega[1], omega[0], 0.0]])
    if theta < 1e-10:
        R = np.eye(3) + K
        V = np.eye(3) + 0.5 * K
    else:
        a = np.sin(theta) / theta
        b = (1.0 - np.cos(theta)) / theta**2
        c = (1.0 - a) / theta**2
        R = np.eye(3) + a * K + b * K @ K
        V = np.eye(3) + b * K + c * K @ K
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = V @ v
    return T


@dataclass
class PnpResult:
    ok: bool
    T_cw: np.ndarray
    inliers: np.ndarray  # indices into the matches
    iterations: int  # RANSAC iterations (OpenCV's adaptive count, reconstructed)


def ransac_iterations_needed(inlier_fraction: float, confidence: float, cap: int, sample_size: int = 4) -> int:
    """OpenCV's RANSACUpdateNumIters: iterations for `confidence` at the found inlier fraction."""
    w = min(max(inlier_fraction, 1e-9), 1.0)
    denom = np.log(max(1.0 - w**sample_size, 1e-300))
    if denom >= 0 or w >= 1.0:
        return 1
    n = np.log(max(1.0 - confidence, 1e-300)) / denom
    return int(min(cap, max(1, np.ceil(n))))


def pnp_ransac(
    points_w: np.ndarray,
    uv: np.ndarray,
    K: np.ndarray,
    guess_T_cw: np.ndarray | None,
    iterations: int,
    reprojection_px: float,
    confidence: float,
    seed: int,
) -> PnpResult:
    """cv2.solvePnPRansac with a fixed RNG seed; uses the guess as starting point when given."""
    if len(points_w) < 6:
        return PnpResult(False, np.eye(4) if guess_T_cw is None else guess_T_cw, np.zeros(0, np.int64), 0)
    cv2.setRNGSeed(seed)
    obj = np.ascontiguousarray(points_w, np.float64).reshape(-1, 1, 3)
    img = np.ascontiguousarray(uv, np.float64).reshape(-1, 1, 2)
    if guess_T_cw is not None:
        rvec, tvec = to_rvec_tvec(guess_T_cw)
        ok, rvec, tvec, inl = cv2.solvePnPRansac(
            obj, img, K, None, rvec, tvec, useExtrinsicGuess=True, iterationsCount=iterations,
            reprojectionError=reprojection_px, confidence=confidence, flags=cv2.SOLVEPNP_EPNP,
        )
    else:
        ok, rvec, tvec, inl = cv2.solvePnPRansac(
            obj, img, K, None, iterationsCount=iterations, reprojectionError=reprojection_px,
            confidence=confidence, flags=cv2.SOLVEPNP_EPNP,
        )
    if not ok or inl is None or len(inl) < 4:
        return PnpResult(False, np.eye(4) if guess_T_cw is None else guess_T_cw, np.zeros(0, np.int64), iterations)
    inliers = inl.reshape(-1).astype(np.int64)
    its = ransac_iterations_needed(len(inliers) / len(points_w), confidence, iterations)
    return PnpResult(True, from_rvec_tvec(rvec, tvec), inliers, its)


@dataclass
class RefineResult:
    T_cw: np.ndarray
    inlier_mask: np.ndarray  # (K,) bool over all matches given
    iterations: int


def refine_pose(
    T_cw: np.ndarray,
    points_w: np.ndarray,
    uv: np.ndarray,
    sigma_px: np.ndarray,
    depth_meas_m: np.ndarray,
    K: np.ndarray,
    baseline_m: float,
    initial_inliers: np.ndarray,
    rounds: int,
    iterations: int,
) -> RefineResult:
    """Robust motion-only refinement of T_cw over all matches (see module docstring)."""
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    bf = baseline_m * fx
    has_depth = (depth_meas_m > 0) & (bf > 0)
    inv_sigma = 1.0 / sigma_px
    use = initial_inliers.copy()
    T = T_cw.copy()
    total_its = 0
    huber_mono = np.sqrt(CHI2_MONO)
    huber_stereo = np.sqrt(CHI2_STEREO)
    d_meas = np.where(has_depth, bf / np.where(has_depth, depth_meas_m, 1.0), 0.0)
    for _ in range(rounds):
        if use.sum() < 4:
            break
        P, s, q, hd, dm = points_w[use], inv_sigma[use], uv[use], has_depth[use], d_meas[use]
        thr = np.where(hd, huber_stereo, huber_mono)
        n = len(P)
        J = np.zeros((3, n, 6))  # rows d(u, v, d)/d(twist [omega, v]) = [Xc x dX, dX], dX = d(u, v, d)/d(Xc)
        R = np.empty((3, n))  # raw residuals [px]
        for _ in range(iterations):
            total_its += 1
            Xc = P @ T[:3, :3].T + T[:3, 3]
            x, y, z = Xc[:, 0], Xc[:, 1], Xc[:, 2]
            valid = z > 1e-3
            zi = 1.0 / np.where(valid, z, 1.0)
            zi2 = zi * zi
            R[0] = fx * x * zi + cx - q[:, 0]
            R[1] = fy * y * zi + cy - q[:, 1]
            R[2] = np.where(hd, bf * zi - dm, 0.0)
            err = np.sqrt(np.einsum("kn,kn->n", R, R)) * s  # whitened residual norm
            w = np.where(err <= thr, 1.0, thr / np.maximum(err, 1e-12)) * valid
            a, c = fx * zi, -fx * x * zi2
            b, e = fy * zi, -fy * y * zi2
            g = -bf * zi2 * hd
            J[0, :, 0], J[0, :, 1], J[0, :, 2], J[0, :, 3], J[0, :, 5] = y * c, z * a - x * c, -y * a, a, c
            J[1, :, 0], J[1, :, 1], J[1, :, 2], J[1, :, 4], J[1, :, 5] = y * e - z * b, -x * e, x * b, b, e
            J[2, :, 0], J[2, :, 1], J[2, :, 5] = y * g, -x * g, g
            Jf = J.reshape(3 * n, 6)
            JtW = Jf.T * np.tile(w * s * s, 3)
            H = JtW @ Jf
            grad = JtW @ R.reshape(-1)
            try:
                dx = -np.linalg.solve(H + 1e-9 * np.eye(6), grad)
            except np.linalg.LinAlgError:
                break
            T = se3_exp(dx) @ T
            if np.linalg.norm(dx) < 1e-6:
                break
        # re-classify every match with the refined pose
        Xc = points_w @ T[:3, :3].T + T[:3, 3]
        z = Xc[:, 2]
        valid = z > 1e-3
        zi = 1.0 / np.where(valid, z, 1.0)
        eu = (fx * Xc[:, 0] * zi + cx - uv[:, 0]) * inv_sigma
        ev = (fy * Xc[:, 1] * zi + cy - uv[:, 1]) * inv_sigma
        ed = np.where(has_depth, (bf * zi - d_meas) * inv_sigma, 0.0)
        chi2 = eu * eu + ev * ev + ed * ed
        new_use = valid & (chi2 < np.where(has_depth, CHI2_STEREO, CHI2_MONO))
        converged = np.array_equal(new_use, use)
        use = new_use
        if converged:
            break  # the inlier set is stable: further rounds would repeat the same solve
    return RefineResult(T, use, total_its)
