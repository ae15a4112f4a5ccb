"""Batch optimisation on GTSAM's sphere2500, and recovery of a multi-agent graph with wrong loops."""

import gtsam
import numpy as np
import pytest

from simulator.slam.backend_config import RobustKernel
from simulator.slam.pose_graph import FactorSpec, PoseGraph, pose_key, sigmas6

# Final error 0.5 * sum ||r||^2_Omega that LM reaches on sphere2500 (chained-odometry start, prior on
# node 0) when run to convergence (relative and absolute error tolerance 1e-10, 200 iterations) with
# GTSAM 4.3: 1132.99228. The test demands our batch step land within 0.01 % of it.
SPHERE2500_OPTIMUM = 1132.99228
SPHERE2500_REL_TOL = 1e-4


def _sphere2500_graph() -> tuple[PoseGraph, gtsam.Values, int]:
    graph, _ = gtsam.readG2o(gtsam.findExampleDataFile("sphere2500"), True)
    pg = PoseGraph(kernel=RobustKernel.NONE, batch_max_iterations=100, batch_relative_tol=1e-5)
    odo = {}
    edges = []
    for i in range(graph.size()):
        f = graph.at(i)
        a, b = f.keys()
        sig = tuple(float(s) for s in f.noiseModel().sigmas())
        edges.append((a, b, f.measured().matrix(), sig))
        if b == a + 1:
            odo[a] = f.measured()
    n = max(odo) + 2
    init = gtsam.Values()
    pose = gtsam.Pose3()
    for k in range(n):
        if k:
            pose = pose.compose(odo[k - 1])
        init.insert(k, pose)
        pg.add_node(k, pose)
    pg.add_factor(FactorSpec("prior", (0,), np.eye(4), sigmas6(1e-6, 1e-6)))
    for a, b, z, sig in edges:
        pg.add_factor(FactorSpec("odom" if b == a + 1 else "loop", (a, b), z, sig))
    return pg, init, n


def test_sphere2500_reaches_known_optimum():
    pg, init, n = _sphere2500_graph()
    stats = pg.optimize_batch(init)
    assert stats.nodes == n == 2500
    assert stats.error_before > 1e7
    assert stats.error_after == pytest.approx(SPHERE2500_OPTIMUM, rel=SPHERE2500_REL_TOL)
    # iSAM2 was restarted from the optimum: its estimate carries the same error.
    assert pg.error() == pytest.approx(stats.error_after, rel=1e-6)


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
                pg.add_factor(FactorSpec("odom", (pose_key(agent, i - 1), pose_key(agent, i)), z, sigmas6(so, st)))
    pg.add_factor(FactorSpec("prior", (pose_key(0, 0),), truth[0][0], sigmas6(1e-4, 1e-4)))
    # Agent 1 is tied in by good inter-agent loops; intra loops close both circles.
    good = [((0, 59), (0, 0)), ((1, 59), (1, 0)), ((0, 10), (1, 10)), ((0, 30), (1, 30)), ((0, 50), (1, 50))]
    # Wrong loops: far-apart places claimed to coincide.
    wrong = [((0, 5), (0, 35)), ((1, 15), (0, 45)), ((1, 20), (1, 50))]
    for (a, i), (b, j) in good:
        z = _noisy_rel(truth[a][i], truth[b][j], rng, 0.01, 0.02)
        pg.add_factor(FactorSpec("loop", (pose_key(a, i), pose_key(b, j)), z, sigmas6(0.02, 0.05), robust=True))
    for (a, i), (b, j) in wrong if with_wrong else []:
        pg.add_factor(FactorSpec("loop", (pose_key(a, i), pose_key(b, j)), np.eye(4), sigmas6(0.02, 0.05), robust=True))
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
                    "odom", (pose_key(0, i - 1), pose_key(0, i)), np.linalg.inv(truth[i - 1]) @ p, sigmas6(0.01, 0.02)
                )
            )
    pg.add_factor(FactorSpec("prior", (pose_key(0, 0),), truth[0], sigmas6(1e-4, 1e-4)))
    pg.add_factor(FactorSpec("loop", (pose_key(0, 5), pose_key(0, 25)), np.eye(4), sigmas6(0.02, 0.05), robust=True))
    pg.optimize_batch()
    est = pg.estimate()
    worst = max(np.linalg.norm(est.atPose3(pose_key(0, i)).translation() - truth[i][:3, 3]) for i in range(40))
    assert worst > 1.0
