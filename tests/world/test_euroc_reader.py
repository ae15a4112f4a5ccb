"""The EuRoC ASL stereo reader on the real V1_01 clip (../shared/data/euroc): calibration, rectification,
ground truth in the body frame, and one-line errors for bad calibration and image lists."""

import shutil

import cv2
import numpy as np
import pytest
import yaml

from simulator.camera import CameraType
from simulator.errors import DataError
from simulator.world.euroc import StereoSequence, read_image_list, read_sensor_yaml
from simulator.world.groundtruth import GroundTruthFrame, read_tum_groundtruth
from simulator.world.sequences import open_sequence, sequence_groundtruth
from simulator.world.tum import TumSequence


@pytest.fixture(scope="module")
def clip(shared_data):
    return shared_data / "euroc" / "V1_01_micro"


@pytest.fixture(scope="module")
def seq(clip):
    return StereoSequence(clip)


def _row_offsets(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """|v_left - v_right| of cross-checked ORB matches (OpenCV's own, independent of slam.stereo)."""
    orb = cv2.ORB.create(1000)
    kl, dl = orb.detectAndCompute(left, None)
    kr, dr = orb.detectAndCompute(right, None)
    matches = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True).match(dl, dr)
    dv = np.array([kl[m.queryIdx].pt[1] - kr[m.trainIdx].pt[1] for m in matches])
    return np.abs(dv[np.abs(dv) < 20])  # gross mismatches out


def test_the_clip_is_95_rectified_grey_pairs(seq, clip):
    assert len(seq) == 95 and seq.camera_type is CameraType.STEREO
    assert seq.timestamps_s[0] == pytest.approx(1403715273.262143) and seq.timestamps_s[-1] == pytest.approx(
        1403715277.962143)
    frame = seq[94]
    assert frame.rgb.shape == frame.right.shape == (480, 752) and frame.rgb.dtype == np.uint8
    assert frame.depth_m is None and seq.distortion is None
    # the baseline is the distance between the two cameras' T_BS origins (rectification keeps it)
    t0 = np.array(yaml.safe_load((clip / "mav0/cam0/sensor.yaml").read_text().split("\n", 1)[1])["T_BS"]["data"])
    t1 = np.array(yaml.safe_load((clip / "mav0/cam1/sensor.yaml").read_text().split("\n", 1)[1])["T_BS"]["data"])
    baseline = np.linalg.norm(t0.reshape(4, 4)[:3, 3] - t1.reshape(4, 4)[:3, 3])
    assert seq.camera.baseline_m == pytest.approx(baseline, abs=1e-9) and 0.109 < baseline < 0.111
    intr = seq.intrinsics
    assert intr.fx == intr.fy and (intr.width, intr.height) == (752, 480)
    assert open_sequence(clip).camera.baseline_m == seq.camera.baseline_m


def test_rectified_rows_are_epipolar_lines(seq):
    """Matched features lie on the same row after rectification (73-75 % of OpenCV's cross-checked matches
    within 1.5 px on frames 0, 50, 94; the rest are mismatches); the raw pair is 12 px apart (2-3 %)."""
    frame = seq[0]
    rectified = _row_offsets(frame.rgb, frame.right)
    left_raw, right_raw = (cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in seq._files[0])
    raw = _row_offsets(left_raw, right_raw)
    assert len(rectified) > 200 and np.median(rectified) < 0.5 and np.mean(rectified < 1.5) > 0.65
    assert np.median(raw) > 8.0 and np.mean(raw < 1.5) < 0.1


def test_groundtruth_is_the_body_with_the_rectified_camera_mounted(seq):
    gt = sequence_groundtruth(seq)
    assert gt is not None and gt.frame is GroundTruthFrame.BODY
    assert gt.poses.shape[1:] == (4, 4) and gt.timestamps_s[0] <= seq.timestamps_s[0]
    cams = gt.camera_poses()
    np.testing.assert_allclose(cams, gt.poses @ seq.base_T_cam)
    np.testing.assert_allclose(gt.estimate_in_frame(cams), gt.poses, atol=1e-12)
    # the rectified left camera is cam0 turned by the rectifying rotation only: same optical centre
    np.testing.assert_allclose(seq.base_T_cam[:3, 3], seq.cam0.mount[:3, 3])
    turn = seq.cam0.mount[:3, :3].T @ seq.base_T_cam[:3, :3]
    assert 0.0 < np.degrees(np.arccos((np.trace(turn) - 1) / 2)) < 2.0


