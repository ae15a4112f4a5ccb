"""Pose graph of eq. 4 on GTSAM Pose3 (or Pose2): priors, odometry and loop between-factors, iSAM2 and batch LM.

Each factor is kept as a `FactorSpec` (kind, keys, measurement, information matrix, robust flag) so the
graph can be re-expressed when an agent's frame is anchored (its priors change), and so the batch step can
swap the robust kernel for graduated non-convexity. Between-factor error is r = Log(Z_ij^-1 T_i^-1 T_j),
weighted by the factor's full information matrix Omega_ij (a `noiseModel.Gaussian`, not only its
diagonal): 0.5 r^T Omega r. Tangent order is GTSAM's: rotation then translation for Pose3, (x, y, theta)
for Pose2.

`update()` hands iSAM2 only the factors and values added since the last call. `optimize_batch()` runs
Levenberg-Marquardt (or GNC-TLS) over the whole graph from the current estimate and keeps the optimum as
the estimate; iSAM2 is rebuilt from the optimum only when the caller continues incrementally (the next
`update()` with new factors or values), so a batch that ends a run or is followed by another batch does
not pay for a rebuild.
"""

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import gtsam
import numpy as np

from simulator.slam.backend_config import RobustKernel

logger = logging.getLogger(__name__)


def pose_key(agent_id: int, seq: int) -> int:
    """GTSAM key of agent `agent_id`'s keyframe `seq` (agent in the high 24 bits, seq in the low 40)."""
    if not (0 <= agent_id < 1 << 24 and 0 <= seq < 1 << 40):
        raise ValueError(f"agent_id {agent_id} / seq {seq} out of key range")
    return (agent_id << 40) | seq


def key_agent_seq(key: int) -> tuple[int, int]:
    return key >> 40, key & ((1 << 40) - 1)


def to_pose3(matrix: np.ndarray) -> gtsam.Pose3:
    return gtsam.Pose3(np.asarray(matrix, dtype=np.float64))


def to_pose2(matrix: np.ndarray) -> gtsam.Pose2:
    m = np.asarray(matrix, dtype=np.float64)
    return gtsam.Pose2(float(m[0, 2]), float(m[1, 2]), math.atan2(m[1, 0], m[0, 0]))


class FactorKind(StrEnum):
    PRIOR = "prior"  # unary: the pose itself
    ODOM = "odom"  # between consecutive keyframes of one tracking segment
    LOOP = "loop"  # between a loop candidate and its query (robust)


@dataclass(frozen=True, eq=False)
class FactorSpec:
    kind: FactorKind
    keys: tuple[int, ...]
    measured: np.ndarray  # homogeneous (4x4 or 3x3): prior pose, or Z_ij = T_i^-1 T_j
    information: np.ndarray  # (6, 6) or (3, 3) symmetric positive definite, GTSAM tangent order
    robust: bool = False
    tag: str = ""

    def __post_init__(self) -> None:
        """Shapes only; `PoseGraph.add_factors` checks the information is symmetric positive definite."""
        object.__setattr__(self, "kind", FactorKind(self.kind))
        shape, info_shape = np.shape(self.measured), np.shape(self.information)
        if shape not in ((4, 4), (3, 3)):
            raise ValueError(f"{self.kind} factor: measurement of shape {shape}, not 4x4 or 3x3")
        n = 6 if shape == (4, 4) else 3
        if info_shape != (n, n):
            raise ValueError(f"{self.kind} factor: information of shape {info_shape}, expected ({n}, {n})")


def _symmetric_positive_definite(m: np.ndarray) -> np.ndarray:
    """(N,) bool over stacked square matrices (one Cholesky of the whole stack when all pass)."""
    scale = np.abs(m).max(axis=(1, 2))
    symmetric = np.abs(m - m.transpose(0, 2, 1)).max(axis=(1, 2)) <= 1e-9 * scale
    try:
        np.linalg.cholesky(m)
        return symmetric
    except np.linalg.LinAlgError:
        return symmetric & np.array([bool(np.all(np.linalg.eigvalsh(x) > 0)) for x in m])


def sigmas_information(sigmas: Sequence[float]) -> np.ndarray:
    """Diagonal information diag(sigma)^-2 of independent standard deviations (GTSAM tangent order)."""
    s = np.asarray(sigmas, dtype=np.float64)
    return np.diag(1.0 / (s * s))


