"""Frontend building blocks: radius search, matching, pose refinement, depth sampling, shutter model."""

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from simulator.camera import TUM_DEFAULT
from simulator.slam.features import bucket_select
from simulator.slam.matching import brute_force_match, guided_match, hamming, radius_pairs
from simulator.slam.measurements import DepthSampler, rolling_shutter_correct, undistort
from simulator.slam.pose import pnp_ransac, ransac_iterations_needed, refine_pose, se3_exp


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10**6), n=st.integers(0, 60), m=st.integers(0, 60), radius=st.floats(1.0, 40.0))
def test_radius_pairs_equals_brute_force(seed, n, m, radius):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-20, 200, size=(n, 2))
    p = rng.uniform(0, 180, size=(m, 2))
    qi, pj = radius_pairs(q, p, radius)
    d = np.linalg.norm(q[:, None, :] - p[None, :, :], axis=2) if n and m else np.zeros((n, m))
    expected = sorted(zip(*np.nonzero(d < radius), strict=True))
    assert sorted(zip(qi.tolist(), pj.tolist(), strict=True)) == [(int(a), int(b)) for a, b in expected]


def test_hamming_matches_opencv():
    rng = np.random.default_rng(1)
    a = rng.integers(0, 256, (50, 32), dtype=np.uint8)
    b = rng.integers(0, 256, (50, 32), dtype=np.uint8)
    expected = [cv2.norm(a[i], b[i], cv2.NORM_HAMMING) for i in range(50)]
    assert hamming(a, b).tolist() == expected


def test_guided_and_brute_force_matching_are_one_to_one_and_correct():
    rng = np.random.default_rng(2)
    desc = rng.integers(0, 256, (200, 32), dtype=np.uint8)
    uv = rng.uniform(0, 600, (200, 2)).astype(np.float32)
    noisy = desc.copy()
    flips = rng.integers(0, 256, (200, 4))
    for i in range(200):
        for bit in flips[i]:
            noisy[i, bit // 8] ^= 1 << (bit % 8)  # a few bits differ, as between two views
    proj = uv + rng.normal(0, 2, uv.shape)
    m = guided_match(proj, np.arange(200), desc, uv, noisy, radius_px=10.0, max_hamming=64, ratio=0.9)
    assert len(m) >= 190 and np.array_equal(m.feature_idx, m.map_idx)
    assert len(set(m.feature_idx.tolist())) == len(m) and len(set(m.map_idx.tolist())) == len(m)
    bf = brute_force_match(noisy, desc, max_hamming=64, ratio=0.8)
    assert len(bf) >= 190 and np.array_equal(bf.feature_idx, bf.map_idx)
    assert bf.pairs_compared == 200 * 200


def guided_match_reference(proj, map_idx, map_desc, feat_uv, feat_desc, radius_px, max_hamming, ratio):
    """guided_match's rule, one map point at a time: (feature, map point, distance) sorted by feature."""
    accepted = {}
    for i, mp in enumerate(map_idx):
        near = np.flatnonzero(np.linalg.norm(feat_uv - proj[i], axis=1) < radius_px)
        cands = sorted((cv2.norm(map_desc[mp], feat_desc[j], cv2.NORM_HAMMING), j) for j in near)
        if not cands:
            continue
        d, j = cands[0]
        second = cands[1][0] if len(cands) > 1 else np.inf
        if d <= max_hamming and d < ratio * second and (j not in accepted or (d, mp) < accepted[j]):
            accepted[j] = (d, mp)  # every feature keeps its closest map point (ties: lowest index)
    return [(j, mp, d) for j, (d, mp) in sorted(accepted.items())]


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10**6), n=st.integers(0, 40), m=st.integers(0, 40), ratio=st.sampled_from([0.5, 0.9, 1.0]))
def test_guided_match_equals_reference(seed, n, m, ratio):
    rng = np.random.default_rng(seed)
    words = rng.integers(0, 256, (3, 32), dtype=np.uint8)  # few distinct descriptors: many distance ties
    map_desc = words[rng.integers(0, 3, 60)]
    map_desc[rng.random(60) < 0.5, 0] ^= 1
    feat_desc = words[rng.integers(0, 3, m)]
    proj = rng.uniform(0, 60, (n, 2))
    feat_uv = rng.uniform(0, 60, (m, 2)).astype(np.float32)
    map_idx = rng.permutation(60)[:n]
    got = guided_match(proj, map_idx, map_desc, feat_uv, feat_desc, 12.0, 64, ratio)
    expected = guided_match_reference(proj, map_idx, map_desc, feat_uv, feat_desc, 12.0, 64, ratio)
    assert list(zip(got.feature_idx.tolist(), got.map_idx.tolist(), got.distance.tolist(), strict=True)) == expected


