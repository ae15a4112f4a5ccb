"""APE and RPE with evo: SE(3) Umeyama alignment, association by image timestamp."""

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
