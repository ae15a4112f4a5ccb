"""Pose graph of eq. 4 on GTSAM Pose3: priors, odometry and loop between-factors, iSAM2 and batch LM.

Each factor is kept as a `FactorSpec` (kind, keys, measurement, sigmas, robust flag) so the graph can be
re-expressed when an agent's frame is anchored (its priors change), and so the batch step can swap the
robust kernel for graduated non-convexity. Between-factor error is Log(Z_ij^-1 T_i^-1 T_j) weighted by
Omega_ij = diag(sigma)^-2 (GTSAM orders rotation before translation).

`update()` hands iSAM2 only the factors and values added since the last call. `optimize_batch()` runs
Levenberg-Marquardt (or GNC-TLS) over the whole graph from the current estimate, then restarts iSAM2
from the optimum so later incremental updates continue from it.
"""

import logging
from dataclasses import dataclass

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


@dataclass(frozen=True)
class FactorSpec:
    kind: str  # "prior" | "odom" | "loop"
    keys: tuple[int, ...]
    measured: np.ndarray  # 4x4: prior pose, or Z_ij = T_i^-1 T_j
    sigmas: tuple[float, ...] = ()  # 6 standard deviations, rotation (rad) then translation (m) ...
    robust: bool = False
    tag: str = ""
    information: np.ndarray | None = None  # ... or a full (6, 6) information matrix, GTSAM tangent order


def sigmas6(rot_rad: float, trans_m: float) -> tuple[float, ...]:
    return (rot_rad,) * 3 + (trans_m,) * 3


@dataclass
class UpdateStats:
    new_factors: int
    new_values: int
    variables_reeliminated: int
    variables_relinearized: int


@dataclass
class BatchStats:
    iterations: int
    error_before: float
    error_after: float
    nodes: int
    factors: int
    loop_weights: dict[int, float]  # GNC weight per loop-factor spec index (empty without GNC)