def test_bucket_select_spreads_features():
    rng = np.random.default_rng(3)
    cluster = rng.uniform(0, 50, (500, 2))  # strong corners all in one corner of the image
    spread = rng.uniform(0, 640, (500, 2)) * [1, 0.75]
    uv = np.vstack([cluster, spread]).astype(np.float32)
    response = np.concatenate([np.full(500, 10.0), np.full(500, 1.0)]).astype(np.float32)
    keep = bucket_select(uv, response, 640, 480, 8, 6, 200)
    assert len(keep) == 200 and len(set(keep.tolist())) == 200
    assert (keep >= 500).sum() > 100  # most of the budget goes to the other cells


def synthetic_view(seed=0, n=300, outliers=60):
    rng = np.random.default_rng(seed)
    K = TUM_DEFAULT.matrix
    pts = np.column_stack([rng.uniform(-2, 2, n), rng.uniform(-1.5, 1.5, n), rng.uniform(1.5, 4, n)])
    T_true = se3_exp(np.array([0.02, -0.03, 0.01, 0.05, -0.02, 0.04]))
    Xc = pts @ T_true[:3, :3].T + T_true[:3, 3]
    uv = TUM_DEFAULT.project(Xc) + rng.normal(0, 0.5, (n, 2))
    uv[:outliers] = rng.uniform(0, 640, (outliers, 2))  # gross mismatches
    depth = Xc[:, 2] + rng.normal(0, 0.005, n)
    return K, pts, uv, depth, T_true


def test_pnp_ransac_and_refinement_recover_the_pose():
    K, pts, uv, depth, T_true = synthetic_view()
    ransac = pnp_ransac(pts, uv, K, None, 200, 4.0, 0.99, seed=0)
    assert ransac.ok and set(ransac.inliers.tolist()) >= set(range(60, 300)) - set(range(60, 70))
    init = np.zeros(len(pts), bool)
    init[ransac.inliers] = True
    ref = refine_pose(np.eye(4), pts, uv, np.ones(len(pts)), depth, K, 0.08, init, 3, 10)
    np.testing.assert_allclose(ref.T_cw, T_true, atol=2e-3)
    assert not ref.inlier_mask[:60].any() and ref.inlier_mask[60:].mean() > 0.95


def test_ransac_iteration_count_follows_opencv_formula():
    assert ransac_iterations_needed(1.0, 0.99, 100) == 1
    assert ransac_iterations_needed(0.5, 0.99, 1000) == 72  # log(0.01) / log(1 - 0.5^4)
    assert ransac_iterations_needed(0.01, 0.99, 100) == 100


def test_depth_sampler_accepts_slanted_planes_and_rejects_edges():
    h, w = 60, 80
    vv, uu = np.mgrid[0:h, 0:w]
    inv = 0.5 + 0.004 * uu + 0.002 * vv  # a slanted plane: inverse depth is linear in the pixels
    depth = (1.0 / inv).astype(np.float32)
    depth[:, 40:] = 1.0  # a step: occluding edge at u = 40
    depth[50:, :] = 0.0  # a hole
    sampler = DepthSampler(0.1, 8.0, 2, 0.01)
    z = sampler.sample(np.array([[20.0, 20.0], [40.0, 20.0], [60.0, 20.0], [20.0, 49.0]], np.float32), depth)
    assert z[0] == pytest.approx(depth[20, 20]) and z[2] == pytest.approx(1.0)
    assert z[1] == 0.0 and z[3] == 0.0


