"""GNC-TLS in the batch optimisation: the inlier bound is a chi² quantile of each loop's dimension, and GNC
starts from the plain optimum, so loops whose noise matches their information are kept."""

import gtsam
import numpy as np
import pytest

from simulator.slam.backend_config import RobustKernel
from simulator.slam.pose_graph import FactorKind, FactorSpec, PoseGraph

N_NODES = 40
LOOP_STRIDE = 7  # every node i has a loop to i + 7 (mod N): 40 loops


def _correlated_information(rng: np.random.Generator, rot_sigma: float, trans_sigma: float) -> np.ndarray:
    """A random SPD 6x6 information whose marginal sigmas are about (rot, rot, rot, trans, trans, trans)."""
    q, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    scale = np.diag([rot_sigma] * 3 + [trans_sigma] * 3)
    cov = scale @ (q @ np.diag(rng.uniform(0.3, 1.5, 6)) @ q.T) @ scale
    return np.linalg.inv(cov)


def _measure(a: np.ndarray, b: np.ndarray, information: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """a^-1 b perturbed by a tangent error drawn from the information's own covariance."""
    xi = rng.multivariate_normal(np.zeros(6), np.linalg.inv(information))
    return np.linalg.inv(a) @ b @ gtsam.Pose3.Expmap(xi).matrix()


def _graph(kernel: RobustKernel, initial_yaw_drift_rad: float, **kw) -> tuple[PoseGraph, gtsam.Values]:
    rng = np.random.default_rng(11)
    truth = []
    for i in range(N_NODES):
        a = 2 * np.pi * i / N_NODES
        t = np.eye(4)
        t[:3, :3] = gtsam.Rot3.Yaw(a + np.pi / 2).matrix()
        t[:3, 3] = [4.0 * np.cos(a), 4.0 * np.sin(a), 0.1 * np.sin(3 * a)]
        truth.append(t)
    pg = PoseGraph(kernel=kernel, **kw)
    values = gtsam.Values()
    est = truth[0]
    drift = gtsam.Pose3(gtsam.Rot3.Yaw(initial_yaw_drift_rad), np.zeros(3)).matrix()
    for i, pose in enumerate(truth):
        if i:
            info = _correlated_information(rng, 0.01, 0.02)
            z = _measure(truth[i - 1], pose, info, rng)
            est = est @ z @ drift  # the initial guess: the chained odometry, bent by a yaw drift per step
            pg.add_node(i, est)
            pg.add_factor(FactorSpec(FactorKind.ODOM, (i - 1, i), z, info))
        else:
            pg.add_node(0, est)
            pg.add_factor(FactorSpec(FactorKind.PRIOR, (0,), truth[0], np.eye(6) * 1e8))
        values.insert(i, gtsam.Pose3(est))
    for i in range(N_NODES):
        j = (i + LOOP_STRIDE) % N_NODES
        info = _correlated_information(rng, 0.005, 0.01)
        pg.add_factor(FactorSpec(FactorKind.LOOP, (i, j), _measure(truth[i], truth[j], info, rng), info, robust=True))
    return pg, values


def _chi2(pg: PoseGraph) -> float:
    plain, _ = pg.full_graph(robust_allowed=False)
    return 2.0 * plain.error(pg.estimate())


@pytest.mark.parametrize("yaw_drift_rad", [0.0, 0.3])
def test_gnc_keeps_loops_whose_noise_matches_their_information(yaw_drift_rad):
    # Every loop's error is drawn from its own (correlated, 6-dof) covariance: at the 0.99 quantile GNC
    # should reject about none of the 40, and then land on the plain least-squares optimum. A fixed cost
    # bound of 3.0 (chi² 6) rejected 6 of them here (42 % of exact 6-dof loops exceed it). From the drifted
    # initial guess (0.3 rad per step), where plain LM still finds the optimum, GNC started at the guess
    # itself took its first mu from residuals the optimum does not have and rejected all 40.
    plain, values = _graph(RobustKernel.NONE, yaw_drift_rad)
    plain.optimize_batch(values)
    dof = 6 * N_NODES  # 6 per loop (one per node) beyond the spanning tree of odometry
    assert _chi2(plain) < 2 * dof  # the precondition: plain LM reaches the optimum (249.8) from this guess
    gnc, values = _graph(RobustKernel.GNC, yaw_drift_rad)
    stats = gnc.optimize_batch(values)
    weights = stats.loop_weights
    assert len(weights) == N_NODES
    rejected = sum(w < 0.5 for w in weights.values())
    assert rejected <= 1, sorted(weights.values())[:5]
    assert stats.converged
    if rejected == 0:
        assert _chi2(gnc) == pytest.approx(_chi2(plain), rel=1e-6)


def test_gnc_inlier_probability_sets_a_chi2_quantile_per_dimension():
    # The control: the same loops with a bound at the 0.5 quantile; about half of the loops' chi² exceed
    # their median, so GNC must reject many (the bound is live, not a constant that never bites).
    gnc, values = _graph(RobustKernel.GNC, 0.0, gnc_inlier_probability=0.5)
    stats = gnc.optimize_batch(values)
    rejected = sum(w < 0.5 for w in stats.loop_weights.values())
    assert 5 <= rejected <= 30
