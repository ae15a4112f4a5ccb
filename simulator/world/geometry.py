"""Frames and the pinhole camera in the renderer's (OpenGL) conventions.

- World: z up. Robot base: x forward, y left, z up. Camera optical frame: x right, y down, z forward
  (what OpenCV, TUM and the frontend use). Poses are 4x4 `a_T_b` mapping b coordinates into a.
- OpenGL eye frame: x right, y up, looking down -z, so gl = diag(1, -1, -1) * optical.
- Pixel centres sit at integer (u, v) = (fx x/z + cx, fy y/z + cy), OpenCV's convention.
  TinyRenderer samples pixel (u, v) at the integer window coordinates (u, H - 1 - v) (the pixel's
  corner, not its centre, measured: an oblique plane's depth came out shifted by half a pixel), so
  the projection matrix maps the ideal (u, v) there.
"""

from __future__ import annotations

import math

import numpy as np

from simulator.camera import CameraIntrinsics

# Columns: the optical frame's axes in the base frame (x_opt = -y_base, y_opt = -z_base, z_opt = x_base).
BASE_R_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
_GL_FROM_OPTICAL = np.diag([1.0, -1.0, -1.0, 1.0])
FAR_FRACTION = 0.99  # depth beyond this fraction of the far plane means 'nothing hit'


def planar_pose(x: float, y: float, yaw_rad: float) -> np.ndarray:
    """world_T_base of a robot on the floor."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    T = np.eye(4)
    T[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    T[:2, 3] = (x, y)
    return T


def mount_transform(height_m: float, forward_m: float, pitch_deg: float) -> np.ndarray:
    """base_T_cam: the optical frame on the base, pitched down by `pitch_deg` about the base y axis."""
    p = math.radians(pitch_deg)
    c, s = math.cos(p), math.sin(p)
    R_pitch = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # +p turns x towards -z
    T = np.eye(4)
    T[:3, :3] = R_pitch @ BASE_R_OPTICAL
    T[:3, 3] = (forward_m, 0.0, height_m)
    return T


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray | None = None) -> np.ndarray:
    """world_T_cam (optical frame) at `eye` looking at `target` with image-up along `up` (default z)."""
    up = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - np.asarray(eye, dtype=np.float64)
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, y, z])
    T[:3, 3] = eye
    return T


def gl_view_matrix(world_T_cam: np.ndarray) -> list[float]:
    """pybullet's viewMatrix (column-major 16 floats): world -> OpenGL eye coordinates."""
    view = _GL_FROM_OPTICAL @ np.linalg.inv(world_T_cam)
    return [float(v) for v in view.T.reshape(-1)]


def gl_projection_matrix(intr: CameraIntrinsics, near_m: float, far_m: float) -> list[float]:
    """pybullet's projectionMatrix (column-major) reproducing the intrinsics exactly, any (cx, cy)."""
    W, H = intr.width, intr.height
    n, f = near_m, far_m
    P = np.zeros((4, 4))
    P[0, 0] = 2.0 * intr.fx / W
    P[0, 2] = (W - 2.0 * intr.cx) / W  # ndc_x = 2 u / W - 1
    P[1, 1] = 2.0 * intr.fy / H
    P[1, 2] = (2.0 * (intr.cy + 1.0) - H) / H  # ndc_y = 2 (H - 1 - v) / H - 1
    P[2, 2] = -(f + n) / (f - n)
    P[2, 3] = -2.0 * f * n / (f - n)
    P[3, 2] = -1.0
    return [float(v) for v in P.T.reshape(-1)]


def linearize_depth(buffer: np.ndarray, near_m: float, far_m: float) -> np.ndarray:
    """Depth-buffer values in [0, 1] -> metric z along the optical axis (float64).

    Pixels where nothing was drawn hold the cleared buffer (the far plane, up to float32 rounding):
    anything beyond 99 % of `far_m` is returned as inf (no surface).
    """
    d = np.asarray(buffer, dtype=np.float64)
    with np.errstate(divide="ignore"):
        z = far_m * near_m / (far_m - (far_m - near_m) * d)
    z[~(z < FAR_FRACTION * far_m)] = np.inf
    return z
