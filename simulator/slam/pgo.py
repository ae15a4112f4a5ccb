"""Batch optimisation of a g2o pose graph with the project's `PoseGraph` (what `slamsim pgo` runs).

The graph: every node at its initial pose (`G2oGraph.initial_poses`: the file's VERTEX line, else chained
from the edges), one between-factor per edge with the edge's full information, and a prior of variance
1e-8 on the lowest-numbered node at its initial pose (the gauge; it adds ~0 to chi² at the optimum).
Edges between consecutive ids (|i - j| = 1) are odometry; all others are loops, the only factors a
robust kernel applies to (GNC treats odometry as known inliers). chi² = 2 x GTSAM's graph error.
"""

import math
import time
from dataclasses import dataclass

import numpy as np

from simulator.errors import DataError
from simulator.slam.backend_config import RobustKernel
from simulator.slam.g2o_io import G2oGraph
from simulator.slam.pose_graph import BatchStats, FactorKind, FactorSpec, PoseGraph

PRIOR_VARIANCE = 1e-8  # of the gauge prior on the first node, every tangent coordinate


@dataclass(frozen=True)
class PgoSettings:
    kernel: RobustKernel = RobustKernel.NONE
    kernel_width: float = 3.0  # whitened units
    max_iterations: int = 100
    relative_tol: float = 1e-5  # LM stops when the error decreases by less than this fraction


@dataclass
class PgoResult:
    stats: BatchStats  # of the optimised objective (robust if a kernel was asked for)
    chi2_initial: float  # plain Gaussian chi² (no kernel) at the initial poses
    chi2: float  # ... and at the optimum
    poses: dict[int, np.ndarray]  # optimised, homogeneous
    build_s: float  # wall time to build the factor graph
    optimize_s: float  # wall time of the batch optimisation


def build_pose_graph(graph: G2oGraph, settings: PgoSettings = PgoSettings()) -> PoseGraph:
    """The g2o graph as a `PoseGraph` (nodes at their initial poses, prior on the first node)."""
    pg = PoseGraph(
        kernel=settings.kernel,
        kernel_width=settings.kernel_width,
        batch_max_iterations=settings.max_iterations,
        batch_relative_tol=settings.relative_tol,
        dim=graph.dim,
    )
    poses = graph.initial_poses()
    for key in sorted(poses):
        pg.add_node(key, poses[key])
    first = min(poses)
    n = 3 if graph.dim == 2 else 6
    pg.add_factor(FactorSpec(FactorKind.PRIOR, (first,), poses[first], np.eye(n) / PRIOR_VARIANCE))
    specs = []
    for e in graph.edges:
        odom = abs(e.i - e.j) == 1
        kind = FactorKind.ODOM if odom else FactorKind.LOOP
        specs.append(FactorSpec(kind, (e.i, e.j), e.measured, e.information, robust=not odom))
    pg.add_factors(specs)
    return pg


def optimize_g2o(graph: G2oGraph, settings: PgoSettings = PgoSettings()) -> PgoResult:
    """Levenberg-Marquardt (GNC with `kernel=gnc`) from the initial poses to convergence."""
    t0 = time.perf_counter()
    pg = build_pose_graph(graph, settings)
    t1 = time.perf_counter()
    initial = pg.current_values()
    plain, _ = pg.full_graph(robust_allowed=False)
    chi2_initial = 2.0 * plain.error(initial)
    if not math.isfinite(chi2_initial):
        raise DataError(f"{graph.source}: chi² at the initial poses is {chi2_initial} (poses or information too large)")
    try:
        stats = pg.optimize_batch(initial)
    except RuntimeError as exc:  # GTSAM's IndeterminantLinearSystemException and the like
        first = next((line for line in str(exc).splitlines() if line.strip()), type(exc).__name__)
        raise DataError(f"{graph.source}: GTSAM could not optimise the graph: {first.strip()}") from None
    t2 = time.perf_counter()
    chi2 = 2.0 * plain.error(pg.estimate())
    if not math.isfinite(chi2):
        raise DataError(f"{graph.source}: the optimisation diverged (chi² {chi2})")
    poses = {key: pg.pose(key) for key in graph.nodes}
    return PgoResult(stats, float(chi2_initial), float(chi2), poses, t1 - t0, t2 - t1)
