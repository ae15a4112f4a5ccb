"""The frontend's window bundle adjustment on a synthetic window: it pulls perturbed poses and points back to
the truth, keeps the oldest keyframe fixed, and drops the outlier observations it finds."""

import math

import numpy as np

from simulator.camera import CameraIntrinsics
from simulator.slam.frontend import Frontend
from simulator.slam.frontend_config import FrontendConfig
from simulator.slam.local_map import LocalMap, Observations, WindowKeyframe
from simulator.slam.memory import M_POINT_BYTES, M_POSE_BYTES
from simulator.slam.window_ba import adjust_window
from simulator.system.sequence_vo import frontend_for_sequence
from simulator.world.tum import TumSequence

K = np.array([[525.0, 0.0, 319.5], [0.0, 525.0, 239.5], [0.0, 0.0, 1.0]])
LEVEL_SIGMA = 1.2 ** np.arange(8)
BASELINE_M = FrontendConfig().local_ba_depth_baseline_m


def _pose_wc(i: int) -> np.ndarray:
    T = np.eye(4)
    c, s = math.cos(0.04 * i), math.sin(0.04 * i)
    T[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    T[:3, 3] = [0.08 * i, 0.01 * i, 0.02 * i]
    return T


def _window(seed: int, n_kf: int = 5, n_points: int = 400, outliers: int = 0):
    """A window as the frontend builds it: each point owned by one keyframe, seen by several."""
    rng = np.random.default_rng(seed)
    truth_wc = [_pose_wc(i) for i in range(n_kf)]
    points = rng.uniform([-1.5, -1.0, 2.0], [1.8, 1.0, 4.0], (n_points, 3))
    owner = rng.integers(0, n_kf, n_points)
    lm = LocalMap(n_kf)
    bad_obs: list[tuple[int, int]] = []
    for i, T_wc in enumerate(truth_wc):
        T_cw = np.linalg.inv(T_wc)
        Xc = points @ T_cw[:3, :3].T + T_cw[:3, 3]
        seen = np.flatnonzero((rng.random(n_points) < 0.8) | (owner == i))
        level = rng.integers(0, 3, len(seen)).astype(np.int8)
        uv = K[:2, :2] @ (Xc[seen, :2] / Xc[seen, 2:3]).T + K[:2, 2:3]
        uv = uv.T + rng.normal(0, 0.7, (len(seen), 2)) * LEVEL_SIGMA[level][:, None]
        z = Xc[seen, 2] * (1 + rng.normal(0, 0.002, len(seen)))
        z[rng.random(len(seen)) < 0.2] = 0.0  # some features without a depth reading
        if outliers and i > 0:
            bad = rng.choice(len(seen), outliers, replace=False)
            uv[bad] += rng.uniform(25, 40, (outliers, 2))
            bad_obs += [(i, int(seen[b])) for b in bad]
        mine = np.flatnonzero(owner == i)
        pose = T_wc.copy()
        if i > 0:  # tracking error: a few cm and a fraction of a degree
            pose[:3, 3] += rng.normal(0, 0.02, 3)
        lm.add(
            WindowKeyframe(
                seq=i, pose_world_cam=pose,
                points_w=(points[mine] + rng.normal(0, 0.02, (len(mine), 3))).astype(np.float32),
                descriptors=np.zeros((len(mine), 32), np.uint8), octave=np.zeros(len(mine), np.int8),
                point_id=mine.astype(np.int64),
                observations=Observations(seen.astype(np.int64), uv.astype(np.float32), z.astype(np.float32), level),
            )
        )
    return lm, truth_wc, points, bad_obs


def _errors(lm: LocalMap, truth_wc, points) -> tuple[float, float]:
    pose_err = max(np.linalg.norm(k.pose_world_cam[:3, 3] - truth_wc[k.seq][:3, 3]) for k in lm.keyframes[1:])
    pts, _, _ = lm.arrays()
    point_err = float(np.median(np.linalg.norm(pts - points[lm.point_ids()], axis=1)))
    return float(pose_err), point_err


def test_window_ba_pulls_poses_and_points_to_the_truth():
    lm, truth_wc, points, _ = _window(0)
    pose0 = lm.keyframes[0].pose_world_cam.copy()
    pose_before, point_before = _errors(lm, truth_wc, points)
    work = adjust_window(lm, K, BASELINE_M, LEVEL_SIGMA, fixed_keyframes=1, rounds=2, iterations=10)
    pose_after, point_after = _errors(lm, truth_wc, points)
    assert pose_before > 0.02 and point_before > 0.02
    assert pose_after < 5e-3 and pose_after < 0.15 * pose_before, (pose_before, pose_after)  # ~4 cm to ~3 mm
    assert point_after < 0.35 * point_before, (point_before, point_after)  # ~30 mm to ~8 mm
    np.testing.assert_array_equal(lm.keyframes[0].pose_world_cam, pose0)  # the gauge did not move
    assert work.keyframes_free == 4 and work.keyframes_fixed == 1 and work.iterations > 0
    seen = np.bincount(np.concatenate([k.observations.point_id for k in lm.keyframes]))
    assert work.points == int((seen >= 2).sum()) > 390  # the points seen twice or more
    assert work.observations == int(seen[seen >= 2].sum())


def test_window_ba_drops_outlier_observations():
    lm, truth_wc, points, bad_obs = _window(1, outliers=8)
    before = {k.seq: len(k.observations.point_id) for k in lm.keyframes}
    seen = np.bincount(np.concatenate([k.observations.point_id for k in lm.keyframes]))
    bad_obs = [(i, p) for i, p in bad_obs if seen[p] >= 2]  # a point seen once is not adjusted, nor tested
    assert len(bad_obs) >= 30
    work = adjust_window(lm, K, BASELINE_M, LEVEL_SIGMA, fixed_keyframes=1, rounds=3, iterations=10)
    assert _errors(lm, truth_wc, points)[0] < 5e-3
    left = {k.seq: set(k.observations.point_id.tolist()) for k in lm.keyframes}
    assert all(p not in left[i] for i, p in bad_obs)  # every gross outlier is gone
    dropped = sum(before[s] - len(left[s]) for s in before)
    assert dropped == work.outliers and len(bad_obs) <= dropped < len(bad_obs) + 0.06 * sum(before.values())


def test_points_seen_once_or_too_few_observations_skip_the_adjustment():
    lm, _, _, _ = _window(2, n_kf=2, n_points=15)
    poses = [k.pose_world_cam.copy() for k in lm.keyframes]
    work = adjust_window(lm, K, BASELINE_M, LEVEL_SIGMA)
    assert work.iterations == 0  # fewer than MIN_OBSERVATIONS on the free keyframe
    for k, p in zip(lm.keyframes, poses, strict=True):
        np.testing.assert_array_equal(k.pose_world_cam, p)


def test_frontend_with_local_ba_reports_the_adjusted_keyframe_poses(shared_data):
    """On real frames: every window keyframe carries its points' ids and observations (counted in the window
    bytes), the adjustment runs at keyframes only, and the keyframe packet, the frame's pose and the window
    entry agree on the adjusted pose."""
    seq = TumSequence(shared_data / "tum" / "fr1_rpy_100")
    fe = frontend_for_sequence(seq, FrontendConfig(local_ba=True))
    adjusted = 0
    for i in range(30):
        f = seq[i]
        res = fe.track(f.rgb, f.depth_m, f.timestamp_s)
        assert res.tracked
        if not res.is_keyframe:
            assert res.work.ba_iterations == 0
            continue
        adjusted += res.work.ba_iterations > 0
        entry = fe.local_map.keyframes[-1]
        np.testing.assert_array_equal(res.keyframe.pose_world_cam, res.pose_world_cam)
        np.testing.assert_array_equal(entry.pose_world_cam, res.pose_world_cam)
    assert adjusted >= 3
    ids = fe.local_map.point_ids()
    assert len(ids) == fe.local_map.n_points == len(np.unique(ids))
    entries = fe.local_map.keyframes
    obs_bytes = sum(e.observations.nbytes + e.point_id.nbytes for e in entries)
    assert fe.window_bytes() == len(entries) * M_POSE_BYTES + len(ids) * M_POINT_BYTES + obs_bytes


def test_local_ba_off_keeps_no_ids():
    fe = Frontend(FrontendConfig(), CameraIntrinsics(525.0, 525.0, 319.5, 239.5, 640, 480))
    assert FrontendConfig().local_ba is False
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 255, (480, 640, 3), np.uint8)
    fe.track(rgb, np.full((480, 640), 2.0, np.float32), 0.0)
    assert all(e.point_id is None and e.observations is None for e in fe.local_map.keyframes)
