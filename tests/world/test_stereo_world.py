"""Stereo robots in the world: the camera's configuration (type, baseline, the EuRoC preset), recordings in
the ASL layout that the EuRoC reader opens as an already rectified pair, and supersampled rendering."""

import numpy as np
import pytest
import yaml
from pydantic import ValidationError

from simulator.camera import EUROC_BASELINE_M, EUROC_CAM0, CameraType
from simulator.slam.features import OrbExtractor
from simulator.slam.frontend import TrackingWork
from simulator.slam.frontend_config import FrontendConfig
from simulator.slam.keypoint_depth import SensorImages
from simulator.slam.stereo import StereoKeypoints
from simulator.world.config import CameraConfig, WorldConfig
from simulator.world.euroc import StereoSequence
from simulator.world.recording import camera_poses, make_jobs, record_world
from simulator.world.renderer import RgbdRenderer, supersampled
from simulator.world.scene_spec import load_scene
from simulator.world.sequences import open_sequence
from tests.world.test_recording import SCENE


@pytest.fixture(autouse=True)
def _world_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("SLAMSIM_CACHE", str(tmp_path_factory.getbasetemp() / "world-cache"))


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("scenes") / "small_room.yaml"
    path.write_text(yaml.safe_dump(SCENE))
    return path


STEREO = {"type": "stereo", "baseline_m": 0.1, "grey": True, "width": 160, "height": 120, "rate_hz": 10.0}


def world_with(scene_file, **robot_camera) -> WorldConfig:
    robots = [
        {"waypoints_m": [[-2.0, -2.5], [2.0, -2.5], [2.0, 0.0]], "speed_mps": 0.5},
        {"waypoints_m": [[-2.0, -2.5], [2.0, -2.5], [2.0, 0.0]], "speed_mps": 0.5, "camera": robot_camera},
    ]
    return WorldConfig.model_validate(
        {"scene": str(scene_file), "camera": {"width": 160, "height": 120, "rate_hz": 10.0}, "robots": robots})


def test_the_euroc_preset_is_the_vi_sensor_without_distortion():
    camera = CameraConfig(preset="euroc")
    assert camera.type is CameraType.STEREO and camera.grey and camera.rate_hz == 20.0
    assert camera.intrinsics().fx == EUROC_CAM0.fx and (camera.width, camera.height) == (752, 480)
    assert camera.stereo().baseline_m == EUROC_BASELINE_M and camera.samples_per_pixel() == 2
    assert CameraConfig(preset="euroc", baseline_m=0.3, grey=False).stereo().baseline_m == 0.3  # given keys win


@pytest.mark.parametrize(("camera", "message"), [
    ({"type": "stereo"}, "a stereo camera needs baseline_m"),
    ({"baseline_m": 0.1}, "baseline_m applies to type: stereo only"),
    ({"grey": True}, "grey applies to type: stereo only"),
    ({"type": "stereo", "baseline_m": 0.0}, "greater than 0"),
    ({"type": "sonar"}, "'rgbd' or 'stereo'"),
    ({"preset": "kinect"}, "'euroc'"),
])
def test_cameras_that_are_not_one_are_refused(camera, message):
    with pytest.raises(ValidationError, match=message):
        CameraConfig.model_validate(camera)


def test_a_robot_camera_on_another_mount_is_refused(scene_file):
    with pytest.raises(ValidationError, match=r"robots\[1\].camera.mount must equal camera.mount"):
        world_with(scene_file, **STEREO, mount={"height_m": 0.9})


