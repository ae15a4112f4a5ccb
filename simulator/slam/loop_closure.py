"""Loop detection: BoW candidate retrieval, then geometric verification by ORB matching + PnP RANSAC.

Candidates for a query keyframe are database entries already in the pose graph that are
- of the same agent, at least `min_keyframe_gap` keyframes and `min_time_gap_s` seconds older (so the
  recent past, which trivially looks alike, cannot close a loop), or
- of another agent (any time), if `inter_agent_loops`;
and score at least `min_score` (DBoW2 L1). The best `max_candidates` are verified in score order and at
most one loop per (query, candidate agent) is accepted.

Verification matches the query's descriptors to the candidate's (2-NN ratio test, Hamming bound; by
default only within the same vocabulary node at `match_level`, as ORB-SLAM's SearchByBoW), lifts
the candidate's matched keypoints to 3D with its depth, and solves PnP RANSAC for the query camera in the
candidate camera frame. The loop is accepted with at least `min_inliers` inliers; its measurement is
Z = T_cand^-1 T_query (camera to camera), the between-factor of eq. 4.

The measurement's information comes from the PnP refinement itself (`pnp_information`): J^T J / s^2 at
the solution, J the Jacobian of the inliers' reprojection residuals with respect to a perturbation
Z Exp(xi) in GTSAM's tangent order (rotation, then translation), s^2 the residual variance
sum(r^2) / (2N - 6). A loop seen by many well-spread, accurately reprojected points is trusted more than
one held by few points at the edge of the RANSAC threshold.
"""

import logging
import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from simulator.slam.backend_config import BackendConfig
from simulator.slam.bow_database import BowDatabase
from simulator.slam.keyframe_db import KeyframeDatabase, StoredKeyframe
from simulator.slam.stage_log import Stage, StageLog
from simulator.slam.vocabulary import hamming

logger = logging.getLogger(__name__)

PNP_SAMPLE_SIZE = 5  # OpenCV's minimal set for the default (iterative) PnP RANSAC model
# Floor of the residual standard deviation in `pnp_information`: keeps the information finite when the
# correspondences are exact (synthetic data); well below the ~0.5-1 px of real ORB keypoints.
MIN_RESIDUAL_SIGMA_PX = 0.05


@dataclass
class LoopResult:
    query: tuple[int, int]  # (agent, seq)
    candidate: tuple[int, int]
    score: float
    accepted: bool
    reason: str  # "ok" or why rejected
    matches: int = 0
    inliers: int = 0
    relative_pose: np.ndarray | None = None  # Z = T_cand^-1 T_query (4x4) when accepted
    information: np.ndarray | None = None  # (6, 6) information of Z (rotation, translation), when accepted
    residual_sigma_px: float = 0.0  # RMS reprojection residual of the inliers (per coordinate) at Z

    @property
    def inter_agent(self) -> bool:
        return self.query[0] != self.candidate[0]


@dataclass
class LoopQueryWork:
    database_entries: int = 0  # keyframes in the database when queried
    bow_words: int = 0
    bow_postings: int = 0
    candidates_scored: int = 0
    candidates_verified: int = 0
    descriptor_pairs: int = 0  # query x candidate descriptors compared
    matches: int = 0  # descriptor matches with depth handed to PnP
    ransac_iterations: int = 0
    pnp_inliers: int = 0  # inliers refined by Levenberg-Marquardt


@dataclass
class LoopQuery:
    results: list[LoopResult] = field(default_factory=list)
    work: LoopQueryWork = field(default_factory=LoopQueryWork)


def ransac_iterations(
    inlier_ratio: float, confidence: float, max_iterations: int, sample: int = PNP_SAMPLE_SIZE
) -> int:
    """Iterations adaptive RANSAC needs (OpenCV's RANSACUpdateNumIters), capped at the maximum."""
    w = min(max(inlier_ratio, 0.0), 1.0)
    if w >= 1.0:
        return 1
    denom = 1.0 - w**sample
    if w <= 0.0 or denom >= 1.0:
        return max_iterations
    n = math.log(1.0 - confidence) / math.log(denom)
    return int(min(max_iterations, max(1, math.ceil(n))))


