"""TUM RGB-D layout reader: association as TUM's associate.py, intrinsics selection, lazy frames, files."""

import io

import cv2
import numpy as np
import pytest
import yaml
from evo.tools import file_interface
from hypothesis import given, settings
from hypothesis import strategies as st

from simulator.camera import TUM_DEFAULT, TUM_FR1, CameraIntrinsics
from simulator.errors import DataError
from simulator.world.tum import (
    TUM_FR1_DISTORTION,
    TumSequence,
    associate,
    read_file_list,
    read_tum_trajectory,
    write_tum_trajectory,
)


def associate_reference(first, second, offset=0.0, max_difference=0.02):
    """TUM's associate.py, verbatim in logic (O(N*M))."""
    first_keys = list(first)
    second_keys = list(second)
    potential = [(abs(a - (b + offset)), a, b) for a in first_keys for b in second_keys if abs(a - (b + offset)) < max_difference]
    potential.sort()
    matches = []
    for _, a, b in potential:
        if a in first_keys and b in second_keys:
            first_keys.remove(a)
            second_keys.remove(b)
            matches.append((a, b))
    matches.sort()
    return matches


@pytest.mark.parametrize(
    ("name", "reference"),
    [("fr1_desk_9", "associations_generated_by_tum_associate_py.txt"), ("fr1_rpy_100", "associations.txt")],
)
def test_association_matches_tum_associate_output(shared_data, name, reference):
    seq = TumSequence(shared_data / "tum" / name)
    expected = [line.split() for line in (seq.directory / reference).read_text().splitlines() if line.strip()]
    got = [(f"{f.timestamp_s:.6f}", f"rgb/{f.rgb_path.name}", f"{f.depth_timestamp_s:.6f}", f"depth/{f.depth_path.name}")
           for f in seq.frames]
    assert got == [tuple(e) for e in expected]


def test_association_on_full_lists_equals_reference(shared_data):
    d = shared_data / "tum" / "fr1_desk_9"
    rgb = read_file_list(d / "rgb_full_sequence_list.txt")
    depth = read_file_list(d / "depth_full_sequence_list.txt")
    assert associate(list(rgb), list(depth)) == associate_reference(rgb, depth)


@settings(max_examples=60, deadline=None)
@given(
    a=st.lists(st.integers(0, 3000), max_size=40, unique=True),
    b=st.lists(st.integers(0, 3000), max_size=40, unique=True),
    offset=st.sampled_from([0.0, 0.005, -0.01]),
)
def test_association_property_equals_reference(a, b, offset):
    first = [x / 1000.0 for x in a]  # millisecond grid: many exact ties in the differences
    second = [x / 1000.0 for x in b]
    assert associate(first, second, offset, 0.02) == associate_reference(first, second, offset, 0.02)


def test_real_fr1_sequence_frames_and_intrinsics(shared_data):
    seq = TumSequence(shared_data / "tum" / "fr1_rpy_100")
    assert len(seq) == 100
    assert seq.intrinsics == TUM_FR1
    np.testing.assert_allclose(seq.distortion, TUM_FR1_DISTORTION)
    assert seq.rolling_shutter_readout_s > 0
    assert seq.groundtruth_path is not None and seq.base_T_cam is None
    frame = seq[3]
    assert frame.index == 3 and frame.timestamp_s == seq.frames[3].timestamp_s
    assert frame.rgb.shape == (480, 640, 3) and frame.rgb.dtype == np.uint8
    assert frame.depth_m.shape == (480, 640) and frame.depth_m.dtype == np.float32
    raw = cv2.imread(str(seq.frames[3].depth_path), cv2.IMREAD_UNCHANGED)
    np.testing.assert_allclose(frame.depth_m, raw / 5000.0, rtol=1e-6)
    bgr = cv2.imread(str(seq.frames[3].rgb_path))
    np.testing.assert_array_equal(frame.rgb, bgr[:, :, ::-1])
    assert seq[-1].index == 99
    with pytest.raises(IndexError):
        seq[100]


def test_explicit_intrinsics_override(shared_data):
    custom = CameraIntrinsics(500.0, 500.0, 320.0, 240.0, 640, 480)
    seq = TumSequence(shared_data / "tum" / "fr1_desk_9", intrinsics=custom)
    assert seq.intrinsics == custom and seq.distortion is None


def write_sequence(root, n=4, camera=None, h=12, w=16, depth_offset_s=0.004):
    (root / "rgb").mkdir(parents=True)
    (root / "depth").mkdir()
    rgb_lines = ["# color images", "# file: synthetic", "# timestamp filename"]
    depth_lines = ["# depth maps", "# file: synthetic", "# timestamp filename"]
    for i in range(n):
        t = 100.0 + i / 10
        img = np.full((h, w, 3), (i, 2 * i, 3 * i), np.uint8)  # RGB
        cv2.imwrite(str(root / f"rgb/{t:.6f}.png"), img[:, :, ::-1])
        depth = np.full((h, w), 5000 + 1000 * i, np.uint16)
        td = t + depth_offset_s
        cv2.imwrite(str(root / f"depth/{td:.6f}.png"), depth)
        rgb_lines.append(f"{t:.6f} rgb/{t:.6f}.png")
        depth_lines.append(f"{td:.6f} depth/{td:.6f}.png")
    (root / "rgb.txt").write_text("\n".join(rgb_lines) + "\n")
    (root / "depth.txt").write_text("\n".join(depth_lines) + "\n")
    if camera is not None:
        (root / "camera.yaml").write_text(yaml.safe_dump(camera))
    return root


