"""Reader of stereo sequences in the EuRoC MAV ASL layout (real EuRoC data and rendered stereo rigs).

A sequence folder holds `mav0/` (or is `mav0/` itself) with

- `cam0/`, `cam1/`: `data.csv` (`#timestamp [ns],filename`), `data/<timestamp>.png` (8-bit grey or colour)
  and `sensor.yaml` (OpenCV YAML: `T_BS` 4x4 sensor-to-body, `rate_hz`, `resolution [w, h]`,
  `camera_model: pinhole`, `intrinsics [fu, fv, cu, cv]`, `distortion_model: radial-tangential`,
  `distortion_coefficients [k1, k2, p1, p2]`),
- `state_groundtruth_estimate0/data.csv` (optional): the body's poses, `timestamp [ns], p, q_wxyz, ...`.

Frames are the timestamps present in both cameras' lists (EuRoC's cameras are hardware-synchronised: the
same nanosecond stamp). Both images are rectified once per frame with the maps of OpenCV's
`stereoRectify` (zero disparity at infinity, alpha 0: only valid pixels) and `initUndistortRectifyMap`;
a pair that is already rectified (no distortion, same intrinsics, the right camera only along the left
camera's x axis: rendered rigs) is used as it is. The tracked camera is the rectified left one: its
intrinsics, the baseline and its pose in the body (`base_T_cam`, T_BS of cam0 times the rectifying
rotation) come from the calibration alone.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from simulator.camera import CameraIntrinsics, CameraType, StereoCamera
from simulator.errors import DataError
from simulator.input_files import finite_numbers, read_opencv_yaml, text_lines
from simulator.world.groundtruth import GroundTruth, read_asl_groundtruth

log = logging.getLogger(__name__)

RECTIFIED_TOLERANCE = 1e-9  # rotation entries, y/z offsets [m], distortion: below this a pair is rectified
GROUNDTRUTH_CSV = Path("state_groundtruth_estimate0") / "data.csv"


@dataclass(frozen=True)
class AslCamera:
    """One `sensor.yaml`: a pinhole camera with radial-tangential distortion, mounted at `body_T_cam`."""

    intrinsics: CameraIntrinsics
    distortion: np.ndarray  # (4,) k1 k2 p1 p2
    mount: np.ndarray  # (4, 4) T_BS: body_T_cam
    rate_hz: float


def _numbers(path: Path, data: dict[str, Any], key: str, count: int) -> np.ndarray:
    value = data.get(key)
    if not isinstance(value, list) or len(value) != count or not all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in value
    ):
        raise DataError(f"{path}: {key} must be a list of {count} numbers, got {str(value)[:80]}")
    return np.array(value, dtype=np.float64)


def read_sensor_yaml(path: Path) -> AslCamera:
    """A camera's `sensor.yaml` (errors name the file, the key and the value)."""
    data = read_opencv_yaml(path, error=DataError)
    for key, want in (("camera_model", "pinhole"), ("distortion_model", "radial-tangential")):
        if data.get(key) != want:
            raise DataError(f"{path}: {key} must be {want}, got {data.get(key)!r}")
    t_bs = data.get("T_BS")
    if not isinstance(t_bs, dict) or t_bs.get("rows") != 4 or t_bs.get("cols") != 4:
        raise DataError(f"{path}: T_BS must be a 4x4 matrix (rows: 4, cols: 4, data: [16 numbers])")
    body_T_cam = _numbers(path, t_bs, "data", 16).reshape(4, 4)
    rotation = body_T_cam[:3, :3]
    if np.abs(rotation @ rotation.T - np.eye(3)).max() > 1e-6 or np.abs(body_T_cam[3] - (0, 0, 0, 1)).max() > 1e-9:
        raise DataError(f"{path}: T_BS is not a rigid transform")
    width, height = (int(v) for v in _numbers(path, data, "resolution", 2))
    fu, fv, cu, cv = _numbers(path, data, "intrinsics", 4)
    if not (width > 0 and height > 0 and fu > 0 and fv > 0):
        raise DataError(f"{path}: implausible camera: resolution {width}x{height}, focal lengths {fu}, {fv}")
    rate = data.get("rate_hz")
    if isinstance(rate, bool) or not isinstance(rate, int | float) or not rate > 0:
        raise DataError(f"{path}: rate_hz must be a positive number, got {rate!r}")
    distortion = _numbers(path, data, "distortion_coefficients", 4)
    return AslCamera(CameraIntrinsics(fu, fv, cu, cv, width, height), distortion, body_T_cam, float(rate))


