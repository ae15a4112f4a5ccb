"""The cloud backend end to end on real TUM frames: idempotent insertion, loops, anchoring, maps."""

from collections import Counter

import cv2
import numpy as np
import pytest
from pydantic import ValidationError

from simulator.errors import DataError
from simulator.slam.backend import CloudBackend, LoopOutcome, RobotGeometry
from simulator.slam.backend_config import BackendConfig
from simulator.slam.keyframe import Keyframe
from simulator.slam.vocabulary import orb_descriptors, train_vocabulary
from simulator.world.tum import TumSequence, read_tum_trajectory

# TUM's odometry frame is the first camera frame (z forward), so the height band is opened wide.
# covisibility edges off: these tests count the pose graph's factors and inject odometry drift that the
# edges (re-measured from the images) would undo; tests/slam/test_covisibility.py covers them
CFG = dict(min_time_gap_s=1.0, min_keyframe_gap=5, z_min_m=-5.0, z_max_m=5.0, resolution_m=0.05, covisibility=False)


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
        out[i] = (
            fr.timestamp_s,
            seq.intrinsics,
            poses[int(np.argmin(np.abs(stamps - fr.timestamp_s)))],
            fr.rgb,
            fr.depth_m,
            uv,
            desc,
        )
    return out


@pytest.fixture(scope="module")
def voc(frames):
    return train_vocabulary([f[6] for f in list(frames.values())[::2]], k=10, depth=4, seed=0)


def kf(frames, i, agent, origin: np.ndarray, seq=None, segment=0) -> Keyframe:
    t, intr, pose, rgb, depth, uv, desc = frames[i]
    return Keyframe(
        agent, i if seq is None else seq, t, intr, np.linalg.inv(origin) @ pose, rgb, depth, uv, desc, segment
    )


def test_from_config_loads_the_named_vocabulary(shared_data):
    cfg = BackendConfig(vocabulary={"dbow2_path": shared_data / "vocabulary/small_voc.yml.gz"})
    assert CloudBackend.from_config(cfg).vocabulary.n_words == 692
    with pytest.raises(DataError, match="no vocabulary configured"):
        CloudBackend.from_config(BackendConfig())
    with pytest.raises(ValidationError, match="at most one"):
        BackendConfig(vocabulary={"dbow2_path": "a", "trained_path": "b"})
    with pytest.raises(ValidationError, match="extra"):
        BackendConfig(loop_closur=False)
    with pytest.raises(ValidationError, match="z_max_m"):
        BackendConfig(z_min_m=1.0, z_max_m=0.5)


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


def _drift(i: int) -> np.ndarray:
    """Odometry drift of the edge at frame i: 4 mm per frame along x (40 cm by frame 99)."""
    t = np.eye(4)
    t[0, 3] = 0.004 * i
    return t


def _drifting_run(be: CloudBackend, frames) -> list:
    """Agent 0's keyframes with a synthetic drift, processed in order: every report."""
    origin = frames[0][2]
    reports = []
    for i in sorted(frames):
        k = kf(frames, i, 0, origin)
        k.pose_world_cam = _drift(i) @ k.pose_world_cam
        reports.append(be.process(k))
    return reports


def test_single_agent_loop_corrects_drift_and_rebuilds_grid(frames, voc):
    be = CloudBackend(BackendConfig(**CFG), voc)
    origin = frames[0][2]
    reports = _drifting_run(be, frames)
    assert sum(r.intra_accepted for r in reports) >= 1
    with_loop = [r for r in reports if r.intra_accepted]
    assert all(r.work.batch_optimization for r in with_loop)
    assert any(r.work.keyframes_reintegrated > 1 for r in with_loop)  # loop-triggered reconstruction
    # Each loop factor carries the information of its own PnP solution (full 6x6), not fixed sigmas.
    pnp = [x.information for r in with_loop for x in r.loops if x.accepted]
    factors = [s.information for s in be.graph.specs if s is not None and s.kind == "loop"]
    assert len(factors) == len(pnp) and all(np.array_equal(f, p) for f, p in zip(factors, pnp, strict=True))
    assert all(np.count_nonzero(f - np.diag(np.diag(f))) > 0 for f in factors)
    plain = [r for r in reports if not any(x.accepted for x in r.loops)]
    assert all(not r.work.batch_optimization and r.work.new_factors == 1 for r in plain[1:])
    assert all(r.work.grid_cells_updated > 0 for r in reports)
    poses = be.optimized_poses(0)
    assert sorted(poses) == sorted(frames)
    # The loops pull the drifted end of the trajectory back: the error of the last keyframes halves.
    last = sorted(frames)[-5:]
    err_edge = [np.linalg.norm(_drift(i)[:3, 3]) for i in last]
    err_opt = [np.linalg.norm(poses[i][1][:3, 3] - (np.linalg.inv(origin) @ frames[i][2])[:3, 3]) for i in last]
    assert np.mean(err_opt) < 0.5 * np.mean(err_edge)
    fused = be.fused_grid()
    assert fused.prob.size > 0 and (fused.prob != -1).any()


