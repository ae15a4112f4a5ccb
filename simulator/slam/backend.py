"""The cloud backend: keyframe database, loop closure, pose graph (eq. 4), occupancy grids, fusion.

Frames. Agent 0's odometry frame is the global frame. Every other agent starts in its own odometry frame
(its first keyframe gets a tight prior at its edge pose there) and is "anchored" by its first accepted
inter-agent loop with an anchored agent: that loop gives T_G_A = T_G_q Z^-1 ... (see `_anchor`), the
agent's nodes are moved by T_G_A, its first-keyframe prior is dropped (the loop now holds it), and the
whole graph is re-optimised in batch. Loops between two unanchored agents wait until one is anchored.
Until anchored, an agent's poses and grid stay in its own frame and its grid is not fused. With
`anchoring: known_initial_poses` every agent is anchored from the start instead, by the transform from its
odometry frame to agent 0's that the run knows (the robots' spawn poses): each agent's first keyframe
gets the tight prior at its pose in the global frame, and inter-agent loops are constraints like any other.

Per keyframe (`process`): one odometry between-factor to the nearest earlier keyframe of the same
tracking segment (the nearest later one if it arrived first; a new segment starts with a weak prior at
the edge pose instead), loop detection, then one iSAM2 step with only the new factors (the loops' too) or, after a
significant loop (`LoopBatch`: its chi² under the current estimate says it corrects the estimate) or an
anchoring, a batch optimisation in its place (iSAM2 is rebuilt from its optimum at the next step),
then the map: the keyframe's depth scan is ray-cast into its agent's grid at the
optimised pose, or, after an accepted loop, the grids of the affected agents are rebuilt from all their
keyframes at the optimised poses (loop-triggered reconstruction).
"""

import logging
from collections import Counter
from dataclasses import dataclass, field
from enum import StrEnum
from functools import cache

import gtsam
import numpy as np
from scipy.stats import chi2

from simulator.slam.backend_config import Anchoring, BackendConfig, InformationSource, LoopBatch, RobustKernel
from simulator.slam.bow_database import BowDatabase
from simulator.slam.covisibility import CovisibilityConfig, covisibility_edges
from simulator.slam.depth_scan import placement, planar_scan
from simulator.slam.fusion import FusedMap, fuse_grids
from simulator.slam.keyframe import Keyframe
from simulator.slam.keyframe_db import KeyframeDatabase, StoredKeyframe, keypoint_points
from simulator.slam.loop_closure import LoopDetector, LoopResult
from simulator.slam.occupancy import InverseSensorModel, OccupancyGrid
from simulator.slam.pose_graph import FactorKind, FactorSpec, PoseGraph, diagonal_information, pose_key
from simulator.slam.stage_log import Clock, Stage, StageLog, StageRun
from simulator.slam.vocabulary import Vocabulary, configured_vocabulary

logger = logging.getLogger(__name__)


class LoopOutcome(StrEnum):
    """What became of one verified loop candidate (the host sums these; nothing else counts loops)."""

    INTRA_ACCEPTED = "intra_accepted"  # its factor entered the graph
    INTER_ACCEPTED = "inter_accepted"  # its factor entered the graph (now, or once an agent got anchored)
    INTER_PENDING = "inter_pending"  # verified between two unanchored agents: waits, no factor, no batch
    INTRA_REJECTED = "intra_rejected"  # failed geometric verification
    INTER_REJECTED = "inter_rejected"


class LoopCorrection(StrEnum):
    """How a keyframe's accepted loops entered the estimate (the host counts these per keyframe)."""

    BATCH = "batch"  # a whole-graph batch optimisation (a significant loop, an anchoring, or every loop)
    INCREMENTAL = "incremental"  # one iSAM2 step: every new loop fits the current estimate


@cache
def chi2_bound(dof: int, probability: float) -> float:
    """The `probability` quantile of the chi² law with `dof` degrees of freedom."""
    return float(chi2.ppf(probability, dof))


