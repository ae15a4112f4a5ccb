"""Edge frontend: accuracy on real TUM data (evo), keyframe rule, window memory, loss and recovery."""

import numpy as np
import pytest
from evo.core import metrics, sync
from evo.core.trajectory import PoseTrajectory3D
from evo.tools import file_interface
from pydantic import ValidationError

from simulator.camera import TUM_FR1
from simulator.slam.frontend import Frontend
from simulator.slam.frontend_config import FrontendConfig
from simulator.slam.keyframe_selection import KeyframeReason, KeyframeRule, relative_motion
from simulator.slam.local_map import LocalMap, WindowKeyframe
from simulator.slam.memory import M_POINT_BYTES, M_POSE_BYTES, WindowMemory
from simulator.slam.packet import decode_keyframe, encode_keyframe, raw_size
from simulator.system.sequence_vo import frontend_for_sequence, run_vo
from simulator.world.tum import TumSequence


def ape_rmse(groundtruth_path, result) -> float:
    """What `evo_ape tum groundtruth.txt trajectory.tum -a` reports (SE(3) Umeyama, translation part)."""
    gt = file_interface.read_tum_trajectory_file(str(groundtruth_path))
    est = PoseTrajectory3D(poses_se3=list(result.poses), timestamps=result.timestamps_s)
    gt, est = sync.associate_trajectories(gt, est, max_diff=0.01)
    assert len(est.timestamps) == len(result.timestamps_s)
    est.align(gt, correct_scale=False)
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((gt, est))
    return float(ape.get_statistic(metrics.StatisticsType.rmse))


@pytest.fixture(scope="module")
def rpy_result(shared_data):
    return run_vo(shared_data / "tum" / "fr1_rpy_100", FrontendConfig(), keep_keyframes=True)


def test_fr1_rpy_100_ape_and_every_frame_tracked(shared_data, rpy_result):
    assert rpy_result.n_lost == 0
    assert all(f.tracked for f in rpy_result.frames)
    rmse = ape_rmse(shared_data / "tum" / "fr1_rpy_100" / "groundtruth.txt", rpy_result)
    assert rmse <= 0.025, f"APE RMSE {rmse:.4f} m"


def test_fr1_desk_9_sanity(shared_data, tmp_path):
    result = run_vo(shared_data / "tum" / "fr1_desk_9")
    assert result.n_lost == 0 and len(result.frames) == 9
    assert ape_rmse(shared_data / "tum" / "fr1_desk_9" / "groundtruth.txt", result) <= 0.015
    kf_path = result.write(tmp_path / "desk.tum")
    traj = file_interface.read_tum_trajectory_file(str(tmp_path / "desk.tum"))
    np.testing.assert_allclose(traj.timestamps, result.timestamps_s)
    lines = [x for x in kf_path.read_text().splitlines() if not x.startswith("#")]
    assert len(lines) == len(result.keyframe_indices) and lines[0].split()[:4] == ["0", "0", "0", "first"]


