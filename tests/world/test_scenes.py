"""Every shipped scene and scenario loads, and every robot path keeps clear of the obstacles."""

from pathlib import Path

import numpy as np
import pytest

from simulator.paths import PROJECT_ROOT
from simulator.world.clearance import ROBOT_RADIUS_M, path_clearance_m
from simulator.world.mesh import box_surfaces, build_mesh, layout_atlas
from simulator.world.scenario_world import load_world_request
from simulator.world.scene_spec import WORLDS_DIR, load_scene
from simulator.world.textures import TextureStyle, make_texture, texture_path


@pytest.fixture(autouse=True)
def _world_cache(tmp_path_factory, monkeypatch):
    """Frames and textures go to one temporary cache shared by the world tests (not .cache/)."""
    monkeypatch.setenv("SLAMSIM_CACHE", str(tmp_path_factory.getbasetemp() / "world-cache"))


SCENARIOS = ["basic_2agents", "basic_3agents", "extended_2agents", "extended_3agents"]


@pytest.mark.parametrize("scene", sorted(p.stem for p in WORLDS_DIR.glob("*.yaml")))
def test_scene_loads(scene):
    spec = load_scene(scene)
    assert spec.name == scene
    assert len(spec.all_walls()) >= 4 + len(spec.walls) - (0 if spec.outer_walls else 4)


def test_scene_sizes_match_the_paper():
    assert load_scene("basic").size_m == (15.0, 15.0)
    assert load_scene("extended").size_m == (25.0, 52.0)


@pytest.mark.parametrize("name", SCENARIOS)
def test_scenario_paths_are_clear(name):
    request = load_world_request(PROJECT_ROOT / "scenarios" / f"{name}.yaml")
    spec = load_scene(request.world.scene)
    expected_agents = 3 if "3agents" in name else 2
    assert len(request.world.robots) == expected_agents
    starts = {tuple(r.waypoints_m[0]) for r in request.world.robots}
    assert len(starts) == expected_agents  # different starting poses
    half = np.asarray(spec.size_m) / 2
    for robot in request.world.robots:
        assert robot.loop  # paths revisit their start
        assert path_clearance_m(spec, robot.waypoints_m, robot.loop) > ROBOT_RADIUS_M + 0.1
        assert np.all(np.abs(np.asarray(robot.waypoints_m)) < half)


def test_atlas_regions_do_not_overlap():
    surfaces = box_surfaces((0, 0, 0.5), (2.0, 1.0, 1.0), 0.3, tile_m=0.5, bottom=True)
    atlas = layout_atlas(surfaces, px_per_m=50)
    rects = atlas.regions
    for i, (x, y, w, h) in enumerate(rects):
        assert x >= 0 and x + w <= atlas.width_px and y >= 0 and y + h <= atlas.height_px
        for x2, y2, w2, h2 in rects[i + 1 :]:
            assert x + w <= x2 or x2 + w2 <= x or y + h <= y2 or y2 + h2 <= y
    mesh = build_mesh(surfaces, atlas)
    assert mesh.uvs.min() >= 0.0 and mesh.uvs.max() <= 1.0
    # every triangle faces outwards: its normal agrees with the vertex normals
    tri = mesh.indices.reshape(-1, 3)
    a, b, c = (mesh.vertices[tri[:, k]] for k in range(3))
    face_n = np.cross(b - a, c - a)
    assert np.all(np.einsum("ij,ij->i", face_n, mesh.normals[tri[:, 0]]) > 0)


def test_textures_are_seeded_and_cached(tmp_path: Path):
    a = make_texture(TextureStyle.WALL, 200, 100, seed=5, px_per_m=80)
    b = make_texture(TextureStyle.WALL, 200, 100, seed=5, px_per_m=80)
    c = make_texture(TextureStyle.WALL, 200, 100, seed=6, px_per_m=80)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    path = texture_path(TextureStyle.POSTER, 64, 48, seed=1, px_per_m=80)
    mtime = path.stat().st_mtime_ns
    assert texture_path(TextureStyle.POSTER, 64, 48, seed=1, px_per_m=80) == path
    assert path.stat().st_mtime_ns == mtime  # reused, not regenerated


def test_textures_have_corners_for_orb():
    import cv2

    img = make_texture(TextureStyle.WALL, 400, 200, seed=3, px_per_m=80)
    orb = cv2.ORB_create(nfeatures=500)
    keypoints = orb.detect(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), None)
    assert len(keypoints) > 200


def _laps(name: str) -> list[int]:
    from simulator.world.robot import simulate

    request = load_world_request(PROJECT_ROOT / "scenarios" / f"{name}.yaml")
    rate = request.world.camera.rate_hz
    return [simulate(r, round(request.duration_s * rate), rate).laps for r in request.world.robots]


@pytest.mark.parametrize("name", ["basic_2agents", "basic_3agents", "extended_2agents"])
def test_every_robot_completes_its_route_within_the_scenario(name):
    # basic: a lap of the ring (or of its half and the room) each; extended: a pass around each block
    assert all(laps >= 1 for laps in _laps(name))


def test_extended_3agents_adds_a_route_through_the_rooms_and_shares_the_block_loops():
    two = load_world_request(PROJECT_ROOT / "scenarios/extended_2agents.yaml")
    three = load_world_request(PROJECT_ROOT / "scenarios/extended_3agents.yaml")
    assert three.world.robots[:2] == two.world.robots and three.duration_s == two.duration_s  # frames shared
    assert _laps("extended_3agents")[:2] == [1, 1]
    from simulator.world.robot import simulate

    rooms = three.world.robots[2]
    path = simulate(rooms, round(three.duration_s * 10), 10.0).xy_yaw[:, :2]
    # it drives through both blocks' rooms (x in [-6, 6], y in [-18, -8] and [8, 18]) within the run
    for y0, y1 in ((-18.0, -8.0), (8.0, 18.0)):
        inside = (np.abs(path[:, 0]) < 5.5) & (path[:, 1] > y0) & (path[:, 1] < y1)
        assert inside.sum() > 100