@dataclass
class BackendWork:
    """Summary of the work done for one keyframe (the per-stage counts are in `ProcessReport.stages`)."""

    bow_words: int = 0
    bow_postings: int = 0
    candidates_scored: int = 0
    candidates_verified: int = 0
    descriptor_pairs: int = 0
    ransac_iterations: int = 0
    graph_nodes: int = 0  # nodes in the graph after the step
    graph_factors: int = 0
    new_factors: int = 0
    variables_reeliminated: int = 0
    batch_optimization: bool = False
    batch_iterations: int = 0  # Levenberg-Marquardt iterations (0 for GNC, whose count GTSAM does not expose)
    grid_cells_updated: int = 0
    keyframes_reintegrated: int = 0
    # covisibility registration of the new keyframe against its predecessors (slam/covisibility.py)
    covis_pairs: int = 0  # keyframe pairs tried
    covis_points_projected: int = 0
    covis_descriptor_pairs: int = 0  # guided-search Hamming distances
    covis_refine_iterations: int = 0  # Gauss-Newton iterations
    covis_edges: int = 0  # between factors added


@dataclass
class ProcessReport:
    agent_id: int
    seq: int
    processed: bool  # False if this keyframe had been processed before (nothing done)
    work: BackendWork = field(default_factory=BackendWork)
    loops: list[LoopResult] = field(default_factory=list)
    outcomes: Counter[LoopOutcome] = field(default_factory=Counter)
    anchored_agents: list[int] = field(default_factory=list)  # agents tied into the global frame now
    correction: LoopCorrection | None = None  # None: no loop factor entered the graph with this keyframe
    stages: dict[str, StageRun] = field(default_factory=dict)  # per stage: work counts and CPU seconds

    @property
    def intra_accepted(self) -> int:
        return self.outcomes[LoopOutcome.INTRA_ACCEPTED]

    @property
    def inter_accepted(self) -> int:
        return self.outcomes[LoopOutcome.INTER_ACCEPTED]


def configured_pose_graph(config: BackendConfig, kernel: RobustKernel | None = None) -> PoseGraph:
    """An empty pose graph with the backend's solver settings (`kernel` overrides the configured one)."""
    return PoseGraph(
        kernel=config.robust_kernel if kernel is None else kernel,
        kernel_width=config.robust_kernel_width,
        relinearize_threshold=config.isam2_relinearize_threshold,
        batch_max_iterations=config.batch_max_iterations,
        batch_relative_tol=config.batch_relative_error_tol,
        gnc_inlier_probability=config.gnc_inlier_probability,
    )


@dataclass(frozen=True)
class RobotGeometry:
    """What the run knows of its robots before they move (none of it is estimated, all of it is optional)."""

    odometry_frames: dict[int, np.ndarray] | None = None  # agent -> T_global_odom, for known_initial_poses
    camera_mount: np.ndarray | None = None  # base_T_cam of ground robots: depth scans are levelled by it


