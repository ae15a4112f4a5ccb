"""The pose graph builds each factor's GTSAM object once and keeps the whole graph in spec order between
batches; the reused graph must be the graph a fresh build gives (same factors, same order, same optimum)."""

import gtsam
import numpy as np
import pytest

from simulator.slam.backend_config import RobustKernel
from simulator.slam.pose_graph import FactorKind, FactorSpec, PoseGraph, diagonal_information


def _step(x_m: float, yaw_rad: float = 0.0) -> np.ndarray:
    t = np.eye(4)
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    t[:2, :2] = [[c, -s], [s, c]]
    t[0, 3] = x_m
    return t


def _specs(n: int, rng: np.random.Generator) -> list[FactorSpec]:
    """A prior, a noisy odometry chain of n nodes and three loops (one of them wrong by 1 m)."""
    odom = diagonal_information(0.01, 0.02)
    specs = [FactorSpec(FactorKind.PRIOR, (0,), np.eye(4), diagonal_information(1e-4, 1e-4))]
    for i in range(1, n):
        z = _step(1.0 + 0.05 * rng.standard_normal(), 0.3 + 0.02 * rng.standard_normal())
        specs.append(FactorSpec(FactorKind.ODOM, (i - 1, i), z, odom))
    loop = diagonal_information(0.02, 0.05)
    for a, b, x in ((0, n - 1, 0.0), (2, n - 3, 0.0), (1, n - 2, 1.0)):
        specs.append(FactorSpec(FactorKind.LOOP, (a, b), _step(x), loop, robust=True))
    return specs


def _graph(specs: list[FactorSpec], n: int, kernel: RobustKernel = RobustKernel.CAUCHY) -> PoseGraph:
    """n nodes along an ideal chain, then the given factors."""
    pg = PoseGraph(kernel=kernel)
    pose = np.eye(4)
    for i in range(n):
        pg.add_node(i, pose)
        pose = pose @ _step(1.0, 0.3)
    pg.add_factors(specs)
    return pg


def _same_graph(a: gtsam.NonlinearFactorGraph, b: gtsam.NonlinearFactorGraph, values: gtsam.Values) -> None:
    assert a.size() == b.size()
    for i in range(a.size()):
        assert list(a.at(i).keys()) == list(b.at(i).keys())
        assert a.at(i).error(values) == b.at(i).error(values)


def test_the_kept_graph_is_the_fresh_graph_after_additions_and_removals():
    rng = np.random.default_rng(3)
    specs = _specs(30, rng)
    kept = _graph(specs[:20], 30)  # the first 20 factors, then the rest added after a batch
    kept.optimize_batch()
    graph, order = kept.full_graph()
    graph.add(gtsam.PriorFactorPose3(5, gtsam.Pose3(), gtsam.noiseModel.Unit.Create(6)))  # the caller's copy
    kept.add_factors(specs[20:])
    kept.remove_factors([3, 25])
    fresh = _graph(specs, 30)
    fresh.remove_factors([3, 25])
    values = fresh.current_values()
    for robust in (True, False):
        g_kept, o_kept = kept.full_graph(robust_allowed=robust)
        g_fresh, o_fresh = fresh.full_graph(robust_allowed=robust)
        assert o_kept == o_fresh and 3 not in o_kept and 25 not in o_kept and len(o_kept) == len(specs) - 2
        _same_graph(g_kept, g_fresh, values)
    # the robust and the plain versions of a loop differ (its Cauchy kernel), the odometry's do not
    loop = o_kept.index(len(specs) - 1)
    assert kept.full_graph(True)[0].at(loop).error(values) < kept.full_graph(False)[0].at(loop).error(values)


@pytest.mark.parametrize("kernel", [RobustKernel.CAUCHY, RobustKernel.GNC])
def test_repeated_batches_match_a_graph_built_afresh_each_time(kernel):
    """Batch, add, batch ...: the kept factors give bit for bit the optimum of a graph built from scratch."""
    rng = np.random.default_rng(5)
    specs = _specs(25, rng)
    kept = _graph(specs[:10], 25, kernel)
    for end in (10, 18, len(specs)):
        if end > 10:
            kept.add_factors(specs[len(kept.specs):end])
        start = kept.current_values()
        fresh = _graph(specs[:end], 25, kernel)
        stats_kept = kept.optimize_batch(gtsam.Values(start))
        stats_fresh = fresh.optimize_batch(gtsam.Values(start))
        assert stats_kept == stats_fresh
        assert kept.estimate().equals(fresh.estimate(), 0.0)


def test_factor_chi2_is_the_whitened_squared_residual_at_the_current_estimate():
    pg = PoseGraph()
    pg.add_node(0, np.eye(4))
    pg.add_node(1, _step(1.0))
    sigma_m = 0.05
    prior = pg.add_factor(FactorSpec(FactorKind.PRIOR, (0,), np.eye(4), diagonal_information(1e-4, 1e-4)))
    loop = pg.add_factor(
        FactorSpec(FactorKind.LOOP, (0, 1), _step(1.1), diagonal_information(0.02, sigma_m), robust=True)
    )
    # node 1 is 0.1 m short of the loop's measurement along x: chi² = (0.1 / 0.05)^2, not the Cauchy loss
    chi2_prior, chi2_loop = pg.factor_chi2([prior, loop])
    assert chi2_prior == 0.0
    assert chi2_loop == pytest.approx((0.1 / sigma_m) ** 2, rel=1e-9)
