"""Camera pose from 2D-3D matches: PnP RANSAC (OpenCV) and a robust motion-only refinement.

Poses here are world-to-camera `T_cw` (OpenCV's rvec/tvec convention, X_c = R X_w + t). The refinement
is Gauss-Newton on SE(3) (left perturbation) with a Huber kernel, like ORB-SLAM2's motion-only BA for
RGB-D: every match has a reprojection residual (u, v) [px], and matches whose current feature has a valid
depth also a disparity residual bf/z_pred - bf/z_meas [px] of a virtual stereo rig with baseline b, so
the current depth constrains the pose too. Residuals are whitened by the pyramid level's pixel sigma;
after each round the inliers are re-classified by chi-square (5.991 for 2 dof, 7.815 for 3 dof).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

CHI2_MONO = 5.991
CHI2_STEREO = 7.815
# Gauss-Newton stops when the twist update is smaller [rad, m]. The robust iterations shrink the update ~10x
# per step, so the pose is then within ~1e-6 of the fixed point, far below the frontend's error (~1 cm).
STEP_TOLERANCE = 1e-5
_I3 = np.eye(3)
_I6 = np.eye(6)


def to_rvec_tvec(T_cw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    rvec, _ = cv2.Rodrigues(T_cw[:3, :3])
    return rvec.reshape(3, 1), T_cw[:3, 3].reshape(3, 1).copy()


def from_rvec_tvec(rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], _ = cv2.Rodrigues(np.asarray(rvec, np.float64).reshape(3, 1))
    T[:3, 3] = np.asarray(tvec, np.float64).reshape(3)
    return T


def _i_k_k2(p: float, q: float, w: list[float], theta2: float) -> list[list[float]]:
    """Rows of I + p K + q K^2 with K = [w]x (so K^2 = w w^T - |w|^2 I)."""
    x, y, z = w
    return [
        [1.0 + q * (x * x - theta2), q * x * y - p * z, q * x * z + p * y],
        [q * x * y + p * z, 1.0 + q * (y * y - theta2), q * y * z - p * x],
        [q * x * z - p * y, q * y * z + p * x, 1.0 + q * (z * z - theta2)],
    ]


def se3_exp(xi: np.ndarray) -> np.ndarray:
    """exp of a twist [omega, v] -> 4x4: R = I + a K + b K^2, t = (I + b K + c K^2) v with K = [omega]x.

    In python floats: for 3x3 matrices numpy's per-call cost is several times the arithmetic.
    """
    w, v = [float(e) for e in xi[:3]], [float(e) for e in xi[3:]]
    theta2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    if theta2 < 1e-20:
        R, V = _i_k_k2(1.0, 0.0, w, theta2), _i_k_k2(0.5, 0.0, w, theta2)  # first order
    else:
        theta = math.sqrt(theta2)
        a, b = math.sin(theta) / theta, (1.0 - math.cos(theta)) / theta2
        R, V = _i_k_k2(a, b, w, theta2), _i_k_k2(b, (1.0 - a) / theta2, w, theta2)
    t = [row[0] * v[0] + row[1] * v[1] + row[2] * v[2] for row in V]
    return np.array([R[0] + [t[0]], R[1] + [t[1]], R[2] + [t[2]], [0.0, 0.0, 0.0, 1.0]])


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


@dataclass
class _Correspondences:
    """Per-match constants of the refinement, coordinates as rows (k, n) so every slice is contiguous."""

    points_w: np.ndarray  # (3, n) world points
    offset_px: np.ndarray  # (2, n) principal point - measured pixel
    disparity_px: np.ndarray  # (n,) measured bf / z, 0 without depth
    bf_px_m: np.ndarray  # (n,) bf where the depth was measured, else 0 (no disparity residual)
    inv_sigma: np.ndarray  # (n,) 1 / pixel sigma of the feature's pyramid level
    huber: np.ndarray  # (n,) Huber threshold of the whitened residual norm (2 or 3 dof)
    chi2_max: np.ndarray  # (n,) inlier threshold of the whitened squared residual
    focal_px: np.ndarray  # (2, 1) fx, fy

    def subset(self, mask: np.ndarray) -> _Correspondences:
        return _Correspondences(
            self.points_w[:, mask], self.offset_px[:, mask], self.disparity_px[mask], self.bf_px_m[mask],
            self.inv_sigma[mask], self.huber[mask], self.chi2_max[mask], self.focal_px,
        )

    def residuals(self, T: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(camera points (3, n), inverse depth (n,) with 0 behind the camera, residuals (u, v, d) (3, n) [px])."""
        Xc = T[:3, :3] @ self.points_w + T[:3, 3:]
        zi = np.divide(1.0, Xc[2], out=np.zeros(Xc.shape[1]), where=Xc[2] > 1e-3)
        r = np.empty_like(Xc)
        r[:2] = self.focal_px * Xc[:2] * zi + self.offset_px
        r[2] = self.bf_px_m * zi - self.disparity_px
        return Xc, zi, r

    def inliers(self, T: np.ndarray) -> np.ndarray:
        """Chi-square test of every match in front of the camera."""
        _, zi, r = self.residuals(T)
        chi2 = np.einsum("kn,kn->n", r, r) * (self.inv_sigma * self.inv_sigma)
        return (chi2 < self.chi2_max) & (zi > 0)

    def normal_equations(self, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """H = J^T W J and g = J^T W r of the Huber-weighted, whitened residuals (left-perturbation twist).

        A point behind the camera has inverse depth 0, so its Jacobian rows are 0 and it adds nothing.
        """
        Xc, zi, r = self.residuals(T)
        err = np.sqrt(np.einsum("kn,kn->n", r, r)) * self.inv_sigma  # whitened residual norm
        w = np.minimum(1.0, self.huber / np.maximum(err, 1e-12)) * (self.inv_sigma * self.inv_sigma)
        # Jacobian (twist [omega, v], residual (u, v, d), n): rows [Xc x dX, dX] with dX = d(u, v, d)/d(Xc)
        J = np.zeros((6, 3, len(zi)))
        dX = J[3:]  # (coordinate, residual, n), also the translation block
        fz = self.focal_px * zi
        dX[0, 0], dX[1, 1] = fz
        dX[2, :2] = -fz * Xc[:2] * zi
        dX[2, 2] = -self.bf_px_m * zi * zi
        x, y, z = Xc
        J[0] = y * dX[2] - z * dX[1]
        J[1] = z * dX[0] - x * dX[2]
        J[2] = x * dX[1] - y * dX[0]
        JW = (J * w).reshape(6, -1)
        return JW @ J.reshape(6, -1).T, JW @ r.reshape(-1)


def _correspondences(
    points_w: np.ndarray, uv: np.ndarray, sigma_px: np.ndarray, depth_meas_m: np.ndarray, K: np.ndarray,
    baseline_m: float,
) -> _Correspondences:
    bf = baseline_m * float(K[0, 0])
    has_depth = (depth_meas_m > 0) & (bf > 0)
    return _Correspondences(
        points_w=np.ascontiguousarray(points_w.T, np.float64),
        offset_px=K[:2, 2:] - uv.T,
        disparity_px=np.where(has_depth, bf / np.where(has_depth, depth_meas_m, 1.0), 0.0),
        bf_px_m=np.where(has_depth, bf, 0.0),
        inv_sigma=1.0 / sigma_px,
        huber=np.where(has_depth, math.sqrt(CHI2_STEREO), math.sqrt(CHI2_MONO)),
        chi2_max=np.where(has_depth, CHI2_STEREO, CHI2_MONO),
        focal_px=np.array([[K[0, 0]], [K[1, 1]]]),
    )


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
    matches = _correspondences(points_w, uv, sigma_px, depth_meas_m, K, baseline_m)
    use = initial_inliers.copy()
    T = T_cw.copy()
    total_its = 0
    for _ in range(rounds):
        if use.sum() < 4:
            break
        inliers = matches.subset(use)
        for _ in range(iterations):
            total_its += 1
            H, grad = inliers.normal_equations(T)
            # cv2.solve: a third of np.linalg.solve's per-call cost at 6x6; False if H is singular
            ok, dx = cv2.solve(H + 1e-9 * _I6, -grad.reshape(6, 1), flags=cv2.DECOMP_CHOLESKY)
            if not ok:
                break
            dx = dx.reshape(6)
            T = se3_exp(dx) @ T
            if np.sqrt(dx @ dx) < STEP_TOLERANCE:
                break
        # re-classify every match with the refined pose
        new_use = matches.inliers(T)
        converged = np.array_equal(new_use, use)
        use = new_use
        if converged:
            break  # the inlier set is stable: further rounds would repeat the same solve
    return RefineResult(T, use, total_its)


def pose_information(
    T_cw: np.ndarray, points_w: np.ndarray, uv: np.ndarray, sigma_px: np.ndarray, depth_meas_m: np.ndarray,
    K: np.ndarray, baseline_m: float,
) -> np.ndarray:
    """The 6x6 information (Gauss-Newton J^T W J, Huber-weighted) of T_cw from these matches, left-perturbation
    twist [omega, v]: the inverse covariance of the pose that `refine_pose` would find."""
    matches = _correspondences(points_w, uv, sigma_px, depth_meas_m, K, baseline_m)
    return matches.normal_equations(T_cw)[0]