def test_undistort_is_identity_without_distortion_and_inverts_projection():
    K = TUM_DEFAULT.matrix
    uv = np.array([[100.0, 50.0], [320.0, 240.0], [600.0, 400.0]], np.float32)
    np.testing.assert_allclose(undistort(uv, K, np.zeros(5)), uv, atol=1e-3)
    d = np.array([0.262383, -0.953104, -0.005358, 0.002628, 1.163314])
    rays = np.column_stack([(uv[:, 0] - K[0, 2]) / K[0, 0], (uv[:, 1] - K[1, 2]) / K[1, 1], np.ones(3)])
    distorted, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), K, d)
    np.testing.assert_allclose(undistort(distorted.reshape(-1, 2).astype(np.float32), K, d), uv, atol=0.05)


def test_rolling_shutter_correction():
    K = TUM_DEFAULT.matrix
    uv = np.array([[320.0, 0.0], [320.0, 240.0], [320.0, 480.0]], np.float32)
    still = np.eye(4)
    np.testing.assert_allclose(rolling_shutter_correct(uv, K, 480, 0.02, still, 0.033), uv, atol=1e-4)
    yaw = np.eye(4)
    yaw[:3, :3] = cv2.Rodrigues(np.array([0.0, 0.1, 0.0]))[0]  # turning about the camera's y axis
    out = rolling_shutter_correct(uv, K, 480, 0.02, yaw, 0.033)
    assert out[1, 0] == pytest.approx(320.0, abs=1e-3)  # the middle row is the reference
    shift = 525.0 * 0.1 / 0.033 * 0.01  # focal * omega * half the readout
    assert out[2, 0] - 320.0 == pytest.approx(shift, rel=0.02) and out[0, 0] - 320.0 == pytest.approx(-shift, rel=0.02)


def _corridor_view(seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """A grey image like a view down a long corridor: a busy far band with no depth reading (beyond the
    sensor's range) above a weakly textured near floor with depth, as in the extended scene's hall."""
    rng = np.random.default_rng(seed)
    gray = np.full((480, 640), 128, np.uint8)
    far = rng.integers(0, 256, (30, 160), dtype=np.uint8)  # high-contrast clutter, 4 px blocks
    gray[100:220] = cv2.resize(far, (640, 120), interpolation=cv2.INTER_NEAREST)
    floor = rng.integers(100, 156, (26, 64), dtype=np.uint8)  # low-contrast tiles, 10 px blocks
    gray[220:] = cv2.resize(floor, (640, 260), interpolation=cv2.INTER_NEAREST)
    depth = np.zeros((480, 640), np.float32)
    depth[220:] = np.linspace(8.0, 0.8, 260, dtype=np.float32)[:, None]
    return gray, depth


def test_detection_goes_where_depth_is_when_most_corners_lack_it():
    from simulator.slam.features import OrbExtractor
    from simulator.slam.frontend_config import FrontendConfig

    gray, depth = _corridor_view()
    cfg = FrontendConfig()
    blind = OrbExtractor(cfg.model_copy(update={"depth_mask_share": 2.0})).extract(gray, depth)
    aware_ex = OrbExtractor(cfg)
    aware = aware_ex.extract(gray, depth)
    sampler = DepthSampler(cfg.min_depth_m, cfg.max_depth_m, cfg.depth_patch_radius_px,
                           cfg.depth_patch_max_inv_residual)
    with_depth_blind = int((sampler.sample(blind.uv, depth) > 0).sum())
    with_depth_aware = int((sampler.sample(aware.uv, depth) > 0).sum())
    assert aware_ex.last_used_depth_mask
    assert with_depth_blind < 0.2 * cfg.n_features  # the clutter takes the budget: too few to track
    assert with_depth_aware >= 0.9 * len(aware) and len(aware) >= cfg.n_features // 2


def test_detection_is_unchanged_when_most_corners_have_depth():
    from simulator.slam.features import OrbExtractor
    from simulator.slam.frontend_config import FrontendConfig

    gray, depth = _corridor_view()
    depth[:220] = 3.0  # the clutter is within range now
    ex = OrbExtractor(FrontendConfig())
    with_depth, without = ex.extract(gray, depth), OrbExtractor(FrontendConfig()).extract(gray)
    assert not ex.last_used_depth_mask
    np.testing.assert_array_equal(with_depth.uv, without.uv)
    np.testing.assert_array_equal(with_depth.descriptors, without.descriptors)
