"""Depth images as planar scans, cast into the grid: a synthetic single wall, open floor, blind columns,
and the polygon fill against ray-by-ray casting."""

import math

import numpy as np
import pytest

from simulator.camera import CameraIntrinsics
from simulator.slam.depth_scan import PlanarScan, heading_rad, placement, planar_scan
from simulator.slam.occupancy import InverseSensorModel, OccupancyGrid

INTR = CameraIntrinsics(525.0, 525.0, 319.5, 239.5, 640, 480, 5000.0)
HEIGHT_M = 0.45
MODEL = InverseSensorModel(l_occ=0.85, l_free=-0.62, l_prior=0.0, l_min=-2.0, l_max=3.5, delta_m=0.05)
RES = 0.05


def camera_pose(x: float, y: float, yaw: float) -> np.ndarray:
    """A level camera at HEIGHT_M looking along `yaw` (optical z forward, x right, y down)."""
    c, s = math.cos(yaw), math.sin(yaw)
    forward, left = np.array([c, s, 0.0]), np.array([-s, c, 0.0])
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([-left, [0.0, 0.0, -1.0], forward])
    pose[:3, 3] = (x, y, HEIGHT_M)
    return pose


def render_depth(wall_x_m: float | None, max_depth_m: float = 8.0) -> np.ndarray:
    """Depth (z along the optical axis) of a level camera at the origin looking along +x at a wall x = wall_x
    (infinitely wide and tall), above a floor at z = 0; 0 beyond max_depth (no reading)."""
    v = (np.arange(INTR.height) - INTR.cy) / INTR.fy
    floor = np.where(v > 0, HEIGHT_M / np.maximum(v, 1e-12), np.inf)[:, None] * np.ones((1, INTR.width))
    depth = np.minimum(floor, wall_x_m) if wall_x_m is not None else floor
    return np.where(depth <= max_depth_m, depth, 0.0).astype(np.float32)


def scan_of(depth: np.ndarray, pose: np.ndarray, max_range_m: float = 7.0) -> PlanarScan:
    return planar_scan(depth, INTR, pose, 0.1, 1.5, max_range_m, 0.1, 8.0, row_stride=1)


def classes(grid: OccupancyGrid, bounds: tuple[int, int, int, int]) -> np.ndarray:
    """-1 unknown, 0 free (L < 0), 1 occupied (L > 0) over `bounds`."""
    p = grid.probability_grid(-1.0, bounds)
    return np.where(p == -1.0, -1, np.where(p > 0.5, 1, 0))


def test_single_wall_leaves_no_unknown_cell_between_sensor_and_wall():
    wall_x = 3.0
    pose = camera_pose(0.0, 0.0, 0.0)
    scan = scan_of(render_depth(wall_x), pose)
    assert len(scan) == INTR.width  # one ray per column
    assert scan.hit.all()
    np.testing.assert_allclose(scan.range_m.max(), wall_x / math.cos(math.atan(319.5 / 525.0)), rtol=1e-5)
    grid = OccupancyGrid(RES, MODEL)
    grid.integrate_scan(pose[:2, 3], heading_rad(pose), scan)
    bounds = (-10, -50, 80, 50)
    cls = classes(grid, bounds)
    cx = (np.arange(bounds[0], bounds[2]) + 0.5) * RES
    cy = (np.arange(bounds[1], bounds[3]) + 0.5) * RES
    x, y = np.meshgrid(cx, cy)
    bearing = np.arctan2(y, x)
    half_fov = math.atan(319.5 / 525.0)
    # Every cell whose centre lies inside the field of view (one cell in from its edges) and in front of the
    # wall's clearing distance is free: no unknown streak anywhere between the sensor and the wall.
    inside = (np.abs(bearing) < half_fov - RES / np.hypot(x, y)) & (x > 0) & (x < wall_x - MODEL.delta_m - RES)
    assert inside.sum() > 1500
    assert np.all(cls[inside] == 0)
    # The wall's face cells (x in [3.00, 3.05)) in view are occupied, and nothing beyond it is known.
    face = (np.abs(x - (wall_x + RES / 2)) < 1e-9) & (np.abs(y) < wall_x * math.tan(half_fov) - RES)
    assert face.sum() > 60 and np.all(cls[face] == 1)
    assert np.all(cls[x > wall_x + RES] == -1)
    # Nothing outside the field of view either.
    assert np.all(cls[np.abs(bearing) > half_fov + RES / np.maximum(np.hypot(x, y), RES)] == -1)


