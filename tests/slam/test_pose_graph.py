"""Pose graph: full information, lazy iSAM2 rebuild after a batch, recovery of a multi-agent graph with wrong loops."""

import gtsam
import numpy as np
import pytest

from simulator.slam.backend_config import RobustKernel
from simulator.slam.pose_graph import FactorSpec, PoseGraph, diagonal_information, pose_key


def _se2(x: float, y: float, theta: float = 0.0) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


def test_correlated_information_gives_the_weighted_mean_of_two_measurements():
    # Two between-factors 0 -> 1 measuring pure translations z1, z2 with correlated information O1, O2
    # (theta held by the information at 0): the optimum is the information-weighted mean
    # (O1 + O2)^-1 (O1 z1 + O2 z2), which a diagonal approximation misses.
    o1 = np.array([[40.0, 25.0, 0.0], [25.0, 20.0, 0.0], [0.0, 0.0, 1e6]])
    o2 = np.array([[10.0, -6.0, 0.0], [-6.0, 30.0, 0.0], [0.0, 0.0, 1e6]])
    z1, z2 = np.array([1.0, 0.2]), np.array([1.3, -0.4])
    pg = PoseGraph(kernel=RobustKernel.NONE, dim=2, batch_relative_tol=1e-12)
    pg.add_node(0, _se2(0, 0))
    pg.add_node(1, _se2(0.5, 0.5))
    pg.add_factor(FactorSpec("prior", (0,), _se2(0, 0), np.eye(3) * 1e8))
    pg.add_factor(FactorSpec("odom", (0, 1), _se2(*z1), o1))
    pg.add_factor(FactorSpec("odom", (0, 1), _se2(*z2), o2))
    stats = pg.optimize_batch()
    expected = np.linalg.solve(o1[:2, :2] + o2[:2, :2], o1[:2, :2] @ z1 + o2[:2, :2] @ z2)
    np.testing.assert_allclose(pg.pose(1)[:2, 2], expected, atol=1e-7)
    diagonal = (np.diag(o1)[:2] * z1 + np.diag(o2)[:2] * z2) / (np.diag(o1)[:2] + np.diag(o2)[:2])
    assert np.linalg.norm(expected - diagonal) > 0.1  # the off-diagonal terms matter here
    assert stats.converged and stats.iterations >= 1 and (stats.nodes, stats.factors) == (2, 3)


def test_information_must_be_symmetric_positive_definite():
    pg = PoseGraph()
    pg.add_node(0, np.eye(4))
    indefinite = np.diag([1.0, 1, 1, 1, 1, -1])
    with pytest.raises(ValueError, match="not symmetric positive definite"):
        pg.add_factor(FactorSpec("prior", (0,), np.eye(4), indefinite))
    asymmetric = np.eye(6)
    asymmetric[0, 1] = 0.5
    with pytest.raises(ValueError, match="not symmetric positive definite"):
        pg.add_factor(FactorSpec("prior", (0,), np.eye(4), asymmetric))
    with pytest.raises(ValueError, match=r"expected \(6, 6\)"):
        FactorSpec("prior", (0,), np.eye(4), np.eye(3))
    with pytest.raises(ValueError, match="3-dof pose in a 3D graph"):
        pg.add_factor(FactorSpec("prior", (0,), np.eye(3), np.eye(3)))
    assert pg.n_factors == 0  # nothing half-added