def read_image_list(path: Path) -> dict[int, str]:
    """`data.csv` of a camera: timestamp [ns] -> file name (under `data/`)."""
    entries: dict[int, str] = {}
    for n, line in text_lines(path, error=DataError, max_bytes=2**28, comment="#"):
        fields = [f.strip() for f in line.split(",")]
        if len(fields) != 2 or not fields[1]:
            raise DataError(f"{path}:{n}: expected 'timestamp_ns,filename', got {line[:60]!r}")
        stamp = finite_numbers(fields[:1], f"{path}:{n}", "a timestamp in nanoseconds", error=DataError)[0]
        if not fields[0].isdigit():
            raise DataError(f"{path}:{n}: the timestamp must be an integer number of nanoseconds, got {fields[0]!r}")
        if int(fields[0]) in entries:
            raise DataError(f"{path}:{n}: timestamp {int(stamp)} is listed twice")
        entries[int(fields[0])] = fields[1]
    if not entries:
        raise DataError(f"{path}: lists no images")
    return entries


@dataclass(frozen=True)
class Rectification:
    camera: StereoCamera  # the rectified pair
    left_mount: np.ndarray  # (4, 4) the rectified left camera in the body (body_T_left)
    maps: tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]] | None  # None: already rectified


def rectify(left: AslCamera, right: AslCamera) -> Rectification:
    """Rectifying maps of a calibrated pair (OpenCV stereoRectify, CALIB_ZERO_DISPARITY, alpha 0)."""
    if (left.intrinsics.width, left.intrinsics.height) != (right.intrinsics.width, right.intrinsics.height):
        raise DataError("cam0 and cam1 have different resolutions")
    right_T_left = np.linalg.inv(right.mount) @ left.mount  # x_right = R x_left + t
    R, t = right_T_left[:3, :3], right_T_left[:3, 3]
    if t[0] >= 0:
        raise DataError(f"cam1 is not to the right of cam0 (offset {t.round(4).tolist()} m in cam1): not a stereo pair")
    tol = RECTIFIED_TOLERANCE
    if (
        np.abs(R - np.eye(3)).max() < tol and np.abs(t[1:]).max() < tol and np.abs(left.distortion).max() < tol
        and np.abs(right.distortion).max() < tol and left.intrinsics == right.intrinsics
    ):
        return Rectification(StereoCamera(left.intrinsics, float(-t[0])), left.mount.copy(), None)
    size = (left.intrinsics.width, left.intrinsics.height)
    R1, R2, P1, P2, _, _, _ = cv2.stereoRectify(
        left.intrinsics.matrix, left.distortion, right.intrinsics.matrix, right.distortion, size, R, t.reshape(3, 1),
        flags=cv2.CALIB_ZERO_DISPARITY, alpha=0,
    )
    maps = (
        cv2.initUndistortRectifyMap(left.intrinsics.matrix, left.distortion, R1, P1, size, cv2.CV_16SC2),
        cv2.initUndistortRectifyMap(right.intrinsics.matrix, right.distortion, R2, P2, size, cv2.CV_16SC2),
    )
    intrinsics = CameraIntrinsics(float(P1[0, 0]), float(P1[1, 1]), float(P1[0, 2]), float(P1[1, 2]), *size)
    left_T_rect = np.eye(4)
    left_T_rect[:3, :3] = R1.T  # x_rect = R1 x_left
    return Rectification(StereoCamera(intrinsics, float(-P2[0, 3] / P2[0, 0])), left.mount @ left_T_rect, maps)


@dataclass
class StereoFrame:
    index: int
    timestamp_s: float
    rgb: np.ndarray  # the rectified left image, (H, W) grey or (H, W, 3) RGB, uint8
    right: np.ndarray  # the rectified right image, same shape
    depth_m: None = None  # a stereo camera measures no depth image