def test_a_tum_folder_still_opens_as_rgbd(shared_data):
    seq = open_sequence(shared_data / "tum" / "fr1_desk_9")
    assert isinstance(seq, TumSequence)
    gt = sequence_groundtruth(seq)
    assert gt is not None and gt.frame is GroundTruthFrame.CAMERA
    np.testing.assert_array_equal(gt.estimate_in_frame(gt.poses), gt.poses)


def test_orbslam3_nanosecond_tum_files_are_read_in_seconds(clip):
    gt = read_tum_groundtruth(clip / "V101_GT_leftcam_tum.txt")
    assert gt.timestamps_s[0] == pytest.approx(1403715274.312143)


# ------------------------------------------------------------------------------------------ bad input
def _copy_calibration(clip, tmp_path):
    """The clip's lists and calibration (images linked, not copied)."""
    for cam in ("cam0", "cam1"):
        d = tmp_path / "mav0" / cam
        d.mkdir(parents=True)
        shutil.copy(clip / "mav0" / cam / "sensor.yaml", d)
        shutil.copy(clip / "mav0" / cam / "data.csv", d)
        (d / "data").symlink_to(clip / "mav0" / cam / "data")
    return tmp_path


@pytest.mark.parametrize(("old", "new", "message"), [
    ("distortion_model: radial-tangential", "distortion_model: equidistant",
     r"cam1/sensor.yaml: distortion_model must be radial-tangential, got 'equidistant'"),
    ("intrinsics: [457.587", "intrinsics: [-457.587", r"cam1/sensor.yaml: implausible camera"),
    ("rate_hz: 20", "rate_hz: .nan", r"cam1/sensor.yaml: rate_hz must be a finite number, got nan"),
    ("resolution: [752, 480]", "resolution: [752]", r"cam1/sensor.yaml: resolution must be a list of 2 numbers"),
    ("cols: 4", "cols: 3", r"cam1/sensor.yaml: T_BS must be a 4x4 matrix"),
])
def test_bad_calibration_is_one_line_naming_file_key_and_value(clip, tmp_path, old, new, message):
    root = _copy_calibration(clip, tmp_path)
    path = root / "mav0" / "cam1" / "sensor.yaml"
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(DataError, match=message):
        StereoSequence(root)


def test_swapped_cameras_are_not_a_stereo_pair(clip, tmp_path):
    root = _copy_calibration(clip, tmp_path)
    a, b = root / "mav0" / "cam0" / "sensor.yaml", root / "mav0" / "cam1" / "sensor.yaml"
    text_a, text_b = a.read_text(), b.read_text()
    a.write_text(text_b)
    b.write_text(text_a)
    with pytest.raises(DataError, match="cam1 is not to the right of cam0"):
        StereoSequence(root)


@pytest.mark.parametrize(("line", "message"), [
    ("12.5,a.png", r"data.csv:2: the timestamp must be an integer number of nanoseconds, got '12.5'"),
    ("1403715273262142976", r"data.csv:2: expected 'timestamp_ns,filename'"),
    ("nan,a.png", r"data.csv:2: .*nan"),
])
def test_bad_image_lists_name_the_line(tmp_path, line, message):
    path = tmp_path / "data.csv"
    path.write_text(f"#timestamp [ns],filename\n{line}\n")
    with pytest.raises(DataError, match=message):
        read_image_list(path)


def test_a_listed_image_that_is_missing_names_it(clip, tmp_path):
    root = _copy_calibration(clip, tmp_path)
    csv = root / "mav0" / "cam0" / "data.csv"
    csv.write_text(csv.read_text().replace("1403715273262142976.png", "missing.png", 1))
    seq = StereoSequence(root)
    with pytest.raises(DataError, match=r"cannot read image .*missing\.png"):
        seq[0]


def test_sensor_yaml_reader_gives_the_published_calibration(clip):
    cam = read_sensor_yaml(clip / "mav0" / "cam0" / "sensor.yaml")
    assert (cam.intrinsics.fx, cam.intrinsics.cy) == (458.654, 248.375) and cam.rate_hz == 20.0
    np.testing.assert_allclose(cam.distortion, [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05])
