"""What a frame's keypoints measure, before tracking: depth (with edge rejection), undistortion, and
rolling-shutter compensation. Pure functions of arrays; the frontend calls them in this order."""

from __future__ import annotations

import cv2
import numpy as np


class DepthSampler:
    """Depth at keypoints, rejecting readings on depth discontinuities.

    A corner on an occluding edge gets a mixed, unreliable depth (and on real Kinect data the depth is
    slightly misregistered there). Inverse depth is linear in the pixel coordinates on any plane, so a
    plane fitted to the inverse depth of the (2r+1)^2 patch around the keypoint leaves only sensor noise
    on smooth, also slanted, surfaces (Kinect: sigma(1/z) ~ 1.4e-3 1/m); a larger deviation, or a hole
    in the patch, rejects the reading (depth 0).
    """

    def __init__(self, min_depth_m: float, max_depth_m: float, patch_radius_px: int, max_inv_residual: float):
        self.min_depth_m = min_depth_m
        self.max_depth_m = max_depth_m
        self.max_inv_residual = max_inv_residual
        self.radius = patch_radius_px
        dv, du = np.mgrid[-patch_radius_px : patch_radius_px + 1, -patch_radius_px : patch_radius_px + 1]
        self._design = np.stack([np.ones(dv.size), du.reshape(-1), dv.reshape(-1)])  # (3, P): 1, du, dv
        self._fit = np.linalg.pinv(self._design.T)  # (3, P): patch -> plane coefficients (least squares)

    def sample(self, uv: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
        """Depth [m] at pixel positions `uv` (N, 2); 0 where missing, out of range or on an edge."""
        if len(uv) == 0:
            return np.zeros(0)
        h, w = depth_m.shape[:2]
        u = np.clip(np.rint(uv[:, 0]).astype(np.int64), 0, w - 1)
        v = np.clip(np.rint(uv[:, 1]).astype(np.int64), 0, h - 1)
        z = depth_m[v, u].astype(np.float64)
        ok = np.isfinite(z) & (z >= self.min_depth_m) & (z <= self.max_depth_m)
        if self.radius > 0:
            side = np.arange(-self.radius, self.radius + 1)
            rows = np.clip(v[:, None] + side, 0, h - 1) * w
            cols = np.clip(u[:, None] + side, 0, w - 1)
            pixels = (rows[:, :, None] + cols[:, None, :]).reshape(len(uv), -1)  # row-major, as the design
            patch = np.take(depth_m.reshape(-1), pixels).astype(np.float64)
            valid = patch > 0
            inv = 1.0 / np.where(valid, patch, np.inf)  # 0 where depth is missing
            # einsum, not @: OpenBLAS would start threads for (N, P) x (P, 3), which then spin on the other core
            plane = np.einsum("nk,kp->np", np.einsum("np,kp->nk", inv, self._fit), self._design)
            ok &= valid.all(axis=1) & (np.abs(inv - plane).max(axis=1) <= self.max_inv_residual)
        return np.where(ok, z, 0.0)


def undistort(uv: np.ndarray, K: np.ndarray, distortion: np.ndarray) -> np.ndarray:
    """Distorted pixels (N, 2) -> ideal pinhole pixels of the same K (OpenCV distortion model)."""
    if len(uv) == 0:
        return uv
    out = cv2.undistortPoints(uv.reshape(-1, 1, 2).astype(np.float32), K, distortion, P=K)
    return np.asarray(out).reshape(-1, 2).astype(np.float32)


def rolling_shutter_correct(
    uv: np.ndarray,
    K: np.ndarray,
    height: int,
    readout_s: float,
    velocity: np.ndarray,
    velocity_dt_s: float,
    depth_m: np.ndarray | None = None,
) -> np.ndarray:
    """Move keypoints to where a global shutter at the middle row would have seen them.

    Row v is read delta = (v / H - 1/2) * readout seconds after the middle row. Under the constant-velocity
    model (`velocity` = T_prev_cur, the motion over `velocity_dt_s`, twist (omega, t) to first order) a
    static point seen at row v at X_obs (camera frame) was at X_mid = X_obs + delta / dt * (omega x X_obs + t)
    in the middle-row camera. With `depth_m` (0 = none) the translation enters where the depth is known (it
    matters close up: 0.4 m/s for 15 ms is 3 px at 1 m); without it only the rotation is undone.
    """
    rvec, _ = cv2.Rodrigues(velocity[:3, :3])
    omega = np.asarray(rvec).reshape(3)
    frac = (uv[:, 1].astype(np.float64) / height - 0.5) * (readout_s / velocity_dt_s)
    bearing = np.stack([(uv[:, 0] - K[0, 2]) / K[0, 0], (uv[:, 1] - K[1, 2]) / K[1, 1], np.ones(len(uv))], axis=1)
    step = np.cross(omega[None, :], bearing)  # omega x b
    if depth_m is not None:
        inv_z = np.divide(1.0, depth_m, out=np.zeros(len(uv)), where=depth_m > 0)
        step += inv_z[:, None] * velocity[:3, 3][None, :]  # t / z, in bearing units
    corrected = bearing + frac[:, None] * step
    z = corrected[:, 2]
    u = K[0, 0] * corrected[:, 0] / z + K[0, 2]
    v = K[1, 1] * corrected[:, 1] / z + K[1, 2]
    return np.stack([u, v], axis=1).astype(np.float32)


def motion_rate(motion: np.ndarray, dt_s: float) -> np.ndarray:
    """(6,) rate [rad/s, m/s] of the motion T_prev_cur (4, 4) over `dt_s`: rotation vector and translation."""
    rvec, _ = cv2.Rodrigues(motion[:3, :3])
    return np.concatenate([np.asarray(rvec).reshape(3), motion[:3, 3]]) / dt_s


def motion_over(rate: np.ndarray, dt_s: float) -> np.ndarray:
    """The motion (4, 4) at the constant `rate` of `motion_rate` over `dt_s`."""
    T = np.eye(4)
    T[:3, :3], _ = cv2.Rodrigues(rate[:3] * dt_s)
    T[:3, 3] = rate[3:] * dt_s
    return T


def smooth_rate(previous: np.ndarray | None, measured: np.ndarray, dt_s: float, time_constant_s: float) -> np.ndarray:
    """Exponential smoothing of a motion rate with a time constant: the new measurement weighs 1 - exp(-dt/tau),
    so the filter remembers the same span in seconds at every frame rate (tau 0 or no previous: `measured`)."""
    if previous is None or time_constant_s <= 0:
        return measured
    weight = 1.0 - float(np.exp(-dt_s / time_constant_s))
    return weight * measured + (1.0 - weight) * previous