def diagonal_information(rot_rad: float, trans_m: float) -> np.ndarray:
    """6x6 information of a Pose3 factor with isotropic rotation and translation standard deviations."""
    return sigmas_information((rot_rad,) * 3 + (trans_m,) * 3)


@dataclass(frozen=True)
class _Space:
    """What differs between a Pose3 and a Pose2 graph."""

    tangent_dim: int
    to_pose: Callable[[np.ndarray], Any]
    at: Callable[[gtsam.Values, int], Any]
    prior: Callable[..., gtsam.NonlinearFactor]
    between: Callable[..., gtsam.NonlinearFactor]


_SPACES = {
    3: _Space(6, to_pose3, gtsam.Values.atPose3, gtsam.PriorFactorPose3, gtsam.BetweenFactorPose3),
    2: _Space(3, to_pose2, gtsam.Values.atPose2, gtsam.PriorFactorPose2, gtsam.BetweenFactorPose2),
}


@dataclass
class UpdateStats:
    new_factors: int  # factors added since the last step
    new_values: int
    variables_reeliminated: int  # iSAM2's work: after a batch, every variable (the rebuild)
    variables_relinearized: int
    rebuilt: bool = False  # iSAM2 was rebuilt from a batch optimum (all factors and values handed over)


@dataclass
class BatchStats:
    """Work and outcome of one batch optimisation (the cost model prices nodes, factors, iterations)."""

    nodes: int
    factors: int
    iterations: int  # LM iterations; for GNC the LM iterations of all its stages together
    converged: bool  # LM: stopped by its tolerances before the cap; GNC: every loop weight ended at 0 or 1
    error_before: float  # 0.5 * sum of squared whitened residuals (GTSAM's graph error)
    error_after: float
    loop_weights: dict[int, float] = field(default_factory=dict)  # GNC weight per loop-factor spec index

    @property
    def chi2(self) -> float:
        """Sum of squared whitened residuals at the optimum (2 x GTSAM's graph error)."""
        return 2.0 * self.error_after


GNC_WEIGHT_TOL = 1e-4  # GTSAM's GncParams weightsTol: a weight this close to 0 or 1 has converged