def pnp_information(
    points_cand: np.ndarray, uv_query: np.ndarray, K: np.ndarray, t_query_cand: np.ndarray
) -> tuple[np.ndarray, float]:
    """Information of Z = T_query_cand^-1 from a PnP solution, and the residual sigma it used [px].

    With Z' = Z Exp(xi), xi = (omega, v), a candidate-frame point X maps into the query camera at
    p' = Exp(-xi) p ~ p + [p]x omega - v (p = T_query_cand X), so the reprojection Jacobian is
    d(u, v)/dp @ [[p]x, -I]. Returns (J^T J / s^2, s) with s^2 = sum(r^2) / (2N - 6), at least
    `MIN_RESIDUAL_SIGMA_PX` squared.
    """
    p = points_cand @ t_query_cand[:3, :3].T + t_query_cand[:3, 3]
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    fx, fy = K[0, 0], K[1, 1]
    iz = 1.0 / z
    r = np.stack([fx * x * iz + K[0, 2], fy * y * iz + K[1, 2]], axis=1) - uv_query
    n = len(p)
    J = np.zeros((n, 2, 6))
    # rotation columns: d(u, v)/dp @ [p]x
    du_dp = np.zeros((n, 2, 3))
    du_dp[:, 0, 0] = fx * iz
    du_dp[:, 0, 2] = -fx * x * iz * iz
    du_dp[:, 1, 1] = fy * iz
    du_dp[:, 1, 2] = -fy * y * iz * iz
    skew = np.zeros((n, 3, 3))
    skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -z, y, -x
    skew[:, 1, 0], skew[:, 2, 0], skew[:, 2, 1] = z, -y, x
    J[:, :, :3] = du_dp @ skew
    J[:, :, 3:] = -du_dp
    dof = max(2 * n - 6, 1)
    sigma2 = max(float(np.sum(r * r)) / dof, MIN_RESIDUAL_SIGMA_PX**2)
    Jf = J.reshape(2 * n, 6)
    info = Jf.T @ Jf / sigma2
    return 0.5 * (info + info.T), math.sqrt(sigma2)


def match_descriptors(query: np.ndarray, train: np.ndarray, ratio: float, max_hamming: int) -> np.ndarray:
    """(M, 2) index pairs (query, train) passing the 2-NN ratio test and the distance bound, one per train."""
    if len(query) < 2 or len(train) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    matcher = cv2.BFMatcher(cv2.NORM_HAMMING)
    pairs = []
    dist = []
    for m in matcher.knnMatch(query, train, k=2):
        if len(m) == 2 and m[0].distance < ratio * m[1].distance and m[0].distance <= max_hamming:
            pairs.append((m[0].queryIdx, m[0].trainIdx))
            dist.append(m[0].distance)
    if not pairs:
        return np.zeros((0, 2), dtype=np.int64)
    arr = np.array(pairs, dtype=np.int64)
    # keep the closest query per train descriptor
    order = np.argsort(np.array(dist), kind="stable")
    _, first = np.unique(arr[order, 1], return_index=True)
    return arr[order[np.sort(first)]]


