"""A depth image as a 2-D range scan, one ray per image column (as ROS depthimage_to_laserscan does).

Every column of the depth image is back-projected (every `row_stride`-th row) into a level frame: z up,
zero at the floor. For a ground robot that is its base frame, reached through the camera's mount
(base_T_cam, a fixed calibration like the intrinsics), so odometry drift in height, roll or pitch cannot
turn the floor into obstacles; without a known mount it is the keyframe's odometry frame. In each column:

- the points whose height lies in the obstacle band [z_min, z_max] are returns; the nearest surface
  among them lies at the median range of its returns (sorted by range from the nearest, up to the first
  gap wider than `surface_gap_m`: laser-scan segmentation by breakpoints), and if that is within
  `max_range_m` the ray ends there, on an obstacle (`hit`). Not at the nearest return: depth noise grows
  as z^2 (a Kinect's sigma is 1.4e-3 z^2), and the nearest of a column's ~70 noisy returns from one wall
  lies about two sigmas in front of it (16 cm at 7.5 m), an obstacle drawn where there is floor;
- without such a surface, the column still saw free space as far as its farthest reading (floor, points
  above the band, or a surface beyond the range), up to `max_range_m`: the ray clears to there and ends
  without an obstacle;
- a column without any valid reading (everything nearer than the sensor's minimum range) gives no ray.

Rays are kept as (bearing from the camera's heading, horizontal range from the camera, hit), with the
heading in the level frame, so the scan can be cast again from any later (optimised) pose: the level
frame's pose in the grid places them (`placement`).
"""

from dataclasses import dataclass

import numpy as np

from simulator.camera import CameraIntrinsics

SURFACE_GAP_M = 0.1  # two cells: a wall's returns at 8 m lie within centimetres of each other, two surfaces farther


@dataclass(frozen=True)
class PlanarScan:
    """Rays from the camera in the level frame, sorted by bearing (radians, counter-clockwise from the
    camera's heading, which is `heading_rad` from the level frame's x axis)."""

    bearing_rad: np.ndarray  # (R,) float32
    range_m: np.ndarray  # (R,) float32, horizontal distance from the sensor
    hit: np.ndarray  # (R,) bool: True = the ray ends on an obstacle, False = free up to its range
    heading_rad: float = 0.0

    def __len__(self) -> int:
        return len(self.range_m)

    @property
    def nbytes(self) -> int:
        return int(self.bearing_rad.nbytes + self.range_m.nbytes + self.hit.nbytes)


def heading_rad(pose: np.ndarray) -> float:
    """Yaw of the camera's optical axis (its z column) projected on the floor plane of a z-up frame."""
    return float(np.arctan2(pose[1, 2], pose[0, 2]))


def planar_yaw_rad(pose: np.ndarray) -> float:
    """Yaw of a frame's x axis (its first column) on the floor plane of a z-up frame."""
    return float(np.arctan2(pose[1, 0], pose[0, 0]))


def nearest_surface_m(returns_m: np.ndarray, gap_m: float) -> np.ndarray:
    """Per column of `returns_m` (rows x columns, inf where a pixel is no return): the median range of the
    nearest surface's returns (sorted from the nearest up to the first gap wider than `gap_m`); inf for a
    column without returns."""
    ranges = np.sort(np.ascontiguousarray(returns_m.T), axis=1)  # one column a row: a contiguous sort
    with np.errstate(invalid="ignore"):  # inf - inf: no gap among the non-returns
        gaps = np.diff(ranges, axis=1) > gap_m  # inf - finite counts as a gap: the end of the returns
    ends = np.where(gaps.any(axis=1), gaps.argmax(axis=1) + 1, ranges.shape[1])  # the nearest surface's size
    lower, upper = (ends - 1) // 2, ends // 2
    lines = np.arange(ranges.shape[0])
    median = 0.5 * (ranges[lines, lower] + ranges[lines, upper])
    return np.where(np.isfinite(ranges[:, 0]), median, np.inf).astype(np.float32)


def planar_scan(
    depth_m: np.ndarray,
    intrinsics: CameraIntrinsics,
    level_T_cam: np.ndarray,
    z_min_m: float,
    z_max_m: float,
    max_range_m: float,
    min_depth_m: float,
    max_depth_m: float,
    row_stride: int = 1,
    surface_gap_m: float = SURFACE_GAP_M,
) -> PlanarScan:
    """One ray per depth column with a reading (see the module docstring)."""
    depth = np.asarray(depth_m, dtype=np.float32)[::row_stride]
    h, w = depth.shape
    v = (np.arange(0, depth_m.shape[0], row_stride, dtype=np.float32)[:h] - np.float32(intrinsics.cy)) / np.float32(
        intrinsics.fy
    )
    u = (np.arange(w, dtype=np.float32) - np.float32(intrinsics.cx)) / np.float32(intrinsics.fx)
    valid = (depth > min_depth_m) & (depth <= max_depth_m)  # NaN and inf fail
    z = np.where(valid, depth, np.float32(0.0))
    r = np.asarray(level_T_cam, dtype=np.float64)[:3, :3].astype(np.float32)
    # Offsets from the camera in the level frame: R @ (u z, v z, z).
    xz, yz = u[None, :] * z, v[:, None] * z
    dx = r[0, 0] * xz + r[0, 1] * yz + r[0, 2] * z
    dy = r[1, 0] * xz + r[1, 1] * yz + r[1, 2] * z
    height = np.float32(level_T_cam[2, 3]) + r[2, 0] * xz + r[2, 1] * yz + r[2, 2] * z
    rng = np.hypot(dx, dy)
    band = valid & (height >= z_min_m) & (height <= z_max_m)
    hit_rng = np.where(band, rng, np.inf)
    cols = np.arange(w)
    surface_rng = nearest_surface_m(hit_rng, surface_gap_m)  # the range applies to the surface, not to each return
    hit = surface_rng <= max_range_m
    hit_row = np.argmin(np.abs(hit_rng - np.where(hit, surface_rng, 0.0)[None, :]), axis=0)  # its bearing's row
    free_rng = np.where(valid, np.minimum(rng, np.float32(max_range_m)), np.float32(-1.0))
    free_row = np.argmax(free_rng, axis=0)
    seen = free_rng[free_row, cols] > 0.0
    row = np.where(hit, hit_row, free_row)
    keep = hit | seen
    row, cols, hit = row[keep], cols[keep], hit[keep]
    heading = heading_rad(level_T_cam)
    bearing = np.arctan2(dy[row, cols], dx[row, cols]) - heading
    bearing = (bearing + np.pi) % (2.0 * np.pi) - np.pi
    ranges = np.where(hit, surface_rng[cols], free_rng[row, cols])
    order = np.argsort(bearing, kind="stable")
    return PlanarScan(bearing[order].astype(np.float32), ranges[order].astype(np.float32), hit[order], heading)


def placement(grid_T_cam: np.ndarray, level_T_cam: np.ndarray, scan: PlanarScan) -> tuple[np.ndarray, float]:
    """(sensor x-y, heading of bearing 0) in the grid frame of a scan taken with `level_T_cam`, for the camera
    at `grid_T_cam` now: the level frame sits at grid_T_cam level_T_cam^-1, levelled to its yaw."""
    grid_T_level = grid_T_cam @ np.linalg.inv(level_T_cam)
    return grid_T_cam[:2, 3].copy(), planar_yaw_rad(grid_T_level) + scan.heading_rad