class PoseGraph:
    def __init__(
        self,
        kernel: RobustKernel = RobustKernel.CAUCHY,
        kernel_width: float = 3.0,
        relinearize_threshold: float = 0.1,
        batch_max_iterations: int = 100,
        batch_relative_tol: float = 1e-5,
        gnc_inlier_threshold: float = 3.0,
    ) -> None:
        self.kernel = kernel
        self.kernel_width = kernel_width
        self.relinearize_threshold = relinearize_threshold
        self.batch_max_iterations = batch_max_iterations
        self.batch_relative_tol = batch_relative_tol
        self.gnc_inlier_threshold = gnc_inlier_threshold
        self.specs: list[FactorSpec | None] = []  # None = removed
        self._isam_index: dict[int, int] = {}  # spec index -> iSAM2 factor index
        self._pending_specs: list[int] = []
        self._removed: list[int] = []  # iSAM2 factor indices to drop at the next update
        self._pending_values = gtsam.Values()
        self._initial: dict[int, gtsam.Pose3] = {}
        self._isam = self._new_isam()
        self._estimate: gtsam.Values | None = gtsam.Values()

    def _new_isam(self) -> gtsam.ISAM2:
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(self.relinearize_threshold)
        params.relinearizeSkip = 1
        return gtsam.ISAM2(params)

    # ------------------------------------------------------------------------------ building
    @property
    def n_nodes(self) -> int:
        return len(self._initial)

    @property
    def n_factors(self) -> int:
        return sum(s is not None for s in self.specs)

    def add_node(self, key: int, initial: np.ndarray | gtsam.Pose3) -> None:
        if key in self._initial:
            raise ValueError(f"node {key_agent_seq(key)} already in the graph")
        pose = initial if isinstance(initial, gtsam.Pose3) else to_pose3(initial)
        self._initial[key] = pose
        self._pending_values.insert(key, pose)

    def add_factor(self, spec: FactorSpec) -> int:
        for k in spec.keys:
            if k not in self._initial:
                raise ValueError(f"factor {spec.kind} refers to unknown node {key_agent_seq(k)}")
        self.specs.append(spec)
        idx = len(self.specs) - 1
        self._pending_specs.append(idx)
        return idx

    def remove_factors(self, indices: list[int]) -> None:
        """Drop factors (takes effect in iSAM2 at the next `update` or batch restart)."""
        for i in indices:
            self.specs[i] = None
        self._removed += [self._isam_index.pop(i) for i in indices if i in self._isam_index]

    def _noise(self, spec: FactorSpec, robust_allowed: bool) -> gtsam.noiseModel.Base:
        base: gtsam.noiseModel.Base
        if spec.information is not None:
            base = gtsam.noiseModel.Gaussian.Information(np.asarray(spec.information, dtype=np.float64))
        else:
            base = gtsam.noiseModel.Diagonal.Sigmas(np.asarray(spec.sigmas, dtype=np.float64))
        if not (spec.robust and robust_allowed) or self.kernel == RobustKernel.NONE:
            return base
        m: gtsam.noiseModel.mEstimator.Base
        if self.kernel == RobustKernel.HUBER:
            m = gtsam.noiseModel.mEstimator.Huber.Create(self.kernel_width)
        else:  # CAUCHY, and GNC's incremental stand-in
            m = gtsam.noiseModel.mEstimator.Cauchy.Create(self.kernel_width)
        return gtsam.noiseModel.Robust.Create(m, base)

    def _factor(self, spec: FactorSpec, robust_allowed: bool = True) -> gtsam.NonlinearFactor:
        noise = self._noise(spec, robust_allowed)
        if spec.kind == "prior":
            return gtsam.PriorFactorPose3(spec.keys[0], to_pose3(spec.measured), noise)
        return gtsam.BetweenFactorPose3(spec.keys[0], spec.keys[1], to_pose3(spec.measured), noise)

    # ------------------------------------------------------------------------------ solving
    def update(self) -> UpdateStats:
        """One iSAM2 step with only the new factors and values."""
        graph = gtsam.NonlinearFactorGraph()
        for i in self._pending_specs:
            spec = self.specs[i]
            if spec is not None:
                graph.add(self._factor(spec))
        live = [i for i in self._pending_specs if self.specs[i] is not None]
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
                out.insert(key, self._pending_values.atPose3(key))
        return out

    def pose(self, key: int) -> np.ndarray:
        """Current estimate of one node (4x4); cheap (no full back-substitution)."""
        if self._estimate is not None and self._estimate.exists(key):
            return self._estimate.atPose3(key).matrix()
        return self._isam.calculateEstimatePose3(key).matrix()

    def full_graph(self, robust_allowed: bool = True) -> tuple[gtsam.NonlinearFactorGraph, list[int]]:
        graph = gtsam.NonlinearFactorGraph()
        order = []
        for i, spec in enumerate(self.specs):
            if spec is not None:
                graph.add(self._factor(spec, robust_allowed))
                order.append(i)
        return graph, order

    def optimize_batch(self, initial: gtsam.Values | None = None) -> BatchStats:
        """LM (or GNC-TLS) over the whole graph, then restart iSAM2 from the result."""
        values = initial if initial is not None else self.current_values()
        use_gnc = self.kernel == RobustKernel.GNC
        graph, order = self.full_graph(robust_allowed=not use_gnc)
        lm = gtsam.LevenbergMarquardtParams()
        lm.setMaxIterations(self.batch_max_iterations)
        lm.setRelativeErrorTol(self.batch_relative_tol)
        before = graph.error(values)
        weights: dict[int, float] = {}
        if use_gnc:
            params = gtsam.GncLMParams(lm)
            params.setLossType(gtsam.GncLossType.TLS)
            known = [pos for pos, i in enumerate(order) if self.specs[i].kind != "loop"]  # type: ignore[union-attr]
            params.setKnownInliers(known)
            gnc = gtsam.GncLMOptimizer(graph, values, params)
            gnc.setInlierCostThresholds(self.gnc_inlier_threshold)
            result = gnc.optimize()
            w = gnc.getWeights()
            weights = {i: float(w[pos]) for pos, i in enumerate(order) if self.specs[i].kind == "loop"}  # type: ignore[union-attr]
            iterations = -1
        else:
            opt = gtsam.LevenbergMarquardtOptimizer(graph, values, lm)
            result = opt.optimize()
            iterations = int(opt.iterations())
        after = graph.error(result)
        self._restart(result)
        logger.debug("batch: error %.4g -> %.4g over %d nodes", before, after, result.size())
        return BatchStats(iterations, float(before), float(after), int(result.size()), len(order), weights)

    def _restart(self, values: gtsam.Values) -> None:
        self._isam = self._new_isam()
        self._isam_index = {}
        self._removed = []
        self._pending_specs = [i for i, s in enumerate(self.specs) if s is not None]
        self._pending_values = gtsam.Values()
        for key in self._initial:
            self._pending_values.insert(key, values.atPose3(key))
        self.update()
        self._estimate = values

    def transformed_estimate(self, keys: list[int], transform: np.ndarray) -> gtsam.Values:
        """The current estimate with `keys` moved rigidly by `transform` (4x4, left-multiplied)."""
        est = self.current_values()
        out = gtsam.Values()
        t = to_pose3(transform)
        moved = set(keys)
        all_keys = est.keys()
        for key in all_keys:
            p = est.atPose3(key)
            out.insert(key, t.compose(p) if key in moved else p)
        return out

    def error(self) -> float:
        graph, _ = self.full_graph()
        return float(graph.error(self.estimate()))

    def nbytes(self) -> int:
        """Approximate memory of the graph: specs (4x4 doubles + header) and the iSAM2 Bayes tree."""
        per_spec = 16 * 8 + 64
        per_node = 6 * 8 + 12 * 8  # value and its linearisation point
        tree = int(self._isam.getFactorsUnsafe().size()) * (36 * 8 * 2)
        return self.n_factors * per_spec + self.n_nodes * per_node + tree