def match_by_nodes(
    query: np.ndarray,
    query_nodes: np.ndarray,
    train: np.ndarray,
    train_nodes: np.ndarray,
    ratio: float,
    max_hamming: int,
) -> tuple[np.ndarray, int]:
    """BoW-guided matching (ORB-SLAM's SearchByBoW): compare only descriptors under the same vocabulary
    node; ratio test against the second best in that node (a lone candidate passes it); one match per
    train descriptor (the closest). Returns ((M, 2) pairs (query, train), descriptor pairs compared)."""
    if len(query) == 0 or len(train) == 0:
        return np.zeros((0, 2), dtype=np.int64), 0
    order_t = np.argsort(train_nodes, kind="stable")
    sorted_nodes = train_nodes[order_t]
    start = np.searchsorted(sorted_nodes, query_nodes, side="left")
    count = np.searchsorted(sorted_nodes, query_nodes, side="right") - start
    total = int(count.sum())
    if total == 0:
        return np.zeros((0, 2), dtype=np.int64), 0
    qi = np.repeat(np.arange(len(query)), count)
    offsets = np.cumsum(count) - count
    ti = order_t[np.repeat(start, count) + (np.arange(total) - np.repeat(offsets, count))]
    dist = hamming(query[qi], train[ti])
    order = np.argsort(qi * 512 + dist, kind="stable")  # per query, closest first (dist <= 256)
    qi, ti, dist = qi[order], ti[order], dist[order]
    first = np.ones(total, dtype=bool)
    first[1:] = qi[1:] != qi[:-1]
    idx = np.nonzero(first)[0]
    second = np.full(len(idx), np.iinfo(np.int32).max, dtype=np.int64)
    has_second = (idx + 1 < total) & ~np.append(first[1:], True)[idx]
    second[has_second] = dist[idx[has_second] + 1]
    best = dist[idx].astype(np.int64)
    ok = (best <= max_hamming) & (best < ratio * second)
    q_ok, t_ok, d_ok = qi[idx][ok], ti[idx][ok], best[ok]
    # one query per train descriptor: the closest
    o = np.argsort(t_ok * 512 + d_ok, kind="stable")
    keep = np.ones(len(o), dtype=bool)
    keep[1:] = t_ok[o][1:] != t_ok[o][:-1]
    sel = np.sort(o[keep])
    return np.stack([q_ok[sel], t_ok[sel]], axis=1).astype(np.int64), total


def verify(
    query: StoredKeyframe, cand: StoredKeyframe, cfg: BackendConfig, score: float, work: LoopQueryWork
) -> LoopResult:
    """Geometric verification of one candidate."""
    res = LoopResult((query.agent_id, query.seq), (cand.agent_id, cand.seq), score, False, "")
    work.candidates_verified += 1
    if cfg.match_level > 0:
        pairs, compared = match_by_nodes(
            query.descriptors, query.desc_nodes, cand.descriptors, cand.desc_nodes, cfg.lowe_ratio, cfg.max_hamming
        )
    else:
        pairs = match_descriptors(query.descriptors, cand.descriptors, cfg.lowe_ratio, cfg.max_hamming)
        compared = len(query.descriptors) * len(cand.descriptors)
    work.descriptor_pairs += compared
    if len(pairs):
        pts3 = cand.points_cam[pairs[:, 1]]
        ok = np.isfinite(pts3).all(axis=1)
        pairs, pts3 = pairs[ok], pts3[ok]
    res.matches = len(pairs)
    if len(pairs) < cfg.min_inliers:
        return _rejected(res, f"{len(pairs)} matches with depth < {cfg.min_inliers}")
    work.matches += len(pairs)
    uv = query.keypoints_uv[pairs[:, 0]].astype(np.float64)
    cv2.setRNGSeed(cfg.seed)
    ok_pnp, rvec, tvec, inliers = cv2.solvePnPRansac(
        pts3.astype(np.float64),
        uv,
        query.intrinsics.matrix,
        None,
        iterationsCount=cfg.ransac_iterations,
        reprojectionError=cfg.ransac_reprojection_px,
        confidence=cfg.ransac_confidence,
    )
    n_in = 0 if inliers is None else len(inliers)
    work.ransac_iterations += ransac_iterations(n_in / len(pairs), cfg.ransac_confidence, cfg.ransac_iterations)
    res.inliers = n_in
    if not ok_pnp or n_in < cfg.min_inliers:
        return _rejected(res, f"{n_in} PnP inliers < {cfg.min_inliers}")
    work.pnp_inliers += n_in
    idx = inliers.ravel()
    rvec, tvec = cv2.solvePnPRefineLM(pts3[idx].astype(np.float64), uv[idx], query.intrinsics.matrix, None, rvec, tvec)
    rot, _ = cv2.Rodrigues(rvec)
    t_query_cand = np.eye(4)
    t_query_cand[:3, :3] = rot
    t_query_cand[:3, 3] = tvec.ravel()
    res.relative_pose = np.linalg.inv(t_query_cand)  # pose of the query camera in the candidate camera
    res.information, res.residual_sigma_px = pnp_information(
        pts3[idx].astype(np.float64), uv[idx], query.intrinsics.matrix, t_query_cand
    )
    res.accepted = True
    res.reason = "ok"
    return res