def asl_root(directory: Path) -> Path | None:
    """The `mav0` folder of an ASL-layout sequence (the folder itself or its `mav0/`), or None."""
    for root in (Path(directory) / "mav0", Path(directory)):
        if (root / "cam0" / "data.csv").is_file() and (root / "cam1" / "data.csv").is_file():
            return root
    return None


class StereoSequence:
    """An ASL-layout stereo sequence: rectified frames, the rectified camera, its mount and ground truth."""

    camera_type = CameraType.STEREO
    distortion = None  # frames are rectified: an ideal pinhole
    rolling_shutter_readout_s = 0.0  # EuRoC's MT9V034 and rendered cameras are global shutter

    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)
        root = asl_root(self.directory)
        if root is None:
            raise DataError(f"{self.directory}: no mav0/cam0/data.csv and mav0/cam1/data.csv (not an ASL-layout "
                            "stereo sequence)")
        self.root = root
        self.cam0 = read_sensor_yaml(root / "cam0" / "sensor.yaml")
        self.cam1 = read_sensor_yaml(root / "cam1" / "sensor.yaml")
        self.rectification = rectify(self.cam0, self.cam1)
        self.camera: StereoCamera = self.rectification.camera
        self.intrinsics: CameraIntrinsics = self.camera.intrinsics
        self.base_T_cam: np.ndarray = self.rectification.left_mount
        left, right = read_image_list(root / "cam0" / "data.csv"), read_image_list(root / "cam1" / "data.csv")
        stamps = sorted(set(left) & set(right))
        if not stamps:
            raise DataError(f"{root}: cam0 and cam1 share no timestamp")
        self._stamps_ns = stamps
        self._files = [(root / "cam0" / "data" / left[t], root / "cam1" / "data" / right[t]) for t in stamps]
        log.debug("%s: %d stereo pairs (cam0 lists %d, cam1 %d)", self.directory, len(stamps), len(left), len(right))

    @property
    def name(self) -> str:
        return self.directory.name if self.directory.name != "mav0" else self.directory.parent.name

    @property
    def timestamps_s(self) -> np.ndarray:
        return np.array(self._stamps_ns, dtype=np.float64) / 1e9

    @property
    def groundtruth_path(self) -> Path | None:
        path = self.root / GROUNDTRUTH_CSV
        return path if path.is_file() else None

    def groundtruth(self) -> GroundTruth | None:
        """The body's ground truth with the tracked (rectified left) camera's mount, if the sequence has it."""
        path = self.groundtruth_path
        return None if path is None else read_asl_groundtruth(path, self.base_T_cam)

    def __len__(self) -> int:
        return len(self._stamps_ns)

    def _read(self, path: Path) -> np.ndarray:
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if image is None:
            raise DataError(f"cannot read image {path}")
        if image.dtype != np.uint8 or image.ndim not in (2, 3):
            raise DataError(f"{path}: expected an 8-bit grey or colour image, got {image.dtype} {image.shape}")
        if image.shape[:2] != (self.intrinsics.height, self.intrinsics.width):
            raise DataError(f"{path}: image is {image.shape[1]}x{image.shape[0]}, sensor.yaml says "
                            f"{self.intrinsics.width}x{self.intrinsics.height}")
        return image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2RGB)

    def __getitem__(self, index: int) -> StereoFrame:
        if not -len(self) <= index < len(self):
            raise IndexError(f"frame index {index} out of range for {len(self)} frames")
        index %= len(self)
        left_path, right_path = self._files[index]
        left, right = self._read(left_path), self._read(right_path)
        if left.shape != right.shape:
            raise DataError(f"{right_path}: shape {right.shape} differs from cam0's {left.shape}")
        maps = self.rectification.maps
        if maps is not None:
            left = cv2.remap(left, *maps[0], cv2.INTER_LINEAR)
            right = cv2.remap(right, *maps[1], cv2.INTER_LINEAR)
        return StereoFrame(index, self._stamps_ns[index] / 1e9, left, right)

    def __iter__(self) -> Iterator[StereoFrame]:
        for i in range(len(self)):
            yield self[i]
