"""Cloud covisibility edges (slam/covisibility.py): each keyframe registered against its predecessors."""

import numpy as np
import pytest

from simulator.slam.backend import CloudBackend
from simulator.slam.backend_config import BackendConfig
from simulator.slam.covisibility import CovisibilityConfig, CovisibilityWork, register_pair
from simulator.slam.frontend_config import FrontendConfig
from simulator.slam.trajectory_eval import ape_rmse, read_groundtruth
from simulator.slam.vocabulary import load_dbow2
from simulator.system.sequence_vo import run_vo

RGBDSLAM_FR1_RPY_APE_M = 0.0287  # Endres et al. 2012, the TUM benchmark's fr1_rpy (whole sequence)


@pytest.fixture(scope="module")
def rpy(shared_data):
    vo = run_vo(shared_data / "tum" / "fr1_rpy_100", FrontendConfig(), keep_keyframes=True)
    voc = load_dbow2(shared_data / "vocabulary" / "small_voc.yml.gz")
    gt = read_groundtruth(shared_data / "tum" / "fr1_rpy_100" / "groundtruth.txt")
    return vo, voc, gt


def cloud_ape(vo, voc, gt, covisibility):
    backend = CloudBackend(BackendConfig(covisibility=covisibility), voc)
    edges = sum(backend.process(kf).work.covis_edges for kf in vo.keyframes)
    poses = backend.optimized_poses(0)
    seqs = sorted(poses)
    ape = ape_rmse(gt, np.array([poses[s][0] for s in seqs]), np.array([poses[s][1] for s in seqs]))
    return ape, edges


def test_covisibility_edges_on_fr1_rpy_100(rpy):
    """With edges the cloud stays below RGBDSLAM's published error and within 5 % of the plain chain. They
    lowered it (0.0208 -> 0.0162 m) while the edge's rolling-shutter motion was one frame pair's; with the
    smoothed motion the odometry alone reaches 0.0126 m and the edges give 0.0130 m at 30 Hz (at 15 Hz they
    still lower it, 0.0245 -> 0.0199 m: README "Accuracy against references")."""
    vo, voc, gt = rpy
    plain, no_edges = cloud_ape(vo, voc, gt, covisibility=False)
    covis, edges = cloud_ape(vo, voc, gt, covisibility=True)
    assert no_edges == 0 and edges >= len(vo.keyframes)
    assert covis <= 1.05 * plain, f"with edges {covis:.4f} m, without {plain:.4f} m"
    assert covis <= RGBDSLAM_FR1_RPY_APE_M


def test_a_pair_registers_to_the_edge_guess_with_positive_information(rpy):
    vo, voc, _ = rpy
    backend = CloudBackend(BackendConfig(covisibility=False), voc)
    for kf in vo.keyframes[:3]:
        backend.insert(kf)
    a, b = backend.keyframes.agent_records(0)[1:3]
    work = CovisibilityWork()
    edge = register_pair(a, b, CovisibilityConfig(), work)
    assert edge is not None and edge.entries == (a.entry, b.entry)
    guess = np.linalg.inv(a.pose_odom_cam) @ b.pose_odom_cam
    assert np.linalg.norm(edge.relative_pose[:3, 3] - guess[:3, 3]) < 0.05
    assert np.all(np.linalg.eigvalsh(edge.information) > 0)
    assert work.pairs_tried == 1 and work.edges == 1 and work.descriptors_compared > 0 and work.refine_iterations > 0
    # a keyframe against itself: the identity, as many inliers as it has keypoints with depth
    self_edge = register_pair(b, b, CovisibilityConfig(), work)
    assert self_edge is not None
    np.testing.assert_allclose(self_edge.relative_pose, np.eye(4), atol=1e-6)
