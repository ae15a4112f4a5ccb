"""Fig. 12's claim on rendered frames with a known odometry drift: with the agents' frames tied by their
known start poses, loop closure off fuses the drifting odometry (walls seen twice: ghost cells), loop
closure on corrects it before the maps are rebuilt.

Two robots drive out and back along the basic scene's south corridor (320 x 240, 45 s), so each sees its
start again facing the same way (intra-agent loops) and both see the same walls (inter-agent loops).
Their edge odometry is the true pose turned about the agent's start by 1 degree per second (a heading
bias, 35 degrees by the revisit): real frames, real loop detection, pose graph, occupancy grids, fusion
and the ground-truth scores, with a drift large enough to decide the comparison without a weak frontend.
The full system with the frontend's own drift is `scenarios/sweeps/loop_closure.yaml` (Fig. 12).
"""

import math

import cv2
import numpy as np
import pytest

from simulator.slam.backend import CloudBackend, RobotGeometry
from simulator.slam.backend_config import BackendConfig
from simulator.slam.depth_scan import heading_rad
from simulator.slam.fusion import transform_grid_2d
from simulator.slam.keyframe import Keyframe
from simulator.slam.map_io import SAVE_FREE_BELOW, SAVE_OCCUPIED_ABOVE
from simulator.slam.map_metrics import Raster, observable, score_map
from simulator.slam.vocabulary import orb_descriptors, train_vocabulary
from simulator.world.config import WorldConfig
from simulator.world.map_truth import truth_raster
from simulator.world.scene_spec import load_scene
from simulator.world.tum import TumSequence, read_tum_trajectory

pytestmark = pytest.mark.slow

DURATION_S = 45.0
DRIFT_RAD_PER_S = math.radians(1.0)
KEYFRAME_EVERY = 5  # frames (0.5 s)
WORLD = {
    "scene": "basic",
    "camera": {"width": 320, "height": 240, "rate_hz": 10.0, "mount": {"height_m": 0.45, "pitch_deg": 5.0}},
    "robots": [
        {"waypoints_m": [[-5.25, -5.25], [-1.75, -5.25]], "speed_mps": 0.35},
        {"waypoints_m": [[-4.25, -5.25], [-0.75, -5.25]], "speed_mps": 0.35},
    ],
}
# The backend is told how bad this odometry is (8.7 mrad of heading and up to 3 cm per keyframe, not the
# VO's 1 mrad and 4 mm), and registers no covisibility edges: they would measure the frames' true motion
# and undo the injected drift, which lives in the odometry alone.
CONFIG = dict(max_range_m=7.0, z_min_m=0.1, anchoring="known_initial_poses", odom_sigma_rot_rad=0.01,
              odom_sigma_trans_m=0.02, covisibility=False)


def yaw(angle: float) -> np.ndarray:
    t = np.eye(4)
    c, s = math.cos(angle), math.sin(angle)
    t[:2, :2] = [[c, -s], [s, c]]
    return t


@pytest.fixture(scope="module")
def setting():
    from simulator.world.recording import record_world

    world = WorldConfig.model_validate(WORLD)
    recorded = sorted(record_world(world, DURATION_S, 11, progress=False, processes=1), key=lambda r: r.agent_id)
    keyframes, truth_poses, odom_frames = [], {}, {}
    for rec in recorded:
        seq = TumSequence(rec.path)
        stamps, gt = read_tum_trajectory(rec.path / "groundtruth.txt")
        world_T_odom = gt[0] @ np.linalg.inv(seq.base_T_cam)  # the spawn pose: odometry starts at the mount
        odom_frames[rec.agent_id] = world_T_odom
        truth_poses[rec.agent_id] = gt[::KEYFRAME_EVERY]
        for n, i in enumerate(range(0, len(seq), KEYFRAME_EVERY)):
            frame = seq[i]
            edge = yaw(DRIFT_RAD_PER_S * (stamps[i] - stamps[0])) @ np.linalg.inv(world_T_odom) @ gt[i]
            uv, desc = orb_descriptors(cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2GRAY), 1000)
            keyframes.append(Keyframe(rec.agent_id, n, frame.timestamp_s, seq.intrinsics, edge, frame.rgb,
                                      frame.depth_m, uv, desc))
    keyframes.sort(key=lambda k: (k.timestamp_s, k.agent_id))
    vocabulary = train_vocabulary([k.descriptors for k in keyframes[::2]], k=10, depth=4, seed=0)
    global_T_world = np.linalg.inv(odom_frames[0])
    robots = RobotGeometry({a: global_T_world @ f for a, f in odom_frames.items()}, seq.base_T_cam)
    return keyframes, vocabulary, robots, truth_poses, odom_frames[0], seq.intrinsics


def fused_scores(setting, loop_closure: bool) -> tuple[dict, CloudBackend]:
    keyframes, vocabulary, robots, truth_poses, world_T_global, intr = setting
    cfg = BackendConfig(**CONFIG, loop_closure=loop_closure)
    backend = CloudBackend(cfg, vocabulary, robots)
    for kf in keyframes:
        backend.process(kf)
    truth = truth_raster(load_scene("basic"), cfg.resolution_m, cfg.z_min_m, cfg.z_max_m)
    raster = Raster(truth.occupied, truth.origin_cell)
    poses = np.concatenate(list(truth_poses.values()))
    free, surface = observable(raster, cfg.resolution_m, poses[:, :2, 3], np.array([heading_rad(p) for p in poses]),
                               math.atan(intr.width / 2 / intr.fx), cfg.max_range_m)
    fused = backend.fused_grid()
    theta = math.atan2(world_T_global[1, 0], world_T_global[0, 0])
    prob, origin = transform_grid_2d(fused.prob, fused.resolution_m, fused.origin_xy, theta,
                                     (world_T_global[0, 3], world_T_global[1, 3]), cfg.p_unknown)
    placed = Raster(prob, (round(origin[0] / cfg.resolution_m), round(origin[1] / cfg.resolution_m)))
    score = score_map(placed, raster, free, surface, cfg.resolution_m, SAVE_OCCUPIED_ABOVE, SAVE_FREE_BELOW,
                      cfg.p_unknown)
    return score.as_dict(), backend


def test_without_loop_closure_the_fused_map_of_drifting_odometry_has_more_ghost_cells(setting):
    off, off_backend = fused_scores(setting, loop_closure=False)
    on, on_backend = fused_scores(setting, loop_closure=True)
    assert off_backend.fused_agents() == on_backend.fused_agents() == [0, 1]  # fused from the start either way
    assert off_backend.loops_accepted == {"intra": 0, "inter": 0}
    assert on_backend.loops_accepted["intra"] > 0 and on_backend.loops_accepted["inter"] > 0
    # measured: ghost share 0.52 off / 0.002 on, occupied precision 0.33 / 0.97
    assert off["ghost_share"] > 0.05  # walls seen up to 35 degrees apart
    assert on["ghost_share"] < 0.25 * off["ghost_share"]
    assert on["occupied_precision"] > off["occupied_precision"] + 0.1
