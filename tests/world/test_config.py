import math
from pathlib import Path

import pytest
from pydantic import ValidationError

from simulator.errors import ConfigError
from simulator.world.config import CameraConfig, DepthNoiseConfig, RobotConfig, WorldConfig
from simulator.world.scenario_world import load_world_request
from simulator.world.scene_spec import load_scene

ROBOT = {"waypoints_m": [[0.0, 0.0], [1.0, 0.0]]}


def test_extra_key_rejected():
    with pytest.raises(ValidationError, match=r"speed_mpss[\s\S]*Extra inputs are not permitted"):
        RobotConfig.model_validate({**ROBOT, "speed_mpss": 0.3})


def test_negative_speed_rejected():
    with pytest.raises(ValidationError, match=r"speed_mps[\s\S]*greater than 0"):
        RobotConfig.model_validate({**ROBOT, "speed_mps": -0.3})


def test_negative_turn_rate_rejected():
    with pytest.raises(ValidationError, match=r"turn_rate_dps[\s\S]*greater than 0"):
        RobotConfig.model_validate({**ROBOT, "turn_rate_dps": 0})


def test_coincident_waypoints_rejected():
    with pytest.raises(ValidationError, match=r"closer than 0\.05 m"):
        RobotConfig.model_validate({"waypoints_m": [[0, 0], [0.01, 0], [2, 0]]})


def test_camera_fov_and_focal_conflict():
    with pytest.raises(ValidationError, match="either hfov_deg or fx/fy"):
        CameraConfig(hfov_deg=60.0, fx=500.0, fy=500.0)
    with pytest.raises(ValidationError, match="fx and fy must be given together"):
        CameraConfig(fx=500.0)
    with pytest.raises(ValidationError, match="far_m"):
        CameraConfig(near_m=2.0, far_m=1.0)


def test_camera_intrinsics_defaults_and_fov():
    k = CameraConfig().intrinsics()
    assert (k.fx, k.fy, k.cx, k.cy, k.width, k.height) == (525.0, 525.0, 319.5, 239.5, 640, 480)
    k = CameraConfig(width=320, height=240, hfov_deg=90.0).intrinsics()
    assert k.fx == pytest.approx(160.0) and k.cx == 159.5
    assert 2 * math.degrees(math.atan(k.width / 2 / k.fx)) == pytest.approx(90.0)


def test_depth_noise_range_checked():
    with pytest.raises(ValidationError, match="max_range_m"):
        DepthNoiseConfig(min_range_m=5.0, max_range_m=4.0)


def test_world_needs_a_robot():
    with pytest.raises(ValidationError, match="robots"):
        WorldConfig(scene="basic", robots=[])


def test_scenario_errors_name_file_and_key(tmp_path: Path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "name: bad\nduration_s: 10\nseed: 1\nworld:\n  scene: basic\n"
        "  robots:\n    - {waypoints_m: [[0, 0], [1, 0]], speed_mps: -1}\n"
    )
    with pytest.raises(ConfigError, match=r"bad\.yaml: world\.robots\[0\]\.speed_mps must be > 0\.0, got -1$"):
        load_world_request(bad)
    bad.write_text("name: bad\nduration_s: -5\nworld: {scene: basic, robots: [{waypoints_m: [[0, 0], [1, 0]]}]}\n")
    with pytest.raises(ConfigError, match="duration_s must be a positive number"):
        load_world_request(bad)


def test_scene_errors_name_file_and_key(tmp_path: Path):
    bad = tmp_path / "scene.yaml"
    bad.write_text("name: s\nsize_m: [5, 5]\nboxes:\n  - {center_m: [0, 0], size_m: [1, 1, 1], colour: red}\n")
    with pytest.raises(ConfigError, match=r"scene\.yaml: boxes\[0\]: unknown key 'colour' \(valid keys: center_m, "):
        load_scene(bad)
    with pytest.raises(ConfigError, match="cannot read"):
        load_scene("no_such_scene")
