"""The renderer's depth and pixel geometry agree with the pinhole model and the written poses."""

import math

import numpy as np
import pytest

from simulator.world.config import CameraConfig
from simulator.world.geometry import BASE_R_OPTICAL, look_at, mount_transform, planar_pose
from simulator.world.renderer import RgbdRenderer
from simulator.world.scene_spec import SceneSpec


@pytest.fixture(autouse=True)
def _world_cache(tmp_path_factory, monkeypatch):
    """Frames and textures go to one temporary cache shared by the world tests (not .cache/)."""
    monkeypatch.setenv("SLAMSIM_CACHE", str(tmp_path_factory.getbasetemp() / "world-cache"))


WALL_X = 3.0  # centre line of the wall; its face towards the camera is at x = 2.9
THICK = 0.2


def wall_scene() -> SceneSpec:
    return SceneSpec(
        name="wall_test",
        size_m=(0.05, 0.05),  # a floor too small to be seen
        outer_walls=False,
        wall_height_m=6.0,
        wall_thickness_m=THICK,
        texture_px_per_m=20.0,
        walls=[{"from_m": (WALL_X, -20.0), "to_m": (WALL_X, 20.0)}],
    )


@pytest.fixture(scope="module")
def renderer():
    cam = CameraConfig(width=160, height=120, fx=140.0, fy=135.0, cx=83.2, cy=57.6)
    r = RgbdRenderer(wall_scene(), cam.intrinsics(), cam.near_m, cam.far_m)
    yield r
    r.close()


def expected_plane_depth(intr, world_T_cam, x_plane):
    """z (along the optical axis) of the plane x = x_plane seen through every pixel centre."""
    v, u = np.mgrid[0 : intr.height, 0 : intr.width].astype(np.float64)
    rays_cam = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)], axis=-1)
    R, t = world_T_cam[:3, :3], world_T_cam[:3, 3]
    rays_world = rays_cam @ R.T  # direction per unit z
    z = (x_plane - t[0]) / rays_world[..., 0]
    hit_height = t[2] + z * rays_world[..., 2]
    return z, hit_height


def test_facing_wall_depth_within_1mm(renderer):
    pose = look_at(np.array([0.0, 0.0, 1.5]), np.array([5.0, 0.0, 1.5]))
    img = renderer.render(pose)
    expected = WALL_X - THICK / 2
    assert np.isfinite(img.depth_m).all()  # the wall fills the view: no cracks between its tiles
    assert np.abs(img.depth_m - expected).max() < 1e-3


def test_oblique_wall_depth_within_1mm(renderer):
    pose = look_at(np.array([0.4, -0.3, 1.2]), np.array([3.0, 1.0, 0.7]))
    img = renderer.render(pose)
    expected, height = expected_plane_depth(renderer.intrinsics, pose, WALL_X - THICK / 2)
    hit = np.isfinite(img.depth_m)
    on_wall = (height > 0.05) & (height < 5.95)  # a pixel spans ~2 cm at the wall: keep off the edge
    below = height < -0.05
    assert on_wall.mean() > 0.5 and below.any()  # the wall's foot crosses the image
    assert hit[on_wall].all() and not hit[below].any()
    assert np.abs(img.depth_m[hit] - expected[hit]).max() < 1e-3


def test_mount_transform_axes():
    T = mount_transform(height_m=0.4, forward_m=0.1, pitch_deg=0.0)
    assert np.allclose(T[:3, :3], BASE_R_OPTICAL)
    assert np.allclose(T[:3, 2], [1, 0, 0])  # optical z = base forward
    assert np.allclose(T[:3, 0], [0, -1, 0])  # optical x = base right
    assert np.allclose(T[:3, 3], [0.1, 0, 0.4])
    down = mount_transform(0.4, 0.0, 10.0)
    assert down[2, 2] == pytest.approx(-math.sin(math.radians(10.0)))  # looks down
    world_T_cam = planar_pose(1.0, 2.0, math.pi / 2) @ T
    assert np.allclose(world_T_cam[:3, 2], [0, 1, 0])  # facing +y