class CloudBackend:
    def __init__(
        self,
        config: BackendConfig,
        vocabulary: Vocabulary,
        robots: RobotGeometry | None = None,
        clock: Clock | None = None,
    ) -> None:
        """`clock`: how stages are timed (default: the thread's CPU time, `time.thread_time`)."""
        self.config = config
        self.clock = clock
        self.vocabulary = vocabulary
        self.keyframes = KeyframeDatabase()
        self.bow_db = BowDatabase(vocabulary.n_words)
        self.detector = LoopDetector(config, self.keyframes, self.bow_db)
        self.graph = configured_pose_graph(config)
        self.model = InverseSensorModel(
            config.l_occ, config.l_free, config.l_prior, config.l_min, config.l_max, config.delta_m
        )
        self._grids: dict[int, OccupancyGrid] = {}
        self._anchors: dict[int, np.ndarray] = {0: np.eye(4)}  # agent -> T_global_odom
        robots = robots or RobotGeometry()
        self._known_frames = config.anchoring is Anchoring.KNOWN_INITIAL_POSES
        if self._known_frames:
            if not robots.odometry_frames:
                raise ValueError("anchoring known_initial_poses needs each agent's odometry frame")
            self._anchors = {int(a): np.asarray(t, dtype=np.float64) for a, t in robots.odometry_frames.items()}
        self._base_T_cam = None if robots.camera_mount is None else np.asarray(robots.camera_mount, dtype=np.float64)
        self._priors: dict[int, list[tuple[int, int, bool]]] = {}  # agent -> [(spec index, seq, strong)]
        self._pending_inter: list[LoopResult] = []
        self._outcomes: Counter[LoopOutcome] = Counter()  # every processed keyframe's loop outcomes
        self._cast_pose: dict[int, np.ndarray] = {}  # entry -> pose its scan was ray-cast at
        self._fused: FusedMap | None = None
        self._fused_dirty = True
        self._covis = CovisibilityConfig(window=config.covisibility_window)

    @classmethod
    def from_config(cls, config: BackendConfig) -> "CloudBackend":
        """A backend with the vocabulary that `config.vocabulary` names (DataError if none or unreadable)."""
        src = config.vocabulary
        return cls(config, configured_vocabulary(src.dbow2_path, src.trained_path))

    # ------------------------------------------------------------------------------ insertion
    def _stage_log(self) -> StageLog:
        return StageLog() if self.clock is None else StageLog(self.clock)

    def insert(self, kf: Keyframe, stages: StageLog | None = None) -> bool:
        """Store a keyframe once; False (nothing stored) for a duplicate (agent_id, seq). `stages` gets
        the insert's work and CPU time (stage `insert`) when given."""
        if (kf.agent_id, kf.seq) in self.keyframes:
            return False
        with (stages if stages is not None else self._stage_log()).stage(Stage.INSERT) as run:
            record = self._record(kf)
            self.keyframes.add(record)
            self.bow_db.add(record.bow)
            run.add(descriptors=len(kf.descriptors), depth_pixels=kf.depth_m.size, scan_rays=len(record.scan))
        return True

    def _record(self, kf: Keyframe) -> StoredKeyframe:
        cfg = self.config
        intr = kf.intrinsics
        bow, nodes = self.vocabulary.transform_with_nodes(kf.descriptors, cfg.match_level)
        scan = planar_scan(
            kf.depth_m,
            intr,
            self._scan_level(np.asarray(kf.pose_world_cam, dtype=np.float64)),
            cfg.z_min_m,
            cfg.z_max_m,
            cfg.max_range_m,
            cfg.min_depth_m,
            cfg.max_depth_m,
            cfg.scan_row_stride,
        )
        return StoredKeyframe(
            entry=len(self.keyframes),
            agent_id=kf.agent_id,
            seq=kf.seq,
            timestamp_s=float(kf.timestamp_s),
            segment=kf.segment,
            intrinsics=intr,
            pose_odom_cam=np.array(kf.pose_world_cam, dtype=np.float64),
            keypoints_uv=np.asarray(kf.keypoints_uv, dtype=np.float32),
            descriptors=np.ascontiguousarray(kf.descriptors, dtype=np.uint8),
            points_cam=keypoint_points(kf, cfg.min_depth_m, cfg.max_depth_m),
            bow=bow,
            desc_nodes=nodes,
            scan=scan,
            rgb=kf.rgb.copy() if cfg.store_images else None,
            depth_m=kf.depth_m.copy() if cfg.store_images else None,
        )

    # ------------------------------------------------------------------------------ processing
    def process(self, kf: Keyframe) -> ProcessReport:
        """Loop detection, graph update and map update for an inserted keyframe (inserts it if needed).
        The report holds each stage's work counts and CPU time (`stages`) and each loop's outcome."""
        log = self._stage_log()
        self.insert(kf, log)
        record = self.keyframes.get(kf.agent_id, kf.seq)
        assert record is not None
        report = ProcessReport(kf.agent_id, kf.seq, processed=not record.in_graph)
        if record.in_graph:
            return report
        w = report.work
        with log.stage(Stage.GRAPH_BOOKKEEPING) as run:
            run.add(agent_keyframes=len(self.keyframes.agent_records(record.agent_id)))
            self._add_to_graph(record)
        if self.config.covisibility:
            self._add_covisibility(record, log, w)
        self.keyframes.mark_in_graph(record)
        if self.config.loop_closure:
            q = self.detector.query(record, log)
            for name in (
                "bow_words",
                "bow_postings",
                "candidates_scored",
                "candidates_verified",
                "descriptor_pairs",
                "ransac_iterations",
            ):
                setattr(w, name, getattr(q.work, name))
            report.loops = q.results
        accepted = [res for res in report.loops if res.accepted]
        for res in report.loops:
            if not res.accepted:
                report.outcomes[LoopOutcome.INTER_REJECTED if res.inter_agent else LoopOutcome.INTRA_REJECTED] += 1
        with log.stage(Stage.GRAPH_BOOKKEEPING) as run:
            run.add(graph_nodes=self.graph.n_nodes, loops=len(accepted))
            first_spec = len(self.graph.specs)
            added, initial = self._apply_loops(accepted, report)
            run.add(anchorings=len(report.anchored_agents))
            if added:
                report.correction = self._loop_correction(first_spec, report)
        if report.correction is LoopCorrection.BATCH:
            # An anchoring moves an agent's nodes, which only a restart from new values can do. The batch
            # also takes the keyframe's node and odometry, so no iSAM2 step precedes it.
            self._batch(log, w, initial)
            w.new_factors = 1 + w.covis_edges + added
        else:  # one iSAM2 step with this keyframe's node, its factors and any loops
            self._graph_update(log, w)
        w.graph_nodes, w.graph_factors = self.graph.n_nodes, self.graph.n_factors
        if added and self.config.reconstruct_after_loop:
            loop_agents = {r.query[0] for r in accepted} | {r.candidate[0] for r in accepted} | set(self._anchors)
            self._reconstruct(sorted(loop_agents), record, log, w)
        else:
            self._grid_update(record, log, w)
        self._fused_dirty = True
        report.stages = log.runs
        self._outcomes.update(report.outcomes)
        return report

    def _loop_correction(self, first_spec: int, report: ProcessReport) -> LoopCorrection:
        """Batch or incremental for the loop factors added since spec `first_spec` (see `LoopBatch`)."""
        rule = self.config.batch_after_loop
        if report.anchored_agents or rule is LoopBatch.EVERY_LOOP:
            return LoopCorrection.BATCH  # an anchoring moves an agent's nodes: only new values can
        if rule is LoopBatch.NEVER:
            return LoopCorrection.INCREMENTAL
        specs = self.graph.specs
        loops = [i for i in range(first_spec, len(specs)) if (s := specs[i]) is not None and s.kind is FactorKind.LOOP]
        bound = chi2_bound(self.graph.tangent_dim, self.config.loop_significance)
        significant = any(c > bound for c in self.graph.factor_chi2(loops))
        return LoopCorrection.BATCH if significant else LoopCorrection.INCREMENTAL

    def _graph_update(self, log: StageLog, w: BackendWork) -> None:
        with log.stage(Stage.GRAPH_UPDATE) as run:
            stats = self.graph.update()
            run.add(
                graph_nodes=self.graph.n_nodes,  # iSAM2 checks every variable for relinearisation
                new_factors=stats.new_factors,
                new_values=stats.new_values,
                variables_reeliminated=stats.variables_reeliminated,
                variables_relinearized=stats.variables_relinearized,
            )
        w.new_factors += stats.new_factors
        w.variables_reeliminated += stats.variables_reeliminated

    def _batch(self, log: StageLog, w: BackendWork, initial: gtsam.Values | None) -> None:
        gnc = self.config.robust_kernel is RobustKernel.GNC
        with log.stage(Stage.BATCH_GNC if gnc else Stage.BATCH_OPTIMIZATION) as run:
            batch = self.graph.optimize_batch(initial)
            # never a negative count into the cost model (GNC's iterations were once a -1 sentinel)
            iterations = max(batch.iterations, 0)
            run.add(nodes=batch.nodes, factors=batch.factors, iterations=iterations)
            run.add(node_iterations=batch.nodes * iterations, factor_iterations=batch.factors * iterations)
        w.batch_optimization, w.batch_iterations = True, iterations

    def _grid_update(self, record: StoredKeyframe, log: StageLog, w: BackendWork) -> None:
        with log.stage(Stage.GRID_UPDATE) as run:
            work = self._integrate(record)
            run.add(**work)
        w.grid_cells_updated += work["cells"]

    def _reconstruct(self, agents: list[int], record: StoredKeyframe, log: StageLog, w: BackendWork) -> None:
        """Loop-triggered reconstruction: rebuild the grids of the agents whose keyframes moved."""
        integrate_new = record.agent_id not in agents
        with log.stage(Stage.MAP_REBUILD) as run:
            for agent in agents:
                run.add(keyframes_checked=len(self.keyframes.agent_records(agent)), graph_nodes=self.graph.n_nodes)
                if self._moved(agent):
                    work = self._rebuild_grid(agent)
                    run.add(agents_rebuilt=1, **work)
                    w.grid_cells_updated += work.get("cells", 0)
                    w.keyframes_reintegrated += work.get("keyframes_reintegrated", 0)
                elif agent == record.agent_id:
                    integrate_new = True
        if integrate_new:
            self._grid_update(record, log, w)

    def _add_to_graph(self, rec: StoredKeyframe) -> None:
        cfg = self.config
        key = pose_key(rec.agent_id, rec.seq)
        same = [
            r
            for r in self.keyframes.agent_records(rec.agent_id)
            if r.in_graph and r.segment == rec.segment and r.seq != rec.seq
        ]
        earlier = [r for r in same if r.seq < rec.seq]
        later = [r for r in same if r.seq > rec.seq]
        anchor = self._anchors.get(rec.agent_id, np.eye(4))
        if earlier or later:
            nb = max(earlier, key=lambda r: r.seq) if earlier else min(later, key=lambda r: r.seq)
            z = np.linalg.inv(nb.pose_odom_cam) @ rec.pose_odom_cam  # nb -> rec
            nb_key = pose_key(nb.agent_id, nb.seq)
            self.graph.add_node(key, self.graph.pose(nb_key) @ z)
            odom_info = diagonal_information(cfg.odom_sigma_rot_rad, cfg.odom_sigma_trans_m)
            self.graph.add_factor(FactorSpec(FactorKind.ODOM, (nb_key, key), z, odom_info))
            return
        first_of_agent = not any(r.in_graph for r in self.keyframes.agent_records(rec.agent_id))
        strong = first_of_agent and (rec.agent_id == 0 or rec.agent_id not in self._anchors or self._known_frames)
        prior = anchor @ rec.pose_odom_cam
        self.graph.add_node(key, prior)
        info = (
            diagonal_information(cfg.prior_sigma_rot_rad, cfg.prior_sigma_trans_m)
            if strong
            else diagonal_information(cfg.segment_prior_sigma_rot_rad, cfg.segment_prior_sigma_trans_m)
        )
        idx = self.graph.add_factor(FactorSpec(FactorKind.PRIOR, (key,), prior, info, tag=f"agent{rec.agent_id}"))
        self._priors.setdefault(rec.agent_id, []).append((idx, rec.seq, strong))

    def _add_covisibility(self, rec: StoredKeyframe, log: StageLog, w: BackendWork) -> None:
        """Between factors from the keyframe's covisible predecessors (same agent and segment)."""
        with log.stage(Stage.COVISIBILITY) as run:
            earlier = sorted(
                (r for r in self.keyframes.agent_records(rec.agent_id) if r.in_graph and r.segment == rec.segment
                 and r.seq < rec.seq),
                key=lambda r: r.seq,
            )
            res = covisibility_edges(rec, earlier, self._covis)
            cw = res.work
            run.add(agent_keyframes=len(self.keyframes.agent_records(rec.agent_id)), pairs=cw.pairs_tried,
                    points_projected=cw.points_projected, descriptor_pairs=cw.descriptors_compared,
                    refine_iterations=cw.refine_iterations, edges=cw.edges)
        by_entry = {r.entry: r for r in earlier}
        for edge in res.edges:
            a = by_entry[edge.entries[0]]
            self.graph.add_factor(
                FactorSpec(
                    kind=FactorKind.ODOM, keys=(pose_key(a.agent_id, a.seq), pose_key(rec.agent_id, rec.seq)),
                    measured=edge.relative_pose, information=edge.information, tag="covis",
                )
            )
        cw = res.work
        w.covis_pairs, w.covis_points_projected = cw.pairs_tried, cw.points_projected
        w.covis_descriptor_pairs, w.covis_refine_iterations, w.covis_edges = (
            cw.descriptors_compared, cw.refine_iterations, cw.edges,
        )

    # ------------------------------------------------------------------------------ loops and frames
    def _loop_spec(self, res: LoopResult) -> FactorSpec:
        cfg = self.config
        assert res.relative_pose is not None
        if cfg.loop_information == InformationSource.PNP and res.information is not None:
            info = res.information
        else:
            info = diagonal_information(cfg.loop_sigma_rot_rad, cfg.loop_sigma_trans_m)
        keys = (pose_key(*res.candidate), pose_key(*res.query))
        return FactorSpec(FactorKind.LOOP, keys, res.relative_pose, info, robust=True)

    def _apply_loops(self, accepted: list[LoopResult], report: ProcessReport) -> tuple[int, gtsam.Values | None]:
        """Add the accepted loops' factors (a loop between two unanchored agents waits, and adds none).
        Returns the loop factors added now and the initial values for a batch step (moved values if an
        agent got anchored, else None: start from the current estimate)."""
        added = 0
        moved_values = None
        for res in accepted:
            a, b = res.candidate[0], res.query[0]
            if a == b or (a in self._anchors and b in self._anchors):
                self.graph.add_factor(self._loop_spec(res))
            elif a not in self._anchors and b not in self._anchors:
                self._pending_inter.append(res)  # both in their own frames: wait for an anchor
                report.outcomes[LoopOutcome.INTER_PENDING] += 1
                continue
            else:
                moved_values = self._anchor(res, report)
            added += 1
            report.outcomes[LoopOutcome.INTER_ACCEPTED if res.inter_agent else LoopOutcome.INTRA_ACCEPTED] += 1
        # Pending loops whose agents got anchored in the meantime.
        progress = True
        while progress and self._pending_inter:
            progress = False
            for res in list(self._pending_inter):
                a, b = res.candidate[0], res.query[0]
                if a in self._anchors and b in self._anchors:
                    self.graph.add_factor(self._loop_spec(res))
                elif a in self._anchors or b in self._anchors:
                    moved_values = self._anchor(res, report)
                else:
                    continue
                self._pending_inter.remove(res)
                added += 1
                report.outcomes[LoopOutcome.INTER_ACCEPTED] += 1
                progress = True
        return added, moved_values

    @property
    def loops_accepted(self) -> dict[str, int]:
        """Loops that entered the graph so far, intra- and inter-agent (waiting ones not counted)."""
        outcomes = self._outcomes
        return {"intra": outcomes[LoopOutcome.INTRA_ACCEPTED], "inter": outcomes[LoopOutcome.INTER_ACCEPTED]}

    @property
    def pending_inter_loops(self) -> int:
        """Verified inter-agent loops still waiting for one of their agents to be anchored."""
        return len(self._pending_inter)

    def _anchor(self, res: LoopResult, report: ProcessReport) -> gtsam.Values:
        """Tie the unanchored agent of an inter-agent loop into the global frame."""
        cand, query = res.candidate, res.query
        assert res.relative_pose is not None
        est = self.graph.current_values()
        if cand[0] in self._anchors:  # query agent is new: T_G_q = T_G_c Z
            new, t_g_node = query[0], self.graph.pose(pose_key(*cand)) @ res.relative_pose
            t_own_node = est.atPose3(pose_key(*query)).matrix()
        else:  # candidate agent is new: T_G_c = T_G_q Z^-1
            new, t_g_node = cand[0], self.graph.pose(pose_key(*query)) @ np.linalg.inv(res.relative_pose)
            t_own_node = est.atPose3(pose_key(*cand)).matrix()
        transform = t_g_node @ np.linalg.inv(t_own_node)  # own (graph) frame -> global
        self._anchors[new] = transform @ self._anchors.get(new, np.eye(4))
        cfg = self.config
        old = self._priors.get(new, [])
        self.graph.remove_factors([idx for idx, _, _ in old])
        self._priors[new] = []
        for _, seq, strong in old:  # drop the first-keyframe prior, re-express segment priors globally
            if strong:
                continue
            rec = self.keyframes.get(new, seq)
            assert rec is not None
            key = pose_key(new, seq)
            prior = self._anchors[new] @ rec.pose_odom_cam
            idx = self.graph.add_factor(
                FactorSpec(
                    FactorKind.PRIOR,
                    (key,),
                    prior,
                    diagonal_information(cfg.segment_prior_sigma_rot_rad, cfg.segment_prior_sigma_trans_m),
                    tag=f"agent{new}",
                )
            )
            self._priors[new].append((idx, seq, False))
        self.graph.add_factor(self._loop_spec(res))
        keys = [pose_key(new, r.seq) for r in self.keyframes.agent_records(new) if r.in_graph]
        report.anchored_agents.append(new)
        logger.info("agent %d anchored in the global frame by loop %s -> %s", new, cand, query)
        return self.graph.transformed_estimate(keys, transform)

    # ------------------------------------------------------------------------------ maps
    def _grid(self, agent: int) -> OccupancyGrid:
        g = self._grids.get(agent)
        if g is None:
            g = self._grids[agent] = OccupancyGrid(self.config.resolution_m, self.model)
        return g

    def _moved(self, agent: int) -> bool:
        """Did any of the agent's keyframes move (since it was ray-cast) by more than the thresholds?"""
        cfg = self.config
        recs = [r for r in self.keyframes.agent_records(agent) if r.entry in self._cast_pose]
        if not recs:
            return False
        est = self.graph.estimate()
        old = np.stack([self._cast_pose[r.entry] for r in recs])
        new = np.stack([est.atPose3(pose_key(agent, r.seq)).matrix() for r in recs])
        shift = np.linalg.norm(new[:, :3, 3] - old[:, :3, 3], axis=1)
        cos = (np.einsum("nij,nij->n", old[:, :3, :3], new[:, :3, :3]) - 1.0) / 2.0  # trace(old^T new)
        turn = np.arccos(np.clip(cos, -1.0, 1.0))
        return bool(np.any(shift > cfg.reconstruct_min_shift_m) or np.any(turn > cfg.reconstruct_min_rotation_rad))

    def _integrate(self, rec: StoredKeyframe, pose: np.ndarray | None = None) -> dict[str, int]:
        """Cast a keyframe's planar scan into its agent's grid; its work: the scan's rays and the cells updated."""
        t = self.graph.pose(pose_key(rec.agent_id, rec.seq)) if pose is None else pose
        self._cast_pose[rec.entry] = t
        sensor_xy, heading = placement(t, self._scan_level(rec.pose_odom_cam), rec.scan)
        cells = self._grid(rec.agent_id).integrate_scan(sensor_xy, heading, rec.scan)
        return {"scan_rays": len(rec.scan), "cells": cells}

    def _scan_level(self, pose_odom_cam: np.ndarray) -> np.ndarray:
        """The frame depth scans are levelled in: the robot base (by the known mount), else the odometry frame."""
        return self._base_T_cam if self._base_T_cam is not None else pose_odom_cam

    def _rebuild_grid(self, agent: int) -> dict[str, int]:
        """Rebuild one agent's grid from all its keyframes; the work summed over them."""
        grid = self._grid(agent)
        grid.reset()
        est = self.graph.estimate()
        work: Counter[str] = Counter()
        for rec in self.keyframes.agent_records(agent):
            if rec.in_graph:
                work.update(self._integrate(rec, est.atPose3(pose_key(agent, rec.seq)).matrix()))
                work["keyframes_reintegrated"] += 1
        return dict(work)

    def agent_grid(self, agent_id: int) -> OccupancyGrid:
        """The agent's log-odds grid (global frame once anchored, else its own odometry frame); an empty
        grid, not kept, for an agent with none yet (a query creates nothing)."""
        grid = self._grids.get(agent_id)
        return grid if grid is not None else OccupancyGrid(self.config.resolution_m, self.model)

    def fused_agents(self) -> list[int]:
        """The agents whose grids enter the fused map: anchored in the global frame, with observed cells."""
        return [a for a in sorted(self._grids) if a in self._anchors and self._grids[a].observed.any()]

    def fused_grid(self) -> FusedMap:
        """Algorithm 1 over the grids of the agents anchored in the global frame."""
        if self._fused is None or self._fused_dirty:
            grids = [self._grids[a] for a in self.fused_agents()]
            prob, box = fuse_grids(grids, self.config.p_unknown)
            res = self.config.resolution_m
            origin = (box[0] * res, box[1] * res) if box is not None else (0.0, 0.0)
            self._fused = FusedMap(prob, origin, res)
            self._fused_dirty = False
        return self._fused

    # ------------------------------------------------------------------------------ queries
    def optimized_poses(self, agent_id: int) -> dict[int, tuple[float, np.ndarray]]:
        """seq -> (timestamp_s, 4x4 camera-to-world) in the global frame (own frame if not anchored)."""
        est = self.graph.estimate()
        return {
            r.seq: (r.timestamp_s, est.atPose3(pose_key(agent_id, r.seq)).matrix())
            for r in self.keyframes.agent_records(agent_id)
            if r.in_graph
        }

    def agent_frame_anchored(self, agent_id: int) -> bool:
        return agent_id in self._anchors

    def anchor_transform(self, agent_id: int) -> np.ndarray | None:
        """T_global_odom of an anchored agent (its odometry frame in the global frame), as the optimised
        pose of its first keyframe says: T_global_cam0 * T_odom_cam0^-1. None while not anchored."""
        if agent_id not in self._anchors:
            return None
        first = next((r for r in self.keyframes.agent_records(agent_id) if r.in_graph), None)
        if first is None:
            return self._anchors[agent_id].copy()
        t = self.graph.estimate().atPose3(pose_key(agent_id, first.seq)).matrix()
        return t @ np.linalg.inv(first.pose_odom_cam)

    def memory_bytes(self) -> int:
        """Bytes held: keyframe records, BoW index, pose graph, grids."""
        return int(
            self.keyframes.nbytes()
            + self.bow_db.nbytes()
            + self.graph.nbytes()
            + sum(g.nbytes() for g in self._grids.values())
            + 128 * len(self._cast_pose)
        )

    def agent_map(self, agent_id: int) -> FusedMap:
        """One agent's grid as probabilities over its observed box (same form as `fused_grid`)."""
        grid = self.agent_grid(agent_id)
        box = grid.observed_bounds()
        res = self.config.resolution_m
        if box is None:
            return FusedMap(np.zeros((0, 0)), (0.0, 0.0), res)
        return FusedMap(grid.probability_grid(self.config.p_unknown, box), (box[0] * res, box[1] * res), res)