def test_keyframes_are_numbered_and_round_trip_as_packets(rpy_result):
    kfs = rpy_result.keyframes
    assert [k.seq for k in kfs] == list(range(len(kfs)))
    assert 5 <= len(kfs) <= 60
    assert kfs[0].timestamp_s == rpy_result.timestamps_s[0]
    kf = kfs[len(kfs) // 2]
    np.testing.assert_allclose(kf.pose_world_cam, rpy_result.poses[rpy_result.keyframe_indices[len(kfs) // 2]])
    assert kf.rgb.shape == (480, 640, 3) and kf.depth_m.dtype == np.float32
    assert kf.keypoints_uv.shape == (len(kf.descriptors), 2) and kf.descriptors.shape[1] == 32
    data = encode_keyframe(kf)
    back = decode_keyframe(data)
    np.testing.assert_array_equal(back.descriptors, kf.descriptors)
    assert 2_150_000 < raw_size(kf) < 2_300_000
    assert len(data) < raw_size(kf)


def test_keyframe_reasons_follow_the_paper_rule(rpy_result):
    reasons = [f.keyframe_reason for f in rpy_result.frames if f.is_keyframe]
    assert reasons[0] == "first"
    assert set(reasons[1:]) <= {"translation", "rotation", "inlier_ratio"}
    assert all(not f.is_keyframe for f in rpy_result.frames if f.keyframe_reason == "none")


def test_deterministic(shared_data):
    a = run_vo(shared_data / "tum" / "fr1_desk_9")
    b = run_vo(shared_data / "tum" / "fr1_desk_9")
    np.testing.assert_array_equal(a.poses, b.poses)
    assert [f.n_inliers for f in a.frames] == [f.n_inliers for f in b.frames]


def pose(t=(0.0, 0.0, 0.0), yaw_deg=0.0):
    c, s = np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg))
    T = np.eye(4)
    T[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    T[:3, 3] = t
    return T


def test_relative_motion():
    a = pose((1.0, 2.0, 3.0), 30.0)
    b = a @ pose((0.3, 0.0, 0.4), 12.0)
    t, r = relative_motion(a, b)
    assert t == pytest.approx(0.5) and r == pytest.approx(12.0)


@pytest.mark.parametrize(
    ("motion", "ratio", "reason"),
    [
        (pose((0.11, 0, 0)), 0.9, KeyframeReason.TRANSLATION),
        (pose((0.05, 0, 0), 10.5), 0.9, KeyframeReason.ROTATION),
        (pose((0.05, 0, 0), 5.0), 0.2, KeyframeReason.INLIER_RATIO),
        (pose((0.09, 0, 0), 9.9), 0.25, KeyframeReason.NONE),
    ],
)
def test_keyframe_rule(motion, ratio, reason):
    rule = KeyframeRule(translation_m=0.1, rotation_deg=10.0, tau_track=0.25)
    last = pose((1.0, 0.0, 0.0), 45.0)
    assert rule.decide(last, last @ motion, ratio) == reason


def window_entry(seq, n):
    return WindowKeyframe(seq, np.eye(4), np.zeros((n, 3), np.float32), np.zeros((n, 32), np.uint8), np.zeros(n, np.int8))


def test_local_map_slides_and_counts_bytes():
    lm = LocalMap(2)
    assert lm.add(window_entry(0, 10)) is None
    assert lm.add(window_entry(1, 20)) is None
    out = lm.add(window_entry(2, 30))
    assert out is not None and out.seq == 0
    assert [k.seq for k in lm.keyframes] == [1, 2] and lm.n_points == 50
    assert lm.nbytes == 2 * M_POSE_BYTES + 50 * M_POINT_BYTES
    points, desc, slot = lm.arrays()
    assert points.shape == (50, 3) and desc.shape == (50, 32) and slot.tolist() == [0] * 20 + [1] * 30
    lm.remove_points(np.array([0, 1, 25]))
    assert [len(k.points_w) for k in lm.keyframes] == [18, 29]
    with pytest.raises(ValueError, match="capacity"):
        LocalMap(0)


def test_window_bytes_is_w_times_m_win(shared_data):
    seq = TumSequence(shared_data / "tum" / "fr1_rpy_100")
    cfg = FrontendConfig(window_keyframes=3)
    fe = frontend_for_sequence(seq, cfg)
    for i in range(40):
        f = seq[i]
        fe.track(f.rgb, f.depth_m, f.timestamp_s)
    mem = WindowMemory.of(fe)
    assert mem.keyframes == 3
    assert fe.window_bytes() == mem.window_bytes
    assert mem.window_bytes == 3 * M_POSE_BYTES + mem.points * M_POINT_BYTES
    assert 0.3 * cfg.n_features * M_POINT_BYTES < mem.m_win_bytes < cfg.n_features * M_POINT_BYTES + M_POSE_BYTES


def test_blank_frame_is_lost_then_recovered(shared_data):
    seq = TumSequence(shared_data / "tum" / "fr1_desk_9")
    fe = frontend_for_sequence(seq, FrontendConfig())
    results = []
    for i in range(len(seq)):
        f = seq[i]
        if i == 4:
            blank = fe.track(np.zeros_like(f.rgb), np.zeros_like(f.depth_m), f.timestamp_s)
            assert not blank.tracked and not blank.is_keyframe and blank.n_features == 0
            np.testing.assert_array_equal(blank.pose_world_cam, results[-1].pose_world_cam)  # held, no jump
            continue
        results.append(fe.track(f.rgb, f.depth_m, f.timestamp_s))
    recovered = results[4]
    assert recovered.tracked and recovered.relocalized and recovered.segment == 0
    assert all(r.segment == 0 and not r.new_segment for r in results)


def test_unrelated_view_starts_a_marked_new_segment(shared_data):
    seq = TumSequence(shared_data / "tum" / "fr1_desk_9")
    cfg = FrontendConfig(max_lost_frames=2)
    fe = frontend_for_sequence(seq, cfg)
    for i in range(3):
        f = seq[i]
        last = fe.track(f.rgb, f.depth_m, f.timestamp_s)
    rng = np.random.default_rng(0)
    t = seq[3].timestamp_s
    out = []
    for k in range(3):  # a view the window cannot explain: random texture on a plane
        rgb = rng.integers(0, 256, size=(480, 640, 3), dtype=np.uint8)
        depth = np.full((480, 640), 1.5 + 0.5 * k, np.float32)
        out.append(fe.track(rgb, depth, t + 0.03 * k))
    assert [r.tracked for r in out] == [False, False, False]
    assert [r.new_segment for r in out] == [False, False, True]
    assert out[2].is_keyframe and out[2].keyframe is not None and out[2].keyframe.segment == 1
    assert out[2].keyframe_reason == KeyframeReason.FIRST and out[2].segment == 1
    for r in out:
        np.testing.assert_array_equal(r.pose_world_cam, last.pose_world_cam)


def test_work_counts_are_reported(shared_data):
    seq = TumSequence(shared_data / "tum" / "fr1_desk_9")
    fe = frontend_for_sequence(seq, FrontendConfig())
    first = fe.track(seq[0].rgb, seq[0].depth_m, seq[0].timestamp_s)
    second = fe.track(seq[1].rgb, seq[1].depth_m, seq[1].timestamp_s)
    assert first.work.features_extracted == first.n_features > 0 and first.work.map_points_created > 0
    w = second.work.as_dict()
    assert w["map_points_projected"] > 0 and w["descriptors_compared"] > 0
    assert w["ransac_iterations"] >= 1 and w["refine_iterations"] >= 1 and w["pnp_points"] > 0


def test_config_rejects_unknown_and_invalid_keys():
    with pytest.raises(ValidationError, match=r"extra_forbidden|Extra inputs"):
        FrontendConfig(n_feature=500)
    with pytest.raises(ValidationError, match="max_depth_m"):
        FrontendConfig(min_depth_m=2.0, max_depth_m=1.0)
    with pytest.raises(ValidationError, match="level for codec zlib"):
        FrontendConfig(codec="zlib", level=12)
    with pytest.raises(ValueError, match="initial_pose must be 4x4"):
        Frontend(FrontendConfig(), TUM_FR1, initial_pose=np.eye(3))