def test_isam2_solves_a_tight_loop_on_a_long_loose_chain():
    # Two chains of 240 keyframes with loose odometry, the second hanging from the first by three very
    # tight loops at one node (as an agent anchored by PnP-weighted loops): the Hessian is valid but of
    # condition ~5e11, where iSAM2's Cholesky throws "indeterminate linear system" (measured); QR solves it.
    n = 240
    step = gtsam.Pose3(gtsam.Rot3.Yaw(0.01), gtsam.Point3(0.2, 0, 0)).matrix()
    a0 = [np.eye(4)]
    for _ in range(n - 1):
        a0.append(a0[-1] @ step)
    a1 = [gtsam.Pose3(gtsam.Rot3.Yaw(1.0), gtsam.Point3(0, 5, 0)).matrix() @ p for p in a0]
    pg = PoseGraph()
    for agent, poses in enumerate((a0, a1)):
        for i, p in enumerate(poses):
            pg.add_node(pose_key(agent, i), p)
            if i:
                z = np.linalg.inv(poses[i - 1]) @ p
                pg.add_factor(FactorSpec("odom", (pose_key(agent, i - 1), pose_key(agent, i)), z, diagonal_information(0.01, 0.02)))
    pg.add_factor(FactorSpec("prior", (pose_key(0, 0),), a0[0], diagonal_information(1e-4, 1e-4)))
    for j in (n - 3, n - 2, n - 1):
        z = np.linalg.inv(a1[n // 2]) @ a0[j]
        info = np.diag([3e7] * 3 + [3e6] * 3)
        pg.add_factor(FactorSpec("loop", (pose_key(1, n // 2), pose_key(0, j)), z, info, robust=True))
    pg.update()
    assert pg.error() < 1e-9
    np.testing.assert_allclose(pg.pose(pose_key(1, n - 1)), a1[n - 1], atol=1e-6)


def _drifting_circle(n: int = 30) -> tuple[PoseGraph, list[np.ndarray], list[np.ndarray]]:
    """A circle whose odometry drifts, without its closing loop yet; returns (graph, truth, odometry)."""
    rng = np.random.default_rng(3)
    truth = _circle(n, 5.0)
    pg = PoseGraph(kernel=RobustKernel.NONE)
    odo = []
    est = truth[0]
    for i, p in enumerate(truth):
        if i:
            z = _noisy_rel(truth[i - 1], p, rng, 0.01, 0.02) @ gtsam.Pose3.Expmap([0, 0, 0.01, 0.02, 0, 0]).matrix()
            odo.append(z)
            est = est @ z
        pg.add_node(pose_key(0, i), est)
        if i:
            pg.add_factor(FactorSpec("odom", (pose_key(0, i - 1), pose_key(0, i)), z, diagonal_information(0.01, 0.02)))
    pg.add_factor(FactorSpec("prior", (pose_key(0, 0),), truth[0], diagonal_information(1e-4, 1e-4)))
    pg.update()
    return pg, truth, odo


def test_batch_does_not_rebuild_isam2_until_the_graph_grows(monkeypatch):
    pg, truth, _ = _drifting_circle()
    built = []
    original = pg._new_isam
    monkeypatch.setattr(pg, "_new_isam", lambda: built.append(1) or original())
    n = len(truth)
    z = np.linalg.inv(truth[n - 1]) @ truth[0]
    pg.add_factor(FactorSpec("loop", (pose_key(0, n - 1), pose_key(0, 0)), z, diagonal_information(0.02, 0.05)))
    first = pg.optimize_batch()
    second = pg.optimize_batch()  # a batch right after a batch starts from its optimum
    est = pg.estimate()
    assert built == []  # two batches and a read of the estimate: no iSAM2 rebuilt
    assert second.error_before == pytest.approx(first.error_after, rel=1e-12)
    assert pg.error() == pytest.approx(second.error_after, rel=1e-9)
    assert est.size() == n
    # The caller continues incrementally: the next update rebuilds once and reports it as its work.
    pg.add_node(pose_key(0, n), pg.pose(pose_key(0, n - 1)) @ z)
    pg.add_factor(FactorSpec("odom", (pose_key(0, n - 1), pose_key(0, n)), z, diagonal_information(0.01, 0.02)))
    stats = pg.update()
    assert built == [1] and stats.rebuilt
    assert stats.variables_reeliminated == n + 1 and (stats.new_factors, stats.new_values) == (1, 1)
    later = pg.update()
    assert built == [1] and not later.rebuilt


def test_incremental_update_after_a_loop_continues_from_the_batch_optimum():
    pg, truth, odo = _drifting_circle()
    n = len(truth)
    drifted = np.linalg.norm(pg.pose(pose_key(0, n - 1))[:3, 3] - truth[n - 1][:3, 3])
    z = np.linalg.inv(truth[n - 1]) @ truth[0]
    pg.add_factor(FactorSpec("loop", (pose_key(0, n - 1), pose_key(0, 0)), z, diagonal_information(0.001, 0.002)))
    pg.optimize_batch()
    optimum = {i: pg.pose(pose_key(0, i)) for i in range(n)}
    closed = np.linalg.norm(optimum[n - 1][:3, 3] - truth[n - 1][:3, 3])
    assert drifted > 0.2 and closed < 0.1 * drifted
    # One more keyframe by odometry from the optimised last pose: it adds no information on the old nodes,
    # so after the iSAM2 step they stay at the batch optimum (to LM's stopping tolerance; the drift it
    # corrected is > 0.2 m), and the new node sits at optimum[n-1] * z.
    step = odo[0]
    key = pose_key(0, n)
    pg.add_node(key, pg.pose(pose_key(0, n - 1)) @ step)
    pg.add_factor(FactorSpec("odom", (pose_key(0, n - 1), key), step, diagonal_information(0.01, 0.02)))
    pg.update()
    est = pg.estimate()
    for i in range(n):
        np.testing.assert_allclose(est.atPose3(pose_key(0, i)).matrix(), optimum[i], atol=1e-4)
    np.testing.assert_allclose(est.atPose3(key).matrix(), optimum[n - 1] @ step, atol=1e-4)
    # A second loop is handled incrementally from there and keeps the graph consistent with a batch.
    again = np.linalg.inv(step) @ z @ step  # node n is node 0 plus one step, as node 1 is
    pg.add_factor(FactorSpec("loop", (pose_key(0, n), pose_key(0, 1)), again, diagonal_information(0.001, 0.002)))
    pg.update()
    incremental = pg.error()
    assert incremental == pytest.approx(pg.optimize_batch().error_after, rel=1e-4)

def _circle(n: int, radius: float, z: float = 0.0) -> list[np.ndarray]:
    out = []
    for i in range(n):
        a = 2 * np.pi * i / n
        t = np.eye(4)
        t[:3, :3] = gtsam.Rot3.Yaw(a + np.pi / 2).matrix()
        t[:3, 3] = [radius * np.cos(a), radius * np.sin(a), z]
        out.append(t)
    return out


def _noisy_rel(a: np.ndarray, b: np.ndarray, rng: np.random.Generator, rot: float, trans: float) -> np.ndarray:
    z = np.linalg.inv(a) @ b
    xi = np.concatenate([rng.normal(0, rot, 3), rng.normal(0, trans, 3)])
    return z @ gtsam.Pose3.Expmap(xi).matrix()


def _two_agent_graph(kernel: RobustKernel, with_wrong: bool):
    rng = np.random.default_rng(7)
    truth = {0: _circle(60, 5.0), 1: _circle(60, 5.0, z=0.3)}
    pg = PoseGraph(kernel=kernel, kernel_width=3.0)
    so, st = 0.01, 0.02
    init = gtsam.Values()
    for agent, poses in truth.items():
        # Agent 1's odometry starts at identity in its own frame; the backend would move it into the global
        # frame with the transform of its first inter-agent loop, here taken from the truth.
        est = poses[0].copy()
        for i, p in enumerate(poses):
            if i:
                z = _noisy_rel(poses[i - 1], p, rng, so, st)
                est = est @ z
            pg.add_node(pose_key(agent, i), est)
            init.insert(pose_key(agent, i), gtsam.Pose3(est))
            if i:
                pg.add_factor(FactorSpec("odom", (pose_key(agent, i - 1), pose_key(agent, i)), z, diagonal_information(so, st)))
    pg.add_factor(FactorSpec("prior", (pose_key(0, 0),), truth[0][0], diagonal_information(1e-4, 1e-4)))
    # Agent 1 is tied in by good inter-agent loops; intra loops close both circles.
    good = [((0, 59), (0, 0)), ((1, 59), (1, 0)), ((0, 10), (1, 10)), ((0, 30), (1, 30)), ((0, 50), (1, 50))]
    # Wrong loops: far-apart places claimed to coincide.
    wrong = [((0, 5), (0, 35)), ((1, 15), (0, 45)), ((1, 20), (1, 50))]
    for (a, i), (b, j) in good:
        z = _noisy_rel(truth[a][i], truth[b][j], rng, 0.01, 0.02)
        pg.add_factor(FactorSpec("loop", (pose_key(a, i), pose_key(b, j)), z, diagonal_information(0.02, 0.05), robust=True))
    for (a, i), (b, j) in wrong if with_wrong else []:
        pg.add_factor(FactorSpec("loop", (pose_key(a, i), pose_key(b, j)), np.eye(4), diagonal_information(0.02, 0.05), robust=True))
    stats = pg.optimize_batch(init)
    est = pg.estimate()
    pos = {(a, i): est.atPose3(pose_key(a, i)).translation() for a in truth for i in range(60)}
    truth_err = max(np.linalg.norm(pos[a, i] - truth[a][i][:3, 3]) for a in truth for i in range(60))
    return pos, truth_err, stats, len(good), len(wrong)


@pytest.mark.parametrize("kernel", [RobustKernel.CAUCHY, RobustKernel.GNC])
def test_multi_agent_graph_survives_wrong_loops(kernel):
    clean, clean_err, _, _, _ = _two_agent_graph(RobustKernel.NONE, with_wrong=False)
    pos, err, stats, n_good, n_wrong = _two_agent_graph(kernel, with_wrong=True)
    # Tolerance: with 3 wrong loops (claiming jumps of up to 10 m on 5 m circles) every pose stays within
    # 5 cm of the outlier-free optimum, and the error against the truth grows by less than 5 cm.
    dev = max(np.linalg.norm(pos[k] - clean[k]) for k in clean)
    assert dev < 0.05, dev
    assert err < clean_err + 0.05
    assert stats.iterations > 0 and stats.converged
    if kernel == RobustKernel.GNC:
        w = stats.loop_weights
        assert len(w) == n_good + n_wrong
        assert sorted(w.values())[:n_wrong] == pytest.approx([0.0] * n_wrong, abs=1e-3)
        assert sorted(w.values())[n_wrong:] == pytest.approx([1.0] * n_good, abs=1e-3)


def test_without_kernel_wrong_loops_do_damage():
    # The control: same kind of wrong loop, plain Gaussian, bends the trajectory by far more.
    truth = _circle(40, 5.0)
    pg = PoseGraph(kernel=RobustKernel.NONE)
    for i, p in enumerate(truth):
        pg.add_node(pose_key(0, i), p)
        if i:
            pg.add_factor(
                FactorSpec(
                    "odom", (pose_key(0, i - 1), pose_key(0, i)), np.linalg.inv(truth[i - 1]) @ p, diagonal_information(0.01, 0.02)
                )
            )
    pg.add_factor(FactorSpec("prior", (pose_key(0, 0),), truth[0], diagonal_information(1e-4, 1e-4)))
    pg.add_factor(FactorSpec("loop", (pose_key(0, 5), pose_key(0, 25)), np.eye(4), diagonal_information(0.02, 0.05), robust=True))
    pg.optimize_batch()
    est = pg.estimate()
    worst = max(np.linalg.norm(est.atPose3(pose_key(0, i)).translation() - truth[i][:3, 3]) for i in range(40))
    assert worst > 1.0