def test_rendered_layout_with_camera_yaml(tmp_path):
    base_T_cam = np.array([[0, 0, 1, 0.1], [-1, 0, 0, 0], [0, -1, 0, 0.3], [0, 0, 0, 1]], float)
    cam = {"fx": 20.0, "fy": 21.0, "cx": 8.0, "cy": 6.0, "width": 16, "height": 12, "depth_factor": 5000.0,
           "base_T_cam": base_T_cam.tolist()}
    seq = TumSequence(write_sequence(tmp_path / "seq", camera=cam))
    assert seq.intrinsics == CameraIntrinsics(20.0, 21.0, 8.0, 6.0, 16, 12, 5000.0)
    np.testing.assert_array_equal(seq.base_T_cam, base_T_cam)
    assert seq.distortion is None and seq.rolling_shutter_readout_s == 0.0
    frames = list(seq)
    assert [f.index for f in frames] == [0, 1, 2, 3]
    assert frames[2].rgb[0, 0].tolist() == [2, 4, 6]
    assert frames[2].depth_m[0, 0] == pytest.approx(1.4)


def test_non_fr1_without_yaml_uses_tum_default(tmp_path):
    seq = TumSequence(write_sequence(tmp_path / "plain"))
    assert seq.intrinsics == TUM_DEFAULT and seq.distortion is None


def test_frames_beyond_max_difference_are_dropped(tmp_path):
    with pytest.raises(DataError, match="no RGB and depth timestamps within"):
        TumSequence(write_sequence(tmp_path / "far", depth_offset_s=0.03))


def test_missing_directory_and_lists(tmp_path):
    with pytest.raises(DataError, match="sequence directory not found"):
        TumSequence(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataError, match=r"missing rgb\.txt"):
        TumSequence(tmp_path / "empty")


@pytest.mark.parametrize(
    ("camera", "message"),
    [
        ({"fx": 1.0}, "missing keys fy, cx, cy, width, height"),
        ({"fx": "a", "fy": 1, "cx": 1, "cy": 1, "width": 1, "height": 1}, "bad intrinsics value"),
        ({"fx": 1, "fy": 1, "cx": 1, "cy": 1, "width": 1, "height": 1, "base_T_cam": [[1, 0], [0, 1]]}, "must be 4x4"),
        ({"fx": 1, "fy": 1, "cx": 1, "cy": 1, "width": 1, "height": 1, "distortion": [0.1]}, "4, 5 or 8 coefficients"),
        ({"fx": 1, "fy": 1, "cx": 1, "cy": 1, "width": 1, "height": 1, "rolling_shutter_readout_s": -1}, ">= 0"),
        ([1, 2], "expected a mapping"),
    ],
)
def test_bad_camera_yaml(tmp_path, camera, message):
    with pytest.raises(DataError, match=message):
        TumSequence(write_sequence(tmp_path / "bad", camera=camera))


def test_unreadable_frame_is_a_data_error(tmp_path):
    seq = TumSequence(write_sequence(tmp_path / "s"))
    seq.frames[1].rgb_path.unlink()
    with pytest.raises(DataError, match="cannot read RGB image"):
        seq[1]
    seq.frames[2].depth_path.write_bytes(b"not a png")
    with pytest.raises(DataError, match="cannot read depth image"):
        seq[2]


def test_bad_timestamp_line(tmp_path):
    p = tmp_path / "rgb.txt"
    p.write_text("# header\nabc rgb/x.png\n")
    with pytest.raises(DataError, match="bad timestamp"):
        read_file_list(p)


def random_poses(n, seed=0):
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, :3] = Rotation.random(n, random_state=seed).as_matrix()
    poses[:, :3, 3] = rng.normal(size=(n, 3))
    return poses


def test_trajectory_round_trip_and_evo_reads_it(tmp_path):
    stamps = 1305031229.5 + np.arange(20) * 0.0333
    poses = random_poses(20)
    path = tmp_path / "traj.tum"
    write_tum_trajectory(path, stamps, poses)
    t2, p2 = read_tum_trajectory(path)
    np.testing.assert_allclose(t2, stamps, atol=1e-6)
    np.testing.assert_allclose(p2, poses, atol=1e-6)
    traj = file_interface.read_tum_trajectory_file(io.StringIO(path.read_text()))
    np.testing.assert_allclose(np.array(traj.poses_se3), poses, atol=1e-6)


def test_reads_real_groundtruth(shared_data):
    stamps, poses = read_tum_trajectory(shared_data / "tum" / "fr1_desk_9" / "groundtruth.txt")
    assert len(stamps) == 2335 and np.all(np.diff(stamps) > 0)
    np.testing.assert_allclose(poses[:, :3, :3] @ poses[:, :3, :3].transpose(0, 2, 1), np.tile(np.eye(3), (len(poses), 1, 1)), atol=1e-6)
