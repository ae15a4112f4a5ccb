"""The motion the rolling-shutter correction takes (issue 15): a rate smoothed over a time constant, not one
frame pair's noisy difference, and a first keyframe corrected once its motion is known."""

import numpy as np
import pytest

from simulator.slam.frontend_config import FrontendConfig
from simulator.slam.measurements import motion_over, motion_rate, smooth_rate
from simulator.slam.trajectory_eval import ape_rmse, read_groundtruth, rpe_rmse
from simulator.system.sequence_vo import frontend_for_sequence, run_vo
from simulator.world.tum import TumSequence


def test_motion_rate_round_trip():
    rate = np.array([0.3, -0.2, 0.9, 0.1, 0.05, -0.4])
    motion = motion_over(rate, 0.033)
    np.testing.assert_allclose(motion_rate(motion, 0.033), rate, atol=1e-12)
    np.testing.assert_allclose(motion[:3, :3] @ motion[:3, :3].T, np.eye(3), atol=1e-12)


def test_smoothing_remembers_seconds_not_frames():
    """Two steps of dt/2 with the same measurement equal one step of dt: the memory is a time, so 15 and 30 Hz
    input smooth over the same span."""
    previous, measured = np.array([1.0, 0, 0, 0, 0, 0]), np.array([0.0, 2.0, 0, 0, 0, 0])
    once = smooth_rate(previous, measured, 0.066, 0.05)
    twice = smooth_rate(smooth_rate(previous, measured, 0.033, 0.05), measured, 0.033, 0.05)
    np.testing.assert_allclose(once, twice, atol=1e-12)
    weight = 1 - np.exp(-0.066 / 0.05)
    np.testing.assert_allclose(once, weight * measured + (1 - weight) * previous, atol=1e-12)
    assert smooth_rate(None, measured, 0.033, 0.05) is measured  # nothing earlier: the measurement
    assert smooth_rate(previous, measured, 0.033, 0.0) is measured  # time constant 0: no smoothing


def test_first_keyframe_is_corrected_with_the_next_frames_motion(shared_data):
    """The first frame has no motion estimate, so its keyframe's points keep the rolling shutter's skew until
    the second frame gives the motion; then they move (not the pose: it defines the odometry frame)."""
    seq = TumSequence(shared_data / "tum" / "fr1_desk_9")
    assert seq.rolling_shutter_readout_s > 0
    frontend = frontend_for_sequence(seq, FrontendConfig())
    first = seq[0]
    frontend.track(first.rgb, first.depth_m, first.timestamp_s)
    entry = frontend.local_map.keyframes[0]
    before, pose = entry.points_w.copy(), entry.pose_world_cam.copy()
    second = seq[1]
    frontend.track(second.rgb, second.depth_m, second.timestamp_s)
    after = frontend.local_map.keyframes[0].points_w
    assert after.shape == before.shape
    moved = np.linalg.norm(after - before, axis=1)
    assert np.median(moved) > 1e-3, f"median {np.median(moved):.2e} m"  # half a frame's motion at ~1 m
    assert moved.max() < 0.05
    np.testing.assert_array_equal(frontend.local_map.keyframes[0].pose_world_cam, pose)


@pytest.mark.parametrize("sequence", ["fr1_rpy_100", "fr1_desk_9"])
def test_real_frames_per_frame_rpe_near_the_naive_baseline(shared_data, naive_pnp, sequence):
    """At 30 Hz on real Kinect frames, the per-frame RPE is within 1.25x the naive frame-to-frame PnP's (1.8x and
    2.0x with one frame pair's motion and an uncorrected first keyframe) and the APE below the naive's."""
    path = shared_data / "tum" / sequence
    seq = TumSequence(path)
    frames = list(range(len(seq)))
    vo = run_vo(path, FrontendConfig(), frame_indices=frames)
    naive = naive_pnp(seq, frames, initial_pose=vo.poses[0])
    gt = read_groundtruth(seq.groundtruth_path)
    rpe, naive_rpe = rpe_rmse(gt, vo.timestamps_s, vo.poses), rpe_rmse(gt, naive.timestamps_s, naive.poses)
    ape, naive_ape = ape_rmse(gt, vo.timestamps_s, vo.poses), ape_rmse(gt, naive.timestamps_s, naive.poses)
    assert vo.n_lost == 0
    assert rpe <= 1.25 * naive_rpe, f"RPE {rpe:.4f} m, naive {naive_rpe:.4f} m"
    assert ape <= naive_ape, f"APE {ape:.4f} m, naive {naive_ape:.4f} m"
