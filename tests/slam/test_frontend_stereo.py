"""The frontend with stereo depth on the real EuRoC V1_01 clip (95 rectified pairs): every pair tracked,
APE in the ground truth's own (body) frame against the naive stereo baseline, stereo keyframe packets."""

import numpy as np
import pytest

from simulator.camera import CameraType
from simulator.slam.packet import decode_keyframe, encode_keyframe
from simulator.slam.trajectory_eval import ape_rmse, trajectory
from simulator.system.sequence_vo import run_vo
from simulator.world.sequences import open_sequence


@pytest.fixture(scope="module")
def clip(shared_data):
    return shared_data / "euroc" / "V1_01_micro"


@pytest.fixture(scope="module")
def vo(clip):
    return run_vo(clip, keep_keyframes=True)


def test_every_pair_is_tracked_in_one_segment(vo):
    s = vo.summary()
    assert s["frames"] == 95 and s["lost_frames"] == 0 and s["segments"] == 1
    assert all(f.n_inliers >= 100 for f in vo.frames[1:])


def test_ape_in_the_body_frame_beats_the_naive_stereo_baseline(clip, vo, naive_pnp):
    """The drone stands on the floor in this clip (the ground truth moves 2.4 mm): measured APE 1.1 mm for
    the frontend, 1.9 mm for frame-to-frame PnP on OpenCV block-matching depth."""
    seq = open_sequence(clip)
    gt = seq.groundtruth()
    reference = trajectory(gt.timestamps_s, gt.poses)
    ape = ape_rmse(reference, vo.timestamps_s, gt.estimate_in_frame(vo.poses))
    naive = naive_pnp(seq, initial_pose=vo.poses[0])
    assert naive.failed_frames == 0
    naive_ape = ape_rmse(reference, naive.timestamps_s, gt.estimate_in_frame(naive.poses))
    assert ape is not None and naive_ape is not None
    assert ape < 0.003 and ape < naive_ape
    # scored in the camera frame instead, the error would include the 6.6 cm mount's lever arm: not comparable
    assert ape_rmse(reference, vo.timestamps_s, vo.poses) != pytest.approx(ape, rel=1e-3)


def test_stereo_keyframes_are_grey_with_their_measured_depth_and_survive_the_packet(vo):
    kf = vo.keyframes[0]
    assert kf.camera_type is CameraType.STEREO and kf.baseline_m == pytest.approx(0.110, abs=1e-3)
    assert kf.rgb.shape == (480, 752) and kf.depth_m.shape == (480, 752)
    valid = kf.depth_m > 0
    assert valid.mean() > 0.5 and 1.0 < np.median(kf.depth_m[valid]) < 4.4
    back = decode_keyframe(encode_keyframe(kf))
    assert back.camera_type is CameraType.STEREO and back.baseline_m == kf.baseline_m
    np.testing.assert_array_equal(back.rgb, kf.rgb)
    np.testing.assert_array_equal(back.depth_m, kf.depth_m)
