"""Stereo depth (slam/stereo.py): epipolar ORB matching with sub-pixel SAD refinement, against known
disparities (a shifted texture), the renderer's exact depth (a rendered EuRoC-like pair of the basic scene),
and OpenCV's block matcher on the real EuRoC clip (which has no depth ground truth)."""

import cv2
import numpy as np
import pytest

from simulator.camera import EUROC_BASELINE_M, EUROC_CAM0, StereoCamera
from simulator.slam.features import OrbExtractor, to_gray
from simulator.slam.frontend import TrackingWork
from simulator.slam.frontend_config import FrontendConfig
from simulator.slam.keypoint_depth import SensorImages
from simulator.slam.stereo import Pyramid, StereoKeypoints, StereoMatchConfig, Subpixel, dense_depth_m, match_stereo
from simulator.world.config import CameraConfig, RobotConfig
from simulator.world.euroc import StereoSequence
from simulator.world.recording import camera_poses
from simulator.world.renderer import RgbdRenderer
from simulator.world.scene_spec import load_scene

CONFIG = FrontendConfig()
CAMERA = StereoCamera(EUROC_CAM0, EUROC_BASELINE_M)


def texture(h: int = 480, w: int = 752, seed: int = 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    noise = rng.integers(0, 256, (h // 4, w // 4)).astype(np.uint8)
    return cv2.GaussianBlur(cv2.resize(noise, (w, h), interpolation=cv2.INTER_CUBIC), (3, 3), 0)


def shifted(image: np.ndarray, disparity_px: float) -> np.ndarray:
    """The right image of a fronto-parallel plane: right(u) = left(u + d)."""
    m = np.array([[1.0, 0.0, disparity_px], [0.0, 1.0, 0.0]])
    return cv2.warpAffine(image, m, image.shape[::-1], flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_REFLECT)


def stereo_depths(left: np.ndarray, right: np.ndarray, camera: StereoCamera = CAMERA,
                  config: StereoMatchConfig | None = None):
    extractor = OrbExtractor(CONFIG)
    feats = extractor.extract(to_gray(left))
    work = TrackingWork()
    measured = StereoKeypoints(CONFIG, camera, config or StereoMatchConfig()).measure(feats, SensorImages(to_gray(left), right=right), work)
    return feats, measured, work


@pytest.mark.parametrize("disparity_px", [14.3, 30.5, 60.75])
def test_known_disparities_are_found_to_a_twentieth_of_a_pixel(disparity_px):
    """Measured (median, 90th percentile of |error|): 14.3 px 0.022, 0.052; 30.5 px 0.024, 0.069; 60.75 px
    0.041, 0.058 (ORB-SLAM2's SAD parabola: 0.17, 0.35; 0.22, 0.44; 0.17, 0.39)."""
    left = texture()
    feats, measured, work = stereo_depths(left, shifted(left, disparity_px))
    z = measured.keypoint_depth_m
    found = z > 0
    assert found.mean() > 0.5
    error_px = np.abs(CAMERA.bf / z[found] - disparity_px)
    assert np.median(error_px) < 0.06 and np.percentile(error_px, 90) < 0.1
    assert work.stereo_features_extracted > 500 and work.stereo_pairs_compared > found.sum()
    assert work.stereo_sad_windows >= found.sum() * 11


@pytest.mark.parametrize("disparity_px", [14.0, 30.0])
def test_whole_pixel_shifts_are_exact_at_full_resolution_where_the_sad_parabola_is_not(disparity_px):
    """A whole-pixel shift: the interpolated least squares finds it exactly on the full-resolution level
    (measured median 0.000 px); the parabola through three SADs does not (ORB-SLAM2's: 0.10-0.11 px), since
    the SAD around its minimum is neither a parabola nor symmetric on a real texture."""
    left = texture()
    right = shifted(left, disparity_px)
    errors = {}
    for method in Subpixel:
        feats, measured, _ = stereo_depths(left, right, config=StereoMatchConfig(subpixel=method))
        z = measured.keypoint_depth_m
        at_full = (z > 0) & (feats.octave == 0)
        assert at_full.sum() > 150
        errors[method] = np.median(np.abs(CAMERA.bf / z[at_full] - disparity_px))
    assert errors[Subpixel.INTERPOLATED_SSD] < 1e-3
    assert errors[Subpixel.SAD_PARABOLA] > 0.05


def test_a_right_image_shifted_the_wrong_way_gives_no_depth():
    """Negative disparities (a point behind the rig) are not on the epipolar half-line searched."""
    left = texture()
    _, measured, _ = stereo_depths(left, shifted(left, -12.0))
    assert np.mean(measured.keypoint_depth_m > 0) < 0.02


@pytest.mark.parametrize("disparity_px", [0.8, 4.3])  # 63 m, 11.7 m: beyond the frontend's 8 m
def test_depths_beyond_the_frontends_range_are_dropped(disparity_px):
    left = texture()
    _, measured, _ = stereo_depths(left, shifted(left, disparity_px))
    assert np.mean(measured.keypoint_depth_m > 0) < 0.02
    assert not np.any(measured.keypoint_depth_m > CONFIG.max_depth_m)


def test_far_depths_are_kept_unless_cut_at_orbslam2s_40_baselines():
    """4.8 m (10.5 px) is within the frontend's range, beyond 40 baselines (4.4 m)."""
    left, disparity_px = texture(), 10.5
    right = shifted(left, disparity_px)
    _, kept, _ = stereo_depths(left, right)
    z = kept.keypoint_depth_m
    assert np.mean(z > 0) > 0.5 and np.median(z[z > 0]) == pytest.approx(CAMERA.bf / disparity_px, rel=0.01)
    _, cut, _ = stereo_depths(left, right, config=StereoMatchConfig(max_depth_baselines=40.0))
    assert np.mean(cut.keypoint_depth_m > 0) < 0.02
    assert not np.any(cut.keypoint_depth_m > 40 * EUROC_BASELINE_M)


def test_empty_features_give_an_empty_match():
    left = np.zeros((48, 64), np.uint8)
    feats = OrbExtractor(CONFIG).extract(left)
    pyr = Pyramid(left, CONFIG.orb_scale_factor)
    match = match_stereo(feats, feats, pyr, pyr, CAMERA, CONFIG.orb_scale_factor)
    assert len(match.depth_m) == 0 and match.pairs_compared == 0


@pytest.fixture(scope="module")
def rendered_pair():
    """An EuRoC-like rectified pair (752x480, 0.110 m) of the basic scene, with the renderer's exact depth."""
    camera = CameraConfig(width=752, height=480, fx=EUROC_CAM0.fx, fy=EUROC_CAM0.fy, cx=EUROC_CAM0.cx,
                          cy=EUROC_CAM0.cy, rate_hz=20.0, mount={"height_m": 0.45, "pitch_deg": 5.0})
    robot = RobotConfig(waypoints_m=[(-5.25, -5.25), (5.25, -5.25)])  # basic_2agents' lead robot
    _, poses = camera_poses(robot, camera, 1)
    right_offset = np.eye(4)
    right_offset[0, 3] = EUROC_BASELINE_M
    with RgbdRenderer(load_scene("basic"), camera.intrinsics(), camera.near_m, camera.far_m) as renderer:
        left, right = renderer.render(poses[0]), renderer.render(poses[0] @ right_offset)
    return to_gray(left.rgb), to_gray(right.rgb), left.depth_m, StereoCamera(camera.intrinsics(), EUROC_BASELINE_M)


def test_rendered_pair_depths_against_the_renderers_depth(rendered_pair):
    """Measured: 537 of 1000 features within the frontend's 8 m (the corridor reaches beyond), median
    |disparity error| 0.12 px (ORB-SLAM2's SAD parabola: 0.22 px), median depth error 1.2 % (2.1 %)."""
    left, right, truth_m, camera = rendered_pair
    errors = {}
    for method in Subpixel:
        feats, measured, _ = stereo_depths(left, right, camera, StereoMatchConfig(subpixel=method))
        z = measured.keypoint_depth_m
        px = np.rint(feats.uv).astype(int)
        true_z = truth_m[px[:, 1], px[:, 0]]
        ok = (z > 0) & np.isfinite(true_z)
        assert ok.sum() > 450
        errors[method] = np.median(np.abs(camera.bf / z[ok] - camera.bf / true_z[ok]))
        if method is Subpixel.INTERPOLATED_SSD:
            assert np.median(np.abs(z[ok] - true_z[ok]) / true_z[ok]) < 0.015
    assert errors[Subpixel.INTERPOLATED_SSD] < 0.15 < errors[Subpixel.SAD_PARABOLA]


def test_dense_keyframe_depth_against_the_renderers_depth(rendered_pair):
    """Measured: 43 % of the pixels, median depth error 1.5 %; nothing nearer than min or beyond 40 b."""
    left, right, truth_m, camera = rendered_pair
    depth, cells = dense_depth_m(left, right, camera, 0.1, 8.0)
    assert depth.shape == left.shape and depth.dtype == np.float32
    assert cells == 376 * 240 * 64
    ok = (depth > 0) & np.isfinite(truth_m)
    assert ok.mean() > 0.35
    assert np.median(np.abs(depth[ok] - truth_m[ok]) / truth_m[ok]) < 0.025
    assert depth[depth > 0].min() >= 0.1 and depth.max() <= 40 * EUROC_BASELINE_M


def test_real_clip_depths_agree_with_opencv_block_matching(shared_data, naive_pnp):
    """On EuRoC V1_01 frame 0: 524 of 1000 features get a depth (1.4-2.3 m); their disparities agree with
    OpenCV's block matcher (the naive baseline's depth, an independent method) to a median 0.15 px (0.6 %;
    ORB-SLAM2's SAD parabola: 0.24 px, 1.0 %)."""
    import sys

    block_matching_depth_m = sys.modules["naive_pnp"].block_matching_depth_m
    seq = StereoSequence(shared_data / "euroc" / "V1_01_micro")
    frame = seq[0]
    feats, measured, _ = stereo_depths(frame.rgb, frame.right, seq.camera)
    z = measured.keypoint_depth_m
    reference = block_matching_depth_m(frame.rgb, frame.right, seq.camera)
    px = np.rint(feats.uv).astype(int)
    z_ref = reference[px[:, 1], px[:, 0]]
    ok = (z > 0) & (z_ref > 0)
    assert (z > 0).sum() > 400 and ok.sum() > 400
    bf = seq.camera.bf
    assert np.median(np.abs(bf / z[ok] - bf / z_ref[ok])) < 0.2
    assert np.median(np.abs(z[ok] - z_ref[ok]) / z_ref[ok]) < 0.01
