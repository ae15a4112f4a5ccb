"""Loop closure on real TUM fr1_rpy frames: the revisit is found and verified, a wrong candidate fails."""

import cv2
import numpy as np
import pytest

from simulator.slam.backend import CloudBackend
from simulator.slam.backend_config import BackendConfig
from simulator.slam.keyframe import Keyframe
from simulator.slam.loop_closure import LoopQueryWork, match_by_nodes, match_descriptors, ransac_iterations, verify
from simulator.slam.vocabulary import orb_descriptors, train_vocabulary
from simulator.world.tum import TumSequence, read_tum_trajectory


def tum_keyframes(seq_dir, agent_id=0, n_features=1000, indices=None) -> list[Keyframe]:
    """Keyframes from a TUM sequence; ground-truth poses stand in for the edge's poses (test input only),
    expressed relative to the first frame used."""
    seq = TumSequence(seq_dir)
    stamps, poses = read_tum_trajectory(seq_dir / "groundtruth.txt")
    indices = list(range(len(seq))) if indices is None else indices
    out = []
    first = None
    for i in indices:
        fr = seq[i]
        pose = poses[int(np.argmin(np.abs(stamps - fr.timestamp_s)))]
        first = pose if first is None else first
        uv, desc = orb_descriptors(cv2.cvtColor(fr.rgb, cv2.COLOR_RGB2GRAY), n_features)
        out.append(
            Keyframe(
                agent_id, i, fr.timestamp_s, seq.intrinsics, np.linalg.inv(first) @ pose, fr.rgb, fr.depth_m, uv, desc
            )
        )
    return out


@pytest.fixture(scope="module")
def rpy(shared_data):
    kfs = tum_keyframes(shared_data / "tum/fr1_rpy_100")
    voc = train_vocabulary([k.descriptors for k in kfs[::4]], k=10, depth=4, seed=0)
    return kfs, voc


def _rot_deg(r: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1))))


def _backend(voc, **kw) -> CloudBackend:
    cfg = BackendConfig(min_time_gap_s=1.0, min_keyframe_gap=10, **kw)
    return CloudBackend(cfg, voc)


def test_revisit_is_found_and_verified(rpy):
    kfs, voc = rpy
    be = _backend(voc)
    for kf in kfs[:61]:  # frames 0..60 in the database, as if already in the graph
        be.insert(kf)
        be.keyframes.mark_in_graph(be.keyframes.get(0, kf.seq))
    be.insert(kfs[85])
    query = be.keyframes.get(0, 85)
    result = be.detector.query(query)
    accepted = [r for r in result.results if r.accepted]
    assert len(accepted) == 1
    loop = accepted[0]
    # Frame 85 revisits the start of the sequence (frames 0..10 lie within 10 degrees of it).
    assert loop.candidate[1] <= 12
    assert loop.inliers >= 30
    cand = kfs[loop.candidate[1]]
    z_true = np.linalg.inv(cand.pose_world_cam) @ kfs[85].pose_world_cam
    err = np.linalg.inv(z_true) @ loop.relative_pose
    # Against ground truth the PnP pose is off by 2.6 deg / 5 cm here; fr1_rpy turns at up to ~60 deg/s and
    # its depth images are taken up to 20 ms apart from the RGB ones, so the bound is 4 deg / 8 cm.
    assert _rot_deg(err[:3, :3]) < 4.0
    assert np.linalg.norm(err[:3, 3]) < 0.08
    assert result.work.bow_postings > 0 and result.work.candidates_verified >= 1
    assert result.work.ransac_iterations >= 1


def test_recent_frames_are_not_candidates(rpy):
    kfs, voc = rpy
    be = _backend(voc)
    for kf in kfs[:30]:
        be.insert(kf)
        be.keyframes.mark_in_graph(be.keyframes.get(0, kf.seq))
    mask = be.detector.candidate_mask(be.keyframes.get(0, 29))
    seqs = np.nonzero(mask)[0]
    # 10 keyframes back and 1 s older: frames up to 19 at 30 Hz would pass the keyframe gap, the
    # time gap (about 30 frames) rules out the rest.
    ts = np.array([k.timestamp_s for k in kfs[:30]])
    assert all(ts[s] <= ts[29] - 1.0 and s <= 19 for s in seqs)


def test_wrong_candidate_is_rejected(rpy):
    kfs, voc = rpy
    be = _backend(voc)
    for i in (85, 45):  # frame 45 looks about 95 degrees away from frame 85
        be.insert(kfs[i])
    work = LoopQueryWork()
    res = verify(be.keyframes.get(0, 85), be.keyframes.get(0, 45), be.config, 0.1, work)
    assert not res.accepted
    assert res.inliers < be.config.min_inliers
    assert work.candidates_verified == 1


def test_inter_agent_loop_between_two_agents(rpy):
    kfs, voc = rpy
    be = _backend(voc)
    for kf in kfs[:20]:
        be.insert(kf)
        be.keyframes.mark_in_graph(be.keyframes.get(0, kf.seq))
    # Agent 1 sees what agent 0 saw at frame 88 (no time gap applies across agents).
    k = kfs[88]
    be.insert(Keyframe(1, 0, k.timestamp_s, k.intrinsics, np.eye(4), k.rgb, k.depth_m, k.keypoints_uv, k.descriptors))
    res = be.detector.query(be.keyframes.get(1, 0))
    acc = [r for r in res.results if r.accepted]
    assert len(acc) == 1 and acc[0].inter_agent and acc[0].candidate[0] == 0
    assert acc[0].candidate[1] <= 12


def test_ransac_iteration_count():
    assert ransac_iterations(1.0, 0.99, 100) == 1
    assert ransac_iterations(0.0, 0.99, 100) == 100
    assert ransac_iterations(0.5, 0.99, 1000) == 146  # log(0.01) / log(1 - 0.5^5)


def test_bow_guided_matching_agrees_with_brute_force(rpy):
    kfs, voc = rpy
    q, t = kfs[85].descriptors, kfs[4].descriptors
    brute = {tuple(p) for p in match_descriptors(q, t, 0.8, 50).tolist()}
    one_node = {
        tuple(p) for p in match_by_nodes(q, np.zeros(len(q), int), t, np.zeros(len(t), int), 0.8, 50)[0].tolist()
    }
    assert len(brute) > 100
    assert len(brute & one_node) >= 0.95 * len(brute)
    _, qn = voc.descend(q, 3)
    _, tn = voc.descend(t, 3)
    guided, compared = match_by_nodes(q, qn, t, tn, 0.8, 50)
    assert compared < len(q) * len(t) / 20  # far fewer comparisons
    assert len({tuple(p) for p in guided.tolist()} & brute) >= 0.5 * len(guided)