def _rejected(res: LoopResult, reason: str) -> LoopResult:
    res.reason = reason
    return res


class LoopDetector:
    def __init__(self, config: BackendConfig, keyframes: KeyframeDatabase, bow_db: BowDatabase) -> None:
        self.config = config
        self.keyframes = keyframes
        self.bow_db = bow_db

    def candidate_mask(self, query: StoredKeyframe) -> np.ndarray:
        cfg = self.config
        agent, seq, t, in_graph = self.keyframes.columns()
        same = agent == query.agent_id
        old_enough = (seq <= query.seq - cfg.min_keyframe_gap) & (t <= query.timestamp_s - cfg.min_time_gap_s)
        allowed = in_graph & np.where(same, old_enough, cfg.inter_agent_loops)
        allowed[query.entry] = False
        return allowed

    def query(self, query: StoredKeyframe, stages: StageLog | None = None) -> LoopQuery:
        """Candidates by BoW score, verified best first; `stages` gets the query's and the
        verification's work and CPU time as two stages."""
        cfg = self.config
        stages = stages if stages is not None else StageLog()
        out = LoopQuery()
        with stages.stage(Stage.LOOP_QUERY) as run:
            out.work.database_entries = len(self.keyframes)
            out.work.bow_words = len(query.bow)
            mask = self.candidate_mask(query)
            found = self.bow_db.query(query.bow, allowed=mask) if mask.any() else None
            if found is not None:
                out.work.bow_postings = found.postings_visited
                out.work.candidates_scored = len(found.entries)
            run.add(
                database_entries=out.work.database_entries,
                candidates_allowed=int(mask.sum()),
                bow_words=out.work.bow_words,
                bow_postings=out.work.bow_postings,
                candidates_scored=out.work.candidates_scored,
            )
        if found is None:
            return out
        done_agents: set[int] = set()
        verified = 0
        for entry, score in zip(found.entries.tolist(), found.scores.tolist(), strict=True):
            if score < cfg.min_score or verified >= cfg.max_candidates:
                break
            cand = self.keyframes.records[entry]
            if cand.agent_id in done_agents:
                continue
            verified += 1
            before = LoopQueryWork(**vars(out.work))
            with stages.stage(Stage.LOOP_VERIFY) as run:
                res = verify(query, cand, cfg, score, out.work)
                run.add(
                    query_descriptors=len(query.descriptors),
                    candidate_descriptors=len(cand.descriptors),
                    descriptor_pairs=out.work.descriptor_pairs - before.descriptor_pairs,
                    matches=out.work.matches - before.matches,
                    ransac_iterations=out.work.ransac_iterations - before.ransac_iterations,
                    pnp_inliers=out.work.pnp_inliers - before.pnp_inliers,
                )
            out.results.append(res)
            if res.accepted:
                done_agents.add(cand.agent_id)
                logger.debug(
                    "loop %s -> %s accepted: score %.3f, %d inliers, residual %.2f px",
                    res.query, res.candidate, score, res.inliers, res.residual_sigma_px,
                )
        return out
