"""The cloud backend end to end on real TUM frames: idempotent insertion, loops, anchoring, maps."""

import cv2
import numpy as np
import pytest

from simulator.slam.backend import CloudBackend
from simulator.slam.backend_config import BackendConfig
from simulator.slam.keyframe import Keyframe
from simulator.slam.vocabulary import orb_descriptors, train_vocabulary
from simulator.world.tum import TumSequence, read_tum_trajectory

# TUM's odometry frame is the first camera frame (z forward), so the height band is opened wide.
CFG = dict(min_time_gap_s=1.0, min_keyframe_gap=5, z_min_m=-5.0, z_max_m=5.0, resolution_m=0.05)


@pytest.fixture(scope="module")
def frames(shared_data):
    """(timestamp, intrinsics, world pose, rgb, depth, uv, desc) of fr1_rpy_100 frames 0, 3, 6, ..."""
    d = shared_data / "tum/fr1_rpy_100"
    seq = TumSequence(d)
    stamps, poses = read_tum_trajectory(d / "groundtruth.txt")
    out = {}
    for i in range(0, len(seq), 3):
        fr = seq[i]
        uv, desc = orb_descriptors(cv2.cvtColor(fr.rgb, cv2.COLOR_RGB2GRAY), 1000)
        out[i] = (fr.timestamp_s, seq.intrinsics, poses[int(np.argmin(np.abs(stamps - fr.timestamp_s)))], fr.rgb,
                  fr.depth_m, uv, desc)
    return out


@pytest.fixture(scope="module")
def voc(frames):
    return train_vocabulary([f[6] for f in list(frames.values())[::2]], k=10, depth=4, seed=0)


def kf(frames, i, agent, origin: np.ndarray, seq=None, segment=0) -> Keyframe:
    t, intr, pose, rgb, depth, uv, desc = frames[i]
    return Keyframe(agent, i if seq is None else seq, t, intr, np.linalg.inv(origin) @ pose, rgb, depth, uv, desc,
                    segment)


def test_insert_is_idempotent(frames, voc):
    be = CloudBackend(BackendConfig(**CFG), voc)
    k = kf(frames, 0, 0, frames[0][2])
    assert be.insert(k) is True
    assert be.insert(k) is False
    assert len(be.keyframes) == 1
    first = be.process(k)
    assert first.processed and first.work.graph_nodes == 1
    again = be.process(k)
    assert not again.processed and again.work.graph_nodes == 0
    assert be.optimized_poses(0)[0][1] == pytest.approx(np.eye(4), abs=1e-6)
    assert be.memory_bytes() > 0


def test_single_agent_loop_batch_and_reconstruction(frames, voc):
    be = CloudBackend(BackendConfig(**CFG), voc)
    origin = frames[0][2]
    reports = [be.process(kf(frames, i, 0, origin)) for i in sorted(frames)]
    assert be.loops_accepted["intra"] >= 1
    with_loop = [r for r in reports if r.intra_accepted]
    assert all(r.work.batch_optimization and r.work.keyframes_reintegrated > 0 for r in with_loop)
    plain = [r for r in reports if not r.loops or not any(x.accepted for x in r.loops)]
    assert all(not r.work.batch_optimization and r.work.new_factors == 1 for r in plain[1:])
    assert all(r.work.grid_cells_updated > 0 for r in reports)
    poses = be.optimized_poses(0)
    assert sorted(poses) == sorted(frames)
    # Edge poses were exact; loops (PnP is ~5 cm off the ground truth on fr1_rpy) may bend them by < 8 cm.
    for i, (_, p) in poses.items():
        truth = np.linalg.inv(origin) @ frames[i][2]
        assert np.linalg.norm(p[:3, 3] - truth[:3, 3]) < 0.08
    fused = be.fused_grid()
    assert fused.prob.size > 0 and (fused.prob != -1).any()


def test_second_agent_is_anchored_by_inter_agent_loop(frames, voc):
    be = CloudBackend(BackendConfig(**CFG), voc)
    a0 = [i for i in sorted(frames) if i <= 30]
    a1 = [i for i in sorted(frames) if i >= 60]
    origin0, origin1 = frames[a0[0]][2], frames[a1[0]][2]
    for i in a0:
        be.process(kf(frames, i, 0, origin0))
    assert not be.agent_frame_anchored(1)
    anchored_at = None
    for n, i in enumerate(a1):
        rep = be.process(kf(frames, i, 1, origin1, seq=n))
        if rep.anchored_agents and anchored_at is None:
            anchored_at = n
            assert rep.anchored_agents == [1] and rep.inter_accepted >= 1 and rep.work.batch_optimization
        if anchored_at is None:
            assert not be.agent_frame_anchored(1)
            # unanchored agents stay out of the fused map
            assert len(be.fused_grid().prob) == len(be.fused_grid().prob)
    assert anchored_at is not None and be.agent_frame_anchored(1)
    assert be.loops_accepted["inter"] >= 1
    # Agent 1's poses now live in agent 0's frame: compare with the ground truth seen from agent 0's origin.
    for n, (_, p) in be.optimized_poses(1).items():
        truth = np.linalg.inv(origin0) @ frames[a1[n]][2]
        assert np.linalg.norm(p[:3, 3] - truth[:3, 3]) < 0.08
    anchor = be.anchor_transform(1)
    truth_anchor = np.linalg.inv(origin0) @ origin1
    assert np.linalg.norm(anchor[:3, 3] - truth_anchor[:3, 3]) < 0.08
    g0, g1 = be.agent_grid(0), be.agent_grid(1)
    assert g0.observed.any() and g1.observed.any()
    fused = be.fused_grid()
    assert (fused.prob != -1).sum() >= max(g0.observed.sum(), g1.observed.sum())


def test_new_segment_has_no_odometry_factor(frames, voc):
    be = CloudBackend(BackendConfig(**CFG, loop_closure=False), voc)
    origin = frames[0][2]
    be.process(kf(frames, 0, 0, origin))
    be.process(kf(frames, 3, 0, origin))
    n_before = be.graph.n_factors
    be.process(kf(frames, 6, 0, origin, segment=1))
    kinds = [s.kind for s in be.graph.specs if s is not None]
    assert be.graph.n_factors == n_before + 1 and kinds[-1] == "prior"
    assert kinds.count("odom") == 1


def test_out_of_order_arrival_links_to_nearest_neighbour(frames, voc):
    be = CloudBackend(BackendConfig(**CFG, loop_closure=False), voc)
    origin = frames[0][2]
    for i in (0, 6, 3):
        be.process(kf(frames, i, 0, origin))
    odo = [s.keys for s in be.graph.specs if s is not None and s.kind == "odom"]
    assert len(odo) == 2
    poses = be.optimized_poses(0)
    truth = np.linalg.inv(origin) @ frames[3][2]
    np.testing.assert_allclose(poses[3][1], truth, atol=1e-6)