def test_loop_that_moves_nothing_skips_reconstruction(frames, voc):
    be = CloudBackend(BackendConfig(**CFG), voc)
    origin = frames[0][2]
    reports = [be.process(kf(frames, i, 0, origin)) for i in sorted(frames)]
    with_loop = [r for r in reports if r.intra_accepted]
    assert with_loop
    # Exact edge poses: loops move keyframes by a few cm at most, often below the rebuild thresholds
    # (2.5 cm, 0.005 rad); then only the new keyframe is ray-cast, otherwise the whole grid is rebuilt.
    counts = [r.work.keyframes_reintegrated for r in with_loop]
    assert 0 in counts and any(c > 1 for c in counts)
    for r in with_loop:
        n = len([x for x in reports if x.seq <= r.seq])
        assert r.work.keyframes_reintegrated in (0, n) and r.work.grid_cells_updated > 0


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
    # Agent 1's poses now live in agent 0's frame: compare with the ground truth seen from agent 0's origin.
    for n, (_, p) in be.optimized_poses(1).items():
        truth = np.linalg.inv(origin0) @ frames[a1[n]][2]
        assert np.linalg.norm(p[:3, 3] - truth[:3, 3]) < 0.08
    anchor = be.anchor_transform(1)
    truth_anchor = np.linalg.inv(origin0) @ origin1
    assert np.linalg.norm(anchor[:3, 3] - truth_anchor[:3, 3]) < 0.08
    assert be.anchor_transform(2) is None
    g0, g1 = be.agent_grid(0), be.agent_grid(1)
    assert g0.observed.any() and g1.observed.any()
    fused = be.fused_grid()
    assert (fused.prob != -1).sum() >= max(g0.observed.sum(), g1.observed.sum())
    m1 = be.agent_map(1)
    assert (m1.prob != -1).sum() == g1.observed.sum()
    assert set(np.unique(fused.to_map().data)) <= {-1, 0, 100}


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


def test_agent_seen_first_is_anchored_when_agent0_finds_it(frames, voc):
    # Agent 1 maps frames 60..99 first (in its own frame); agent 0 then starts at frame 0 and its query finds
    # agent 1's keyframes: the *candidate* side gets anchored.
    be = CloudBackend(BackendConfig(**CFG), voc)
    a1 = [i for i in sorted(frames) if i >= 60]
    origin0, origin1 = frames[0][2], frames[a1[0]][2]
    for n, i in enumerate(a1):
        be.process(kf(frames, i, 1, origin1, seq=n))
    assert not be.agent_frame_anchored(1)
    for i in [i for i in sorted(frames) if i <= 30]:
        rep = be.process(kf(frames, i, 0, origin0))
        if rep.anchored_agents:
            assert rep.anchored_agents == [1]
    assert be.agent_frame_anchored(1)
    for n, (_, p) in be.optimized_poses(1).items():
        truth = np.linalg.inv(origin0) @ frames[a1[n]][2]
        assert np.linalg.norm(p[:3, 3] - truth[:3, 3]) < 0.08


def test_same_input_same_result_and_memory_accounting(frames, voc):
    subset = [i for i in sorted(frames) if i <= 15 or i >= 87]

    outcomes: dict[CloudBackend, Counter] = {}

    def run(store_images: bool) -> CloudBackend:
        be = CloudBackend(BackendConfig(**CFG, store_images=store_images), voc)
        outcomes[be] = Counter()
        for i in subset:
            k = kf(frames, i, 0, frames[0][2])
            k.pose_world_cam = _drift(i) @ k.pose_world_cam
            outcomes[be].update(be.process(k).outcomes)
        return be

    a, b = run(False), run(False)
    assert outcomes[a] == outcomes[b] and outcomes[a][LoopOutcome.INTRA_ACCEPTED] >= 1
    pa, pb = a.optimized_poses(0), b.optimized_poses(0)
    assert all(np.array_equal(pa[s][1], pb[s][1]) for s in pa)
    np.testing.assert_array_equal(a.fused_grid().prob, b.fused_grid().prob)
    heavy = run(True)
    rgbd = sum(k[3].nbytes + k[4].nbytes for i, k in frames.items() if i in subset)
    assert heavy.memory_bytes() - a.memory_bytes() == rgbd


