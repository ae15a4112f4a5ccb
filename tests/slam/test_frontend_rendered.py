"""Edge frontend on a rendered sequence (pybullet, TUM layout): APE <= 1 % of the path length."""

import numpy as np
import pytest
import yaml
from evo.core import metrics, sync
from evo.core.trajectory import PoseTrajectory3D
from evo.tools import file_interface

from simulator.slam.frontend_config import FrontendConfig
from simulator.system.sequence_vo import run_vo

SCENE = {
    "name": "frontend_room",
    "size_m": [8.0, 8.0],
    "texture_seed": 7,
    "texture_px_per_m": 40,
    "floor_px_per_m": 20,
    "boxes": [{"center_m": [1.5, 1.5], "size_m": [0.8, 0.8, 0.8]}],
    "cylinders": [{"center_m": [-1.5, -1.0], "radius_m": 0.3, "height_m": 1.2}],
    "boards": [{"center_m": [3.2, -1.0], "yaw_deg": 0}],
}


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    from simulator.world.config import WorldConfig
    from simulator.world.recording import record_world

    mp = pytest.MonkeyPatch()
    mp.setenv("SLAMSIM_CACHE", str(tmp_path_factory.getbasetemp() / "frontend-render-cache"))
    scene_path = tmp_path_factory.mktemp("scenes") / "frontend_room.yaml"
    scene_path.write_text(yaml.safe_dump(SCENE))
    world = WorldConfig.model_validate(
        {
            "scene": str(scene_path),
            "camera": {"width": 320, "height": 240, "rate_hz": 10.0},
            "robots": [{"waypoints_m": [[-2.0, -2.5], [1.5, -2.5], [1.5, 0.5]], "loop": False, "speed_mps": 0.3,
                        "turn_rate_dps": 30.0}],
        }
    )
    try:
        seq = record_world(world, duration_s=16.0, seed=5, progress=False, processes=1)[0]
    finally:
        mp.undo()
    return seq.path


def test_rendered_ape_below_one_percent_of_path(rendered):
    result = run_vo(rendered, FrontendConfig())
    assert result.n_lost == 0
    gt = file_interface.read_tum_trajectory_file(str(rendered / "groundtruth.txt"))
    est = PoseTrajectory3D(poses_se3=list(result.poses), timestamps=result.timestamps_s)
    gt, est = sync.associate_trajectories(gt, est, max_diff=0.01)
    est.align(gt, correct_scale=False)
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((gt, est))
    rmse = float(ape.get_statistic(metrics.StatisticsType.rmse))
    path_length = float(np.sum(np.linalg.norm(np.diff(gt.positions_xyz, axis=0), axis=1)))
    assert path_length > 3.0
    assert rmse <= 0.01 * path_length, f"APE RMSE {rmse:.4f} m on a {path_length:.2f} m path"


@pytest.mark.parametrize(("every", "rate_hz", "max_ratio"), [(1, 10.0, 0.6), (2, 5.0, 0.8)])
def test_rendered_with_depth_noise_beats_the_naive_baseline(rendered, naive_pnp, every, rate_hz, max_ratio):
    """Kinect-like depth noise (the world's default), 10 Hz and every other frame (5 Hz): the frontend's APE
    <= 0.6x / 0.8x the naive frame-to-frame PnP's, and its per-frame RPE no worse."""
    from simulator.slam.trajectory_eval import ape_rmse, read_groundtruth, rpe_rmse
    from simulator.world.tum import TumSequence

    seq = TumSequence(rendered)
    frames = list(range(0, len(seq), every))
    assert np.median(np.diff(seq.timestamps_s[frames])) == pytest.approx(1.0 / rate_hz)
    vo = run_vo(rendered, FrontendConfig(), frame_indices=frames)
    naive = naive_pnp(seq, frames, initial_pose=vo.poses[0])
    gt = read_groundtruth(seq.groundtruth_path)
    fe_ape, naive_ape = ape_rmse(gt, vo.timestamps_s, vo.poses), ape_rmse(gt, naive.timestamps_s, naive.poses)
    assert vo.n_lost == 0
    assert fe_ape <= max_ratio * naive_ape, f"frontend {fe_ape:.4f} m, naive {naive_ape:.4f} m"
    assert rpe_rmse(gt, vo.timestamps_s, vo.poses) <= rpe_rmse(gt, naive.timestamps_s, naive.poses)


def test_cloud_on_the_rendered_run(rendered, shared_data):
    """The cloud's keyframe trajectory (covisibility edges, every keyframe delivered): within 1 % of the path
    and not worse than the edge's keyframe poses by more than 10 %."""
    from simulator.slam.backend import CloudBackend
    from simulator.slam.backend_config import BackendConfig
    from simulator.slam.trajectory_eval import ape_rmse, read_groundtruth
    from simulator.slam.vocabulary import load_dbow2

    vo = run_vo(rendered, FrontendConfig(), keep_keyframes=True)
    gt = read_groundtruth(rendered / "groundtruth.txt")
    backend = CloudBackend(BackendConfig(), load_dbow2(shared_data / "vocabulary" / "small_voc.yml.gz"))
    edges = sum(backend.process(kf).work.covis_edges for kf in vo.keyframes)
    poses = backend.optimized_poses(0)
    seqs = sorted(poses)
    cloud = ape_rmse(gt, np.array([poses[s][0] for s in seqs]), np.array([poses[s][1] for s in seqs]))
    edge = ape_rmse(gt, np.array([k.timestamp_s for k in vo.keyframes]), np.array([k.pose_world_cam for k in vo.keyframes]))
    path_length = float(np.sum(np.linalg.norm(np.diff(gt.positions_xyz, axis=0), axis=1)))
    print(f"cloud {cloud:.4f} m, edge at keyframes {edge:.4f} m, {edges} covisibility edges, path {path_length:.2f} m")
    assert edges >= len(vo.keyframes) - 1
    assert cloud <= 0.01 * path_length
    assert cloud <= 1.1 * edge
