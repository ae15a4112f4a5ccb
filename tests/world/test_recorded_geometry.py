"""What a recording says (intrinsics, groundtruth poses, depth PNGs) agrees with the scene's geometry."""

from pathlib import Path

import numpy as np
import pytest
import yaml
from evo.tools import file_interface
from scipy.spatial.transform import Rotation

from simulator.world.config import DepthNoiseConfig, WorldConfig
from simulator.world.noise import noisy_depth, quantize_depth
from simulator.world.recording import record_world
from simulator.world.tum import TumSequence


@pytest.fixture(autouse=True)
def _world_cache(tmp_path_factory, monkeypatch):
    """Frames and textures go to one temporary cache shared by the world tests (not .cache/)."""
    monkeypatch.setenv("SLAMSIM_CACHE", str(tmp_path_factory.getbasetemp() / "world-cache"))


BOX_NEAR_X = 2.5  # near face of the box, spanning y in [0.1, 1.1], z in [0, 0.8]
# Its top left corner as the robot (at y = 0, eye height 0.45 m) sees it: the faces meeting there
# (top, and the side at y = 1.1) are turned away, so the corner is a silhouette corner.
CORNER = np.array([BOX_NEAR_X, 1.1, 0.8])
WALL_FACE_X = 5.9

SCENE = {
    "name": "corner_test",
    "size_m": [12.0, 12.0],
    "outer_walls": False,
    "texture_px_per_m": 30,
    "floor_px_per_m": 10,
    "walls": [{"from_m": [6.0, -6.0], "to_m": [6.0, 6.0], "height_m": 4.0}],
    "boxes": [{"center_m": [3.0, 0.6], "size_m": [1.0, 1.0, 0.8]}],
}


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    scene_path = tmp_path_factory.mktemp("scenes") / "corner_test.yaml"
    scene_path.write_text(yaml.safe_dump(SCENE))
    world = WorldConfig.model_validate(
        {
            "scene": str(scene_path),
            "camera": {"width": 160, "height": 120, "fx": 140.0, "fy": 138.0, "cx": 80.3, "cy": 58.7},
            "depth_noise": {"enabled": False},
            "robots": [{"waypoints_m": [[0.0, 0.0], [1.5, 0.0]], "loop": False, "speed_mps": 0.5}],
        }
    )
    seq = record_world(world, duration_s=1.5, seed=1, progress=False, processes=1)[0]
    return TumSequence(seq.path), file_interface.read_tum_trajectory_file(str(seq.path / "groundtruth.txt"))


def _poses(traj):
    for t, q_wxyz in zip(traj.positions_xyz, traj.orientations_quat_wxyz, strict=True):
        T = np.eye(4)
        T[:3, :3] = Rotation.from_quat(np.roll(q_wxyz, -1)).as_matrix()
        T[:3, 3] = t
        yield T


def test_corner_projects_to_predicted_pixel(recording):
    sequence, traj = recording
    k = sequence.intrinsics
    checked = 0
    for i, world_T_cam in enumerate(_poses(traj)):
        p_cam = (np.linalg.inv(world_T_cam) @ np.append(CORNER, 1.0))[:3]
        u, v = k.project(p_cam[None])[0]
        if min(u % 1.0, 1.0 - u % 1.0) < 0.05 or min(v % 1.0, 1.0 - v % 1.0) < 0.05:
            continue  # the corner sits on a pixel boundary: either side is right
        box = (sequence[i].depth_m > 0) & (sequence[i].depth_m < 4.0)  # near box vs the far wall
        row, col = int(np.ceil(v)) + 3, int(np.ceil(u)) + 3  # just inside the box face
        assert box[row, col], f"frame {i}: pixel ({col}, {row}) should be on the box face"
        # along a row through the face, the box starts at the first pixel centre right of u
        first_box_col = int(np.argmax(box[row]))
        assert first_box_col == int(np.ceil(u)), f"frame {i}: edge at column {first_box_col}, predicted u={u:.2f}"
        # down a column through the face, the box starts at the first pixel centre below v
        first_box_row = int(np.argmax(box[:, col]))
        assert first_box_row == int(np.ceil(v)), f"frame {i}: edge at row {first_box_row}, predicted v={v:.2f}"
        checked += 1
    assert checked >= 8


def test_recorded_depth_matches_planes_within_1mm(recording):
    sequence, traj = recording
    k = sequence.intrinsics
    v, u = np.mgrid[0 : k.height, 0 : k.width].astype(np.float64)
    rays = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u)], axis=-1)
    for i, world_T_cam in enumerate(_poses(traj)):
        if i % 5:
            continue
        R, t = world_T_cam[:3, :3], world_T_cam[:3, 3]
        dirs = rays @ R.T
        depth = sequence[i].depth_m
        for plane_x, band in ((BOX_NEAR_X, (0.0, 4.0)), (WALL_FACE_X, (4.0, 8.0))):
            z = (plane_x - t[0]) / dirs[..., 0]
            hit = t + z[..., None] * dirs
            if plane_x == BOX_NEAR_X:
                inside = (hit[..., 1] > 0.12) & (hit[..., 1] < 1.08) & (hit[..., 2] > 0.02) & (hit[..., 2] < 0.78)
            else:
                inside = (hit[..., 2] > 0.02) & (np.abs(hit[..., 1] - 0.6) > 0.6) & (hit[..., 2] < 3.98)
            sel = inside & (depth > band[0]) & (depth < band[1])
            assert sel.sum() > 100
            assert np.abs(depth[sel] - z[sel]).max() < 1e-3


def test_depth_noise_is_kinect_like():
    rng = np.random.default_rng(0)
    cfg = DepthNoiseConfig(k_per_m=0.002)
    ideal = np.full((200, 200), 3.0)
    noisy = noisy_depth(ideal, cfg, rng)
    assert np.std(noisy - ideal) == pytest.approx(0.002 * 9.0, rel=0.03)
    assert abs(np.mean(noisy - ideal)) < 5e-4
    far = noisy_depth(np.array([0.1, 9.0, np.inf, 2.0]), DepthNoiseConfig(enabled=False), rng)
    assert far.tolist() == [0.0, 0.0, 0.0, 2.0]  # range-gated even without noise
    q = quantize_depth(np.array([1.0, 0.0, 20.0, 1.00009]), 5000.0)
    assert q.dtype == np.uint16 and q.tolist() == [5000, 0, 0, 5000]


def test_sequence_dirs_hold_only_the_tum_layout(recording):
    sequence, _ = recording
    names = {p.name for p in Path(sequence.directory).iterdir()}
    assert names == {"rgb", "depth", "rgb.txt", "depth.txt", "groundtruth.txt", "camera.yaml", "manifest.json"}