def test_open_floor_clears_up_to_the_range_without_obstacles():
    pose = camera_pose(1.0, 2.0, math.radians(30.0))
    scan = scan_of(render_depth(None), pose, max_range_m=5.0)
    assert not scan.hit.any()
    np.testing.assert_allclose(scan.range_m, 5.0, rtol=1e-6)  # the floor is seen out to 8 m > the range
    grid = OccupancyGrid(RES, MODEL)
    grid.integrate_scan(pose[:2, 3], heading_rad(pose), scan)
    p = grid.probability_grid(-1.0)
    assert not np.any(p > 0.5)  # no obstacle anywhere
    ox, oy = grid.origin_cell
    iy, ix = np.nonzero(p != -1.0)
    d = np.hypot((ix + ox + 0.5) * RES - 1.0, (iy + oy + 0.5) * RES - 2.0)
    assert d.max() <= 5.0 + RES and d.max() > 5.0 - 2 * RES


def test_columns_without_any_reading_cast_no_ray():
    depth = render_depth(3.0)
    depth[:, 100:200] = 0.0  # e.g. something nearer than the sensor's minimum range
    scan = scan_of(depth, camera_pose(0.0, 0.0, 0.0))
    assert len(scan) == INTR.width - 100


def test_height_band_is_applied_in_the_odometry_frame():
    # A tilted camera (pitched down 10 degrees) still sees the floor as floor and the wall as wall.
    pose = camera_pose(0.0, 0.0, 0.0)
    c, s = math.cos(math.radians(10.0)), math.sin(math.radians(10.0))
    pose[:3, :3] = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]) @ pose[:3, :3]  # about world y
    fwd = pose[:3, 2]
    assert fwd[2] < 0  # looking down
    # depth of the wall x = 3 and the floor along each pixel's ray
    u = (np.arange(INTR.width) - INTR.cx) / INTR.fx
    v = (np.arange(INTR.height) - INTR.cy) / INTR.fy
    rays = pose[:3, :3] @ np.stack(np.broadcast_arrays(u[None, :], v[:, None], np.ones((1, 1))), axis=0).reshape(3, -1)
    t_wall = 3.0 / rays[0]
    t_floor = np.where(rays[2] < 0, -HEIGHT_M / np.minimum(rays[2], -1e-12), np.inf)
    depth = np.minimum(np.where(t_wall > 0, t_wall, np.inf), t_floor).reshape(INTR.height, INTR.width)
    scan = scan_of(depth.astype(np.float32), pose)
    assert scan.hit.all()
    hit_x = scan.range_m * np.cos(scan.bearing_rad)
    np.testing.assert_allclose(hit_x, 3.0, atol=1e-3)


@pytest.mark.parametrize("seed", [0, 1])
def test_polygon_fill_agrees_with_ray_by_ray_casting(seed):
    rng = np.random.default_rng(seed)
    n = 640
    bearing = np.sort(rng.uniform(-0.55, 0.55, n)).astype(np.float32)
    ranges = (2.0 + 3.0 * np.abs(np.sin(np.linspace(0, 3, n)))).astype(np.float32)  # a wavy room
    hit = rng.uniform(size=n) < 0.8
    scan = PlanarScan(bearing, ranges, hit)
    sensor, heading = np.array([0.3, -0.2]), 0.4
    fill = OccupancyGrid(RES, MODEL)
    fill.integrate_scan(sensor, heading, scan)
    rays = OccupancyGrid(RES, MODEL)
    angle = heading + bearing.astype(np.float64)
    ends = sensor + ranges[:, None] * np.stack([np.cos(angle), np.sin(angle)], axis=1)
    rays.integrate_rays(sensor, ends, hit)
    box = (-40, -40, 160, 160)
    a, b = classes(fill, box), classes(rays, box)
    # Occupied cells are the same. The fill clears every cell a ray clears, except cells a ray only grazes
    # (their centres lie outside the fan: at its two outer edges), plus the cells between rays.
    np.testing.assert_array_equal(a == 1, b == 1)
    cx = (np.arange(box[0], box[2]) + 0.5) * RES - sensor[0]
    cy = (np.arange(box[1], box[3]) + 0.5) * RES - sensor[1]
    x, y = np.meshgrid(cx, cy)
    rel = np.arctan2(y, x) - heading
    margin = RES / np.maximum(np.hypot(x, y), RES)
    inner = (rel > bearing[0] + margin) & (rel < bearing[-1] - margin)
    assert np.all(a[(b == 0) & inner] == 0)
    assert ((b == 0) & ~inner & (a != 0)).sum() < 0.01 * (b == 0).sum()
    assert (a == 0).sum() <= 1.05 * (b == 0).sum()


