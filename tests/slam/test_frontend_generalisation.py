"""The frontend on data it was not tuned on (issue 15): one set of defaults for every sequence, constants
from the camera model, skipped frames, and the naive frame-to-frame PnP baseline as the reference."""

import inspect
import re

import numpy as np
import yaml

import simulator.slam.features
import simulator.slam.frontend
import simulator.slam.frontend_config
import simulator.slam.keyframe_selection
import simulator.slam.local_map
import simulator.slam.matching
import simulator.slam.measurements
import simulator.slam.pose
from simulator.camera import KINECT_V1_RGB_READOUT_S, TUM_FR1
from simulator.slam.frontend_config import FrontendConfig
from simulator.slam.measurements import rolling_shutter_correct
from simulator.slam.trajectory_eval import ape_rmse, read_groundtruth
from simulator.system.sequence_vo import frontend_for_sequence, run_vo
from simulator.world.tum import TumSequence

FRONTEND_MODULES = [
    simulator.slam.frontend, simulator.slam.frontend_config, simulator.slam.features, simulator.slam.matching,
    simulator.slam.local_map, simulator.slam.keyframe_selection, simulator.slam.measurements, simulator.slam.pose,
]


def pinhole_copy(src, dst):
    """A rendered-style copy of the first frames of a TUM sequence: camera.yaml, no distortion, no readout."""
    seq = TumSequence(src)
    (dst / "rgb").mkdir(parents=True)
    (dst / "depth").mkdir()
    rgb, depth = ["# rgb"], ["# depth"]
    for ref in seq.frames[:3]:
        (dst / "rgb" / ref.rgb_path.name).write_bytes(ref.rgb_path.read_bytes())
        (dst / "depth" / ref.depth_path.name).write_bytes(ref.depth_path.read_bytes())
        rgb.append(f"{ref.timestamp_s:.6f} rgb/{ref.rgb_path.name}")
        depth.append(f"{ref.depth_timestamp_s:.6f} depth/{ref.depth_path.name}")
    (dst / "rgb.txt").write_text("\n".join(rgb) + "\n")
    (dst / "depth.txt").write_text("\n".join(depth) + "\n")
    cam = {"fx": 525.0, "fy": 525.0, "cx": 319.5, "cy": 239.5, "width": 640, "height": 480}
    (dst / "camera.yaml").write_text(yaml.safe_dump(cam))
    return dst


def test_frontend_defaults_are_the_same_for_every_sequence(shared_data, tmp_path):
    """Every sequence gets FrontendConfig() unchanged; what differs comes from the camera model alone: the
    Kinect's spec readout and TUM's published distortion for both fr1 sequences, nothing for a pinhole."""
    tum = shared_data / "tum"
    rendered = pinhole_copy(tum / "fr1_desk_9", tmp_path / "rendered")
    built = {p.name: frontend_for_sequence(TumSequence(p), FrontendConfig()) for p in
             (tum / "fr1_rpy_100", tum / "fr1_desk_9", rendered)}
    for fe in built.values():
        assert fe.config == FrontendConfig()
    rpy, desk, pinhole = built["fr1_rpy_100"], built["fr1_desk_9"], built["rendered"]
    assert rpy.rolling_shutter_readout_s == desk.rolling_shutter_readout_s == KINECT_V1_RGB_READOUT_S
    assert abs(KINECT_V1_RGB_READOUT_S - 1 / 30) < 1e-12  # the 30 Hz camera's frame period, not a fit
    np.testing.assert_array_equal(rpy.distortion, desk.distortion)
    assert rpy.intrinsics == desk.intrinsics == TUM_FR1
    assert pinhole.rolling_shutter_readout_s == 0.0 and pinhole.distortion is None


def test_no_sequence_named_in_the_frontend_code():
    """No constant of the frontend refers to a particular sequence (as the fitted fr1_rpy_100 readout did)."""
    pattern = re.compile(r"fr[123]_|freiburg|rpy|desk|basic_2agents|extended_2agents", re.IGNORECASE)
    for module in FRONTEND_MODULES:
        hits = [ln for ln in inspect.getsource(module).splitlines() if pattern.search(ln)]
        assert not hits, f"{module.__name__}: {hits}"


def test_rolling_shutter_translation_needs_depth():
    """A pure sideways motion shifts rows by delta/dt * t/z in bearing units; without depth nothing moves."""
    K = TUM_FR1.matrix
    uv = np.array([[320.0, 0.0], [320.0, 480.0]], np.float32)
    motion = np.eye(4)
    motion[0, 3] = 0.01  # 1 cm per frame along x
    out = rolling_shutter_correct(uv, K, 480, 0.03, motion, 0.03, np.array([1.0, 2.0]))
    # top row: delta = -readout/2 -> -0.5 frame; bottom: +0.5 frame; shift = f * frac * t / z
    np.testing.assert_allclose(out[:, 0] - uv[:, 0], [-0.5 * K[0, 0] * 0.01, 0.5 * K[0, 0] * 0.01 / 2], atol=1e-3)
    np.testing.assert_allclose(rolling_shutter_correct(uv, K, 480, 0.03, motion, 0.03), uv, atol=1e-4)


def test_fr1_rpy_100_at_15hz_beats_the_naive_baseline(shared_data, naive_pnp):
    """Every other frame of the shared sequence (15 Hz): the frontend's APE <= 0.8x the naive PnP's."""
    path = shared_data / "tum" / "fr1_rpy_100"
    seq = TumSequence(path)
    frames = list(range(0, len(seq), 2))
    vo = run_vo(path, FrontendConfig(), frame_indices=frames)
    naive = naive_pnp(seq, frames, initial_pose=vo.poses[0])
    gt = read_groundtruth(seq.groundtruth_path)
    fe_ape = ape_rmse(gt, vo.timestamps_s, vo.poses)
    naive_ape = ape_rmse(gt, naive.timestamps_s, naive.poses)
    assert vo.n_lost == 0 and len(vo.frames) == 50
    assert fe_ape <= 0.8 * naive_ape, f"frontend {fe_ape:.4f} m, naive {naive_ape:.4f} m"


def test_skipped_frames_are_tracked_as_given(shared_data):
    """An irregular subset (as a loaded real-time edge drops frames): the frontend runs on exactly those."""
    path = shared_data / "tum" / "fr1_rpy_100"
    frames = [0, 1, 2, 5, 6, 9, 13, 14, 15, 19, 24, 25, 26, 27, 31, 36, 37, 40]
    vo = run_vo(path, FrontendConfig(), frame_indices=frames)
    seq = TumSequence(path)
    np.testing.assert_array_equal(vo.timestamps_s, seq.timestamps_s[frames])
    assert vo.n_lost == 0
    assert ape_rmse(read_groundtruth(seq.groundtruth_path), vo.timestamps_s, vo.poses) <= 0.03