class PoseGraph:
    def __init__(
        self,
        kernel: RobustKernel = RobustKernel.CAUCHY,
        kernel_width: float = 3.0,
        relinearize_threshold: float = 0.1,
        batch_max_iterations: int = 100,
        batch_relative_tol: float = 1e-5,
        gnc_inlier_probability: float = 0.99,
        dim: int = 3,
    ) -> None:
        if dim not in _SPACES:
            raise ValueError(f"pose graph dimension {dim}, not 2 or 3")
        self.dim = dim
        self._space = _SPACES[dim]
        self.kernel = kernel
        self.kernel_width = kernel_width
        self.relinearize_threshold = relinearize_threshold
        self.batch_max_iterations = batch_max_iterations
        self.batch_relative_tol = batch_relative_tol
        self.gnc_inlier_probability = gnc_inlier_probability
        self.specs: list[FactorSpec | None] = []  # None = removed
        self._gaussian: list[gtsam.noiseModel.Base] = []  # per spec: its Gaussian noise model (built once)
        # Each spec's GTSAM factor, built once per (spec index, robust allowed): a batch re-expresses the
        # whole graph, and rebuilding ~1e6 factor objects over a run cost more than their solves' setup.
        self._built: dict[tuple[int, bool], gtsam.NonlinearFactor] = {}
        # Per robust_allowed: the live factors in spec order and the number of specs they cover (appended
        # as specs are added; dropped when a factor is removed, so the order is always spec order).
        self._whole: dict[bool, tuple[gtsam.NonlinearFactorGraph, list[int], int]] = {}
        self._isam_index: dict[int, int] = {}  # spec index -> iSAM2 factor index
        self._pending_specs: list[int] = []
        self._removed: list[int] = []  # iSAM2 factor indices to drop at the next update
        self._pending_values = gtsam.Values()
        self._initial: dict[int, Any] = {}
        self._isam = self._new_isam()
        self._isam_stale = False  # a batch optimum replaced the estimate; rebuild iSAM2 before the next step
        self._estimate: gtsam.Values | None = gtsam.Values()

    def _new_isam(self) -> gtsam.ISAM2:
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(self.relinearize_threshold)
        params.relinearizeSkip = 1
        # QR, not Cholesky: with full PnP information a tight loop (1e7-1e8) on a long, loosely tied chain
        # gives a valid Hessian of condition ~5e11, on which iSAM2's Cholesky throws "indeterminate
        # linear system"; QR (condition not squared) solves it, for ~20 % more time per update.
        params.setFactorization("QR")
        return gtsam.ISAM2(params)

    # ------------------------------------------------------------------------------ building
    @property
    def tangent_dim(self) -> int:
        """Degrees of freedom of one pose (6 for Pose3, 3 for Pose2)."""
        return self._space.tangent_dim

    @property
    def n_nodes(self) -> int:
        return len(self._initial)

    @property
    def n_factors(self) -> int:
        return sum(s is not None for s in self.specs)

    def add_node(self, key: int, initial: Any) -> None:
        """A node at `initial` (homogeneous matrix, or a gtsam Pose of the graph's dimension)."""
        if key in self._initial:
            raise ValueError(f"node {key_agent_seq(key)} already in the graph")
        pose = self._space.to_pose(initial) if isinstance(initial, np.ndarray) else initial
        self._initial[key] = pose
        self._pending_values.insert(key, pose)

    def add_factor(self, spec: FactorSpec) -> int:
        return self.add_factors([spec])[0]

    def add_factors(self, specs: Sequence[FactorSpec]) -> list[int]:
        """Append factors (all checked before any is added); returns their spec indices."""
        n = self._space.tangent_dim
        for spec in specs:
            for k in spec.keys:
                if k not in self._initial:
                    raise ValueError(f"factor {spec.kind} refers to unknown node {key_agent_seq(k)}")
            if spec.information.shape[0] != n:
                raise ValueError(f"{spec.kind} factor of a {spec.information.shape[0]}-dof pose in a {self.dim}D graph")
        if not specs:
            return []
        ok = _symmetric_positive_definite(np.array([s.information for s in specs], dtype=np.float64))
        if not ok.all():
            bad = specs[int(np.flatnonzero(~ok)[0])]
            raise ValueError(
                f"{bad.kind} factor on {[key_agent_seq(k) for k in bad.keys]}: information matrix is not "
                "symmetric positive definite"
            )
        first = len(self.specs)
        for spec in specs:
            self.specs.append(spec)
            self._gaussian.append(gtsam.noiseModel.Gaussian.Information(np.asarray(spec.information, np.float64)))
        indices = list(range(first, len(self.specs)))
        self._pending_specs += indices
        return indices

    def remove_factors(self, indices: list[int]) -> None:
        """Drop factors (takes effect in iSAM2 at the next `update` or batch restart)."""
        for i in indices:
            self.specs[i] = None
            self._built.pop((i, True), None)
            self._built.pop((i, False), None)
        if indices:
            self._whole = {}
        self._removed += [self._isam_index.pop(i) for i in indices if i in self._isam_index]

    def _noise(self, index: int, robust_allowed: bool) -> gtsam.noiseModel.Base:
        spec = self.specs[index]
        base = self._gaussian[index]
        if spec is None or not (spec.robust and robust_allowed) or self.kernel == RobustKernel.NONE:
            return base
        m: gtsam.noiseModel.mEstimator.Base
        if self.kernel == RobustKernel.HUBER:
            m = gtsam.noiseModel.mEstimator.Huber.Create(self.kernel_width)
        else:  # CAUCHY, and GNC's incremental stand-in
            m = gtsam.noiseModel.mEstimator.Cauchy.Create(self.kernel_width)
        return gtsam.noiseModel.Robust.Create(m, base)

    def _factor(self, index: int, robust_allowed: bool = True) -> gtsam.NonlinearFactor:
        """The spec's GTSAM factor (built at the first call; GTSAM factors are immutable, so one object
        serves iSAM2 and every batch graph)."""
        built = self._built.get((index, robust_allowed))
        if built is not None:
            return built
        spec = self.specs[index]
        assert spec is not None
        noise = self._noise(index, robust_allowed)
        measured = self._space.to_pose(spec.measured)
        if spec.kind == FactorKind.PRIOR:
            built = self._space.prior(spec.keys[0], measured, noise)
        else:
            built = self._space.between(spec.keys[0], spec.keys[1], measured, noise)
        self._built[(index, robust_allowed)] = built
        return built

    # ------------------------------------------------------------------------------ solving
    def update(self) -> UpdateStats:
        """One iSAM2 step with only the new factors and values (after a batch: a rebuild from its optimum)."""
        if self._isam_stale:
            return self._rebuild()
        graph = gtsam.NonlinearFactorGraph()
        live = [i for i in self._pending_specs if self.specs[i] is not None]
        for i in live:
            graph.add(self._factor(i))
        removed = self._removed
        n_values = self._pending_values.size()
        result = self._isam.update(graph, self._pending_values, removed)
        for i, fi in zip(live, result.getNewFactorsIndices(), strict=True):
            self._isam_index[i] = int(fi)
        self._pending_specs = []
        self._pending_values = gtsam.Values()
        self._removed = []
        self._estimate = None
        return UpdateStats(
            len(live), n_values, int(result.getVariablesReeliminated()), int(result.getVariablesRelinearized())
        )

    def _rebuild(self) -> UpdateStats:
        """A fresh iSAM2 from the batch optimum (plus nodes added since), with every live factor."""
        assert self._estimate is not None
        new_factors = sum(self.specs[i] is not None for i in self._pending_specs)
        new_values = self._pending_values.size()
        values = gtsam.Values(self._estimate)
        values.insert(self._pending_values)
        self._isam = self._new_isam()
        self._isam_index = {}
        self._removed = []
        self._pending_specs = [i for i, s in enumerate(self.specs) if s is not None]
        self._pending_values = values
        self._isam_stale = False
        stats = self.update()
        # The work is iSAM2's (every variable eliminated); the counts of new factors and values are the
        # caller's additions since the batch.
        stats.new_factors, stats.new_values, stats.rebuilt = new_factors, new_values, True
        return stats

    def estimate(self) -> gtsam.Values:
        if self._pending_specs or self._pending_values.size():
            self.update()
        if self._estimate is None:
            self._estimate = self._isam.calculateEstimate()
        return self._estimate

    def current_values(self) -> gtsam.Values:
        """The estimate without first handing iSAM2 the pending factors (new nodes at their initial value)."""
        if self._estimate is None:
            self._estimate = self._isam.calculateEstimate()
        out = gtsam.Values(self._estimate)
        pending_keys = self._pending_values.keys()
        for key in pending_keys:
            if not out.exists(key):
                out.insert(key, self._space.at(self._pending_values, key))
        return out

    def pose(self, key: int) -> np.ndarray:
        """Current estimate of one node (homogeneous matrix); cheap (no full back-substitution)."""
        if self._estimate is not None and self._estimate.exists(key):
            return self._space.at(self._estimate, key).matrix()
        if self._pending_values.exists(key):
            return self._space.at(self._pending_values, key).matrix()
        assert not self._isam_stale
        if self.dim == 2:
            return self._isam.calculateEstimatePose2(key).matrix()
        return self._isam.calculateEstimatePose3(key).matrix()

    def full_graph(self, robust_allowed: bool = True) -> tuple[gtsam.NonlinearFactorGraph, list[int]]:
        """Every live factor in spec order (a new graph, the caller's to change) and their spec indices."""
        graph, order, covered = self._whole.get(robust_allowed) or (gtsam.NonlinearFactorGraph(), [], 0)
        for i in range(covered, len(self.specs)):
            if self.specs[i] is not None:
                graph.add(self._factor(i, robust_allowed))
                order.append(i)
        self._whole[robust_allowed] = (graph, order, len(self.specs))
        copy = gtsam.NonlinearFactorGraph()
        copy.push_back(graph)
        return copy, list(order)

    def _lm_params(self, iteration_errors: list[float]) -> gtsam.LevenbergMarquardtParams:
        lm = gtsam.LevenbergMarquardtParams()
        lm.setMaxIterations(self.batch_max_iterations)
        lm.setRelativeErrorTol(self.batch_relative_tol)
        lm.iterationHook = lambda _it, _before, after: iteration_errors.append(float(after))
        return lm

    def optimize_batch(self, initial: gtsam.Values | None = None) -> BatchStats:
        """LM (or GNC-TLS) over the whole graph; the optimum becomes the estimate (iSAM2 rebuilt lazily)."""
        values = initial if initial is not None else self.current_values()
        use_gnc = self.kernel == RobustKernel.GNC
        graph, order = self.full_graph(robust_allowed=not use_gnc)
        errors: list[float] = []  # graph error after each LM iteration, of every LM run
        lm = self._lm_params(errors)
        before = graph.error(values)
        weights: dict[int, float] = {}
        if use_gnc:
            params = gtsam.GncLMParams(lm)
            params.setLossType(gtsam.GncLossType.TLS)
            known = [pos for pos, i in enumerate(order) if self.specs[i].kind != FactorKind.LOOP]  # type: ignore[union-attr]
            params.setKnownInliers(known)
            # GTSAM's GNC sets its first mu from the residuals at the values it is given and starts every
            # stage from them: from the plain optimum (as in the GNC paper), not from a raw initial guess,
            # whose huge residuals (M3500's odometry chain) make it reject loops that fit at the optimum.
            values = gtsam.LevenbergMarquardtOptimizer(graph, values, lm).optimize()
            gnc = gtsam.GncLMOptimizer(graph, values, params)
            # A loop is an inlier while its chi² is below the chi² quantile of its own dimension (3 or 6):
            # one fixed cost bound for all (3.0, chi² 6) rejected 42 % of exact 6-dof loops.
            gnc.setInlierCostThresholdsAtProbability(self.gnc_inlier_probability)
            result = gnc.optimize()
            w = gnc.getWeights()
            weights = {i: float(w[pos]) for pos, i in enumerate(order) if self.specs[i].kind == FactorKind.LOOP}  # type: ignore[union-attr]
            iterations = len(errors)
            converged = all(min(v, 1.0 - v) < GNC_WEIGHT_TOL for v in weights.values())
        else:
            opt = gtsam.LevenbergMarquardtOptimizer(graph, values, lm)
            result = opt.optimize()
            iterations = int(opt.iterations())
            converged = iterations < self.batch_max_iterations
        after = graph.error(result)
        self._adopt(result)
        logger.debug("batch: error %.4g -> %.4g over %d nodes, %d iterations", before, after, result.size(), iterations)
        return BatchStats(int(result.size()), len(order), iterations, converged, float(before), float(after), weights)

    def _adopt(self, values: gtsam.Values) -> None:
        """Make a batch optimum the estimate; every live factor goes to iSAM2 again at its rebuild."""
        self._estimate = values
        self._isam_stale = True
        self._isam_index = {}
        self._pending_specs = []
        self._pending_values = gtsam.Values()
        self._removed = []

    def transformed_estimate(self, keys: list[int], transform: np.ndarray) -> gtsam.Values:
        """The current estimate with `keys` moved rigidly by `transform` (homogeneous, left-multiplied)."""
        est = self.current_values()
        out = gtsam.Values()
        t = self._space.to_pose(transform)
        moved = set(keys)
        all_keys = est.keys()
        for key in all_keys:
            p = self._space.at(est, key)
            out.insert(key, t.compose(p) if key in moved else p)
        return out

    def factor_chi2(self, indices: Sequence[int]) -> list[float]:
        """Each factor's r^T Omega r at the current estimate (new nodes at their initial value), with its
        own Gaussian information (no robust kernel)."""
        values = self.current_values()
        return [2.0 * float(self._factor(i, robust_allowed=False).error(values)) for i in indices]

    def error(self) -> float:
        graph, _ = self.full_graph()
        return float(graph.error(self.estimate()))

    def nbytes(self) -> int:
        """Approximate memory of the graph: specs (measurement, information, noise model, header) and the
        iSAM2 Bayes tree (after a batch: the tree its rebuild will hold)."""
        n = self._space.tangent_dim
        per_spec = (n // 2 + 1) ** 2 * 8 + 3 * n * n * 8 + 64  # measurement; information, its R and R^-1 (noise)
        per_node = n * 8 + 12 * 8  # value and its linearisation point
        n_tree = self.n_factors if self._isam_stale else int(self._isam.getFactorsUnsafe().size())
        return self.n_factors * per_spec + self.n_nodes * per_node + n_tree * (n * n * 8 * 2)