def test_levelling_by_the_camera_mount_ignores_odometry_tilt_drift():
    depth = render_depth(None)  # open floor seen by a level camera 0.45 m up
    mount = camera_pose(0.05, 0.0, 0.0)  # base_T_cam: 5 cm ahead of the base centre, level
    assert not scan_of(depth, mount).hit.any()
    # The edge's estimate of the same camera after drifting 3 degrees in pitch (nose up) and 4 cm down:
    drifted = camera_pose(2.0, 1.0, 0.5)
    c, s = math.cos(math.radians(-3.0)), math.sin(math.radians(-3.0))
    axis = np.array([-math.sin(0.5), math.cos(0.5), 0.0])  # the camera's left: pitch about it
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    drifted[:3, :3] = (np.eye(3) + s * k + (1 - c) * k @ k) @ drifted[:3, :3]
    drifted[2, 3] -= 0.04
    assert scan_of(depth, drifted).hit.sum() > 100  # levelled by the estimate, far floor rises into the band
    scan = scan_of(depth, mount)
    xy, heading = placement(drifted, mount, scan)
    np.testing.assert_allclose(xy, drifted[:2, 3])
    assert heading == pytest.approx(0.5, abs=1e-9)  # the base's yaw: bearing 0 along the camera's heading


def noisy(depth: np.ndarray, k_per_m: float, seed: int) -> np.ndarray:
    """Kinect-like depth noise, sigma = k z^2 (the world's model), on the readings there are."""
    rng = np.random.default_rng(seed)
    return np.where(depth > 0, depth + rng.normal(size=depth.shape) * k_per_m * depth**2, 0.0).astype(np.float32)


def test_a_noisy_wall_ends_its_rays_on_the_wall_not_sigmas_in_front_of_it():
    # sigma 5 cm at 6 m: a column's nearest return would lie about two sigmas (10 cm) in front of the wall.
    wall_x = 6.0
    depth = noisy(render_depth(wall_x), 1.4e-3, seed=3)
    scan = planar_scan(depth, INTR, camera_pose(0.0, 0.0, 0.0), 0.1, 1.5, 8.0, 0.1, 8.0, row_stride=2)
    assert scan.hit.all()
    err = scan.range_m * np.cos(scan.bearing_rad) - wall_x
    assert abs(float(np.median(err))) < 0.01
    assert np.percentile(np.abs(err), 90) < 0.03  # the median of ~70 returns: sigma / 6
    # With no gap allowed the surface is the nearest return alone, the rule before: about two sigmas short.
    nearest = planar_scan(depth, INTR, camera_pose(0.0, 0.0, 0.0), 0.1, 1.5, 8.0, 0.1, 8.0, row_stride=2,
                          surface_gap_m=0.0)
    assert np.median(nearest.range_m * np.cos(nearest.bearing_rad) - wall_x) < -0.08


def test_the_nearest_of_two_surfaces_in_a_column_ends_the_ray():
    # A low box 2 m ahead (up to 0.3 m, below the camera) in front of a wall 4 m ahead: every column sees
    # the box's face in its lower rows and the wall above it; the ray ends on the box, not between them.
    v = (np.arange(INTR.height) - INTR.cy) / INTR.fy
    depth = render_depth(4.0)
    box_rows = (v > 0) & (HEIGHT_M - 2.0 * v <= 0.3) & (HEIGHT_M - 2.0 * v >= 0.0)
    depth[box_rows, :] = 2.0
    scan = scan_of(noisy(depth, 1.4e-3, seed=4), camera_pose(0.0, 0.0, 0.0))
    assert scan.hit.all()
    np.testing.assert_allclose(scan.range_m * np.cos(scan.bearing_rad), 2.0, atol=0.02)
    # Beyond the range a surface is no return: the wall at 4 m with a 3.9 m range clears to the range.
    far = scan_of(noisy(render_depth(4.0), 1.4e-3, seed=5), camera_pose(0.0, 0.0, 0.0), max_range_m=3.9)
    assert not far.hit[np.abs(far.bearing_rad) < 0.2].any()
