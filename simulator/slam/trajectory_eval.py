"""APE and RPE with evo: SE(3) Umeyama alignment, association by image timestamp; per agent, or one
alignment for all agents together (collaborative APE)."""

import copy
import logging
from pathlib import Path

import numpy as np
from evo.core import metrics, sync
from evo.core.geometry import GeometryException
from evo.core.trajectory import PoseTrajectory3D
from evo.tools import file_interface

log = logging.getLogger(__name__)

MAX_DIFF_S = 0.02  # TUM's association tolerance


def read_groundtruth(path: Path) -> PoseTrajectory3D:
    return file_interface.read_tum_trajectory_file(str(path))


def trajectory(timestamps_s: np.ndarray, poses: np.ndarray) -> PoseTrajectory3D:
    return PoseTrajectory3D(poses_se3=[np.asarray(p) for p in poses], timestamps=np.asarray(timestamps_s))


def _associated(
    reference: PoseTrajectory3D, estimate: PoseTrajectory3D
) -> tuple[PoseTrajectory3D, PoseTrajectory3D] | None:
    try:
        ref, est = sync.associate_trajectories(reference, estimate, max_diff=MAX_DIFF_S)
    except sync.SyncException:
        return None
    if ref.num_poses < 3:
        return None
    return ref, est


def ape_rmse(reference: PoseTrajectory3D, timestamps_s: np.ndarray, poses: np.ndarray) -> float | None:
    """APE (translation) RMSE after SE(3) alignment, as `evo_ape tum ref est -a`; None if < 3 poses match."""
    pair = _associated(reference, trajectory(timestamps_s, poses))
    if pair is None:
        return None
    ref, est = pair
    est = copy.deepcopy(est)
    try:
        est.align(ref, correct_scale=False)
    except GeometryException:  # a straight or in-place path: Umeyama is ill-posed, align the first poses
        log.info("degenerate trajectory for SE(3) alignment; aligning the origins instead")
        est.align_origin(ref)
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((ref, est))
    return float(ape.get_statistic(metrics.StatisticsType.rmse))


def rpe_rmse(reference: PoseTrajectory3D, timestamps_s: np.ndarray, poses: np.ndarray, delta: int = 1) -> float | None:
    """RPE (translation) RMSE between consecutive associated poses, as `evo_rpe tum ref est`."""
    pair = _associated(reference, trajectory(timestamps_s, poses))
    if pair is None or pair[0].num_poses <= delta:
        return None
    rpe = metrics.RPE(metrics.PoseRelation.translation_part, delta=delta, delta_unit=metrics.Unit.frames)
    rpe.process_data(pair)
    return float(rpe.get_statistic(metrics.StatisticsType.rmse))


def combined_rmse(values: list[float | None]) -> float | None:
    """The paper's overall RMSE: root mean square of the per-agent RMSEs that exist."""
    present = [v for v in values if v is not None]
    if not present:
        return None
    return float(np.sqrt(np.mean(np.square(present))))


def collaborative_ape(
    agents: list[tuple[PoseTrajectory3D, np.ndarray, np.ndarray]],
) -> tuple[float | None, list[float | None]]:
    """Collaborative APE: every agent's (reference, timestamps_s, poses) associated by image timestamp as
    in `ape_rmse`, then ONE SE(3) alignment (evo's Umeyama) of all agents' estimates together, so errors
    between the agents' frames count. Returns (root mean square of the per-agent RMSEs, as the paper's
    overall figure; the per-agent translation RMSEs under the shared alignment), None where < 3 poses match."""
    pairs = [_associated(ref, trajectory(t, p)) for ref, t, p in agents]
    present = [pair for pair in pairs if pair is not None]
    if not present:
        return None, [None] * len(agents)
    # One trajectory of all agents' poses in turn; timestamps stay per agent (alignment ignores them).
    ref_all = PoseTrajectory3D(
        poses_se3=[p for ref, _ in present for p in ref.poses_se3],
        timestamps=np.arange(sum(ref.num_poses for ref, _ in present), dtype=np.float64),
    )
    est_all = PoseTrajectory3D(
        poses_se3=[p for _, est in present for p in est.poses_se3],
        timestamps=np.arange(ref_all.num_poses, dtype=np.float64),
    )
    try:
        est_all.align(ref_all, correct_scale=False)  # in place
    except GeometryException:
        log.info("degenerate joint trajectory for SE(3) alignment; aligning the origins instead")
        est_all.align_origin(ref_all)
    per_agent: list[float | None] = []
    start = 0
    for pair in pairs:
        if pair is None:
            per_agent.append(None)
            continue
        ref, _ = pair
        n = ref.num_poses
        est = PoseTrajectory3D(poses_se3=est_all.poses_se3[start : start + n], timestamps=ref.timestamps)
        start += n
        ape = metrics.APE(metrics.PoseRelation.translation_part)
        ape.process_data((ref, est))
        per_agent.append(float(ape.get_statistic(metrics.StatisticsType.rmse)))
    return combined_rmse(per_agent), per_agent