def test_an_rgbd_cameras_cache_key_is_what_it_was(scene_file):
    """Stereo fields are not in an RGB-D camera's identity (its fields as before this camera model), so frames
    rendered before stay cached; a robot naming the world's camera renders the same frames as one naming none."""
    world = world_with(scene_file, width=160, height=120, rate_hz=10.0)
    new_fields = {"type", "baseline_m", "grey", "preset", "supersampling"}
    dump = world.camera.model_dump(mode="json")
    assert world.camera.cache_identity() == {k: v for k, v in dump.items() if k not in new_fields}
    plain = WorldConfig.model_validate({**world.model_dump(mode="json", exclude_none=True),
                                        "robots": [r.model_dump(mode="json", exclude={"camera"}, exclude_none=True)
                                                   for r in world.robots]})
    scene = load_scene(scene_file)
    assert [j.key for j in make_jobs(world, scene, 0.3, 1)] == [j.key for j in make_jobs(plain, scene, 0.3, 1)]
    stereo = make_jobs(world_with(scene_file, **STEREO), scene, 0.3, 1)[1]
    assert stereo.key != make_jobs(world, scene, 0.3, 1)[1].key and stereo.camera.type is CameraType.STEREO


def test_a_stereo_recording_opens_as_a_rectified_pair(scene_file):
    world = world_with(scene_file, **STEREO)
    rgbd, stereo = record_world(world, duration_s=0.3, seed=3, progress=False, processes=1)
    assert (rgbd.path / "rgb.txt").is_file() and not (rgbd.path / "mav0").exists()
    seq = open_sequence(stereo.path)
    assert isinstance(seq, StereoSequence) and len(seq) == stereo.n_frames == 3
    assert seq.rectification.maps is None  # rendered: already rectified, used as it is
    assert seq.camera.baseline_m == pytest.approx(0.1, abs=1e-12)
    assert seq.intrinsics == world.camera_of(1).intrinsics()
    frame = seq[2]
    assert frame.rgb.shape == frame.right.shape == (120, 160) and not np.array_equal(frame.rgb, frame.right)
    assert frame.timestamp_s == pytest.approx(1000.2)
    base_T_cam, poses = camera_poses(world.robots[1], world.camera_of(1), 3)
    np.testing.assert_allclose(seq.base_T_cam, base_T_cam, atol=1e-12)
    gt = seq.groundtruth()
    assert gt is not None
    np.testing.assert_allclose(gt.camera_poses(), poses, atol=1e-8)  # the body is the robot base
    again = record_world(world, duration_s=0.3, seed=3, progress=False, processes=1)[1]
    assert again.reused and again.path == stereo.path


def test_supersampled_pixels_average_the_fine_ones():
    coarse = EUROC_CAM0
    fine = supersampled(coarse, 2)
    assert (fine.width, fine.height) == (1504, 960) and fine.fx == 2 * coarse.fx
    assert fine.cx == 2 * coarse.cx + 0.5  # coarse pixel u covers fine 2u, 2u + 1 centred at 2u + 0.5
    assert supersampled(coarse, 1) == coarse


def test_stereo_depth_at_one_and_four_samples_per_pixel(scene_file):
    """The same pair at one and at 2 x 2 samples per pixel: both give depths near the renderer's."""
    camera = CameraConfig(width=320, height=240, rate_hz=10.0, mount={"height_m": 0.45, "pitch_deg": 5.0})
    world = world_with(scene_file, **STEREO)
    _, poses = camera_poses(world.robots[0], camera, 1)
    offset = np.eye(4)
    offset[0, 3] = 0.1
    config = FrontendConfig()
    errors = []
    for k in (1, 2):
        with RgbdRenderer(load_scene(scene_file), camera.intrinsics(), camera.near_m, camera.far_m, k) as renderer:
            left, right = renderer.render(poses[0]), renderer.render(poses[0] @ offset)
        assert left.rgb.shape == (240, 320, 3) and left.depth_m.shape == (240, 320)
        gray = np.ascontiguousarray(left.rgb.mean(axis=2).astype(np.uint8))
        feats = OrbExtractor(config).extract(gray)
        stereo = StereoKeypoints(config, CameraConfig(**{**STEREO, "width": 320, "height": 240}).stereo())
        z = stereo.measure(feats, SensorImages(gray, right=right.rgb), TrackingWork()).keypoint_depth_m
        px = np.rint(feats.uv).astype(int)
        truth = left.depth_m[px[:, 1], px[:, 0]]
        ok = (z > 0) & np.isfinite(truth)
        assert ok.sum() > 30
        errors.append(float(np.median(np.abs(z[ok] - truth[ok]) / truth[ok])))
    assert max(errors) < 0.05