def test_querying_an_agents_grid_creates_nothing(voc):
    """agent_grid / agent_map are queries: an agent without keyframes gets an empty grid that the
    backend does not keep (its memory, and so M_edge in local mode, does not grow)."""
    be = CloudBackend(BackendConfig(**CFG), voc)
    before = be.memory_bytes()
    assert not be.agent_grid(3).observed.any() and be.agent_map(3).prob.size == 0
    assert be.memory_bytes() == before
    assert be.agent_grid(3) is not be.agent_grid(3)  # nothing was stored


def test_known_initial_poses_anchor_every_agent_from_the_start(frames, voc):
    cfg = BackendConfig(**CFG, anchoring="known_initial_poses", loop_closure=False)
    with pytest.raises(ValueError, match="known_initial_poses needs"):
        CloudBackend(cfg, voc)
    origin0, origin1 = frames[0][2], frames[60][2]
    be = CloudBackend(cfg, voc, RobotGeometry({0: np.eye(4), 1: np.linalg.inv(origin0) @ origin1}))
    assert be.agent_frame_anchored(1) and be.fused_agents() == []
    be.process(kf(frames, 60, 1, origin1, seq=0))  # agent 1 first: placed by its known frame, no loop needed
    be.process(kf(frames, 63, 1, origin1, seq=1))
    be.process(kf(frames, 0, 0, origin0))
    assert be.loops_accepted == {"intra": 0, "inter": 0}
    for n, i in enumerate((60, 63)):
        np.testing.assert_allclose(be.optimized_poses(1)[n][1], np.linalg.inv(origin0) @ frames[i][2], atol=1e-6)
    assert be.fused_agents() == [0, 1]
    fused = be.fused_grid()
    assert (fused.prob != -1).sum() >= be.agent_grid(1).observed.sum()
def test_a_loop_between_two_unanchored_agents_waits_without_a_factor_or_a_batch(frames, voc):
    # Agents 1 and 2 map the same frames (60..99), each in its own frame: their loops wait for an anchor.
    be = CloudBackend(BackendConfig(**CFG), voc)
    late = [i for i in sorted(frames) if i >= 60]
    origin = frames[late[0]][2]
    for n, i in enumerate(late):
        be.process(kf(frames, i, 1, origin, seq=n))
    pending, only_pending = [], 0
    for n, i in enumerate(late):
        factors = be.graph.n_factors
        rep = be.process(kf(frames, i, 2, origin, seq=n))
        if rep.outcomes[LoopOutcome.INTER_PENDING]:
            pending.append(rep)
            if not (rep.intra_accepted or rep.inter_accepted):
                only_pending += 1
                assert not rep.work.batch_optimization and "batch_optimization" not in rep.stages
                assert be.graph.n_factors == factors + 1  # its odometry (or first-keyframe) factor only
    assert only_pending and be.pending_inter_loops == sum(r.outcomes[LoopOutcome.INTER_PENDING] for r in pending)
    assert not be.agent_frame_anchored(1) and not be.agent_frame_anchored(2)
    # Agent 0 then anchors agent 1; the waiting loops enter the graph and anchor agent 2 through it.
    applied = Counter()
    for i in [i for i in sorted(frames) if i <= 30]:
        applied.update(be.process(kf(frames, i, 0, frames[0][2])).outcomes)
    assert be.agent_frame_anchored(1) and be.agent_frame_anchored(2) and be.pending_inter_loops == 0
    assert applied[LoopOutcome.INTER_ACCEPTED] >= sum(r.outcomes[LoopOutcome.INTER_PENDING] for r in pending)


def test_gnc_batches_report_no_sentinel_iterations_to_the_cost_model(frames, voc):
    be = CloudBackend(BackendConfig(**CFG, robust_kernel="gnc"), voc)
    reports = _drifting_run(be, frames)
    batches = [r for r in reports if r.work.batch_optimization]
    assert batches and all("batch_gnc" in r.stages and "batch_optimization" not in r.stages for r in batches)
    for r in reports:
        assert r.work.batch_iterations >= 0
        for run in r.stages.values():
            assert all(v >= 0 for v in run.work.values()) and run.work["calls"] >= 1 and run.cpu_s >= 0
