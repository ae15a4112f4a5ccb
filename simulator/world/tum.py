"""Reader of TUM RGB-D layout sequences (real TUM data and rendered ones) and TUM trajectory files.

A sequence directory holds

- `rgb/*.png` (8-bit colour) and `depth/*.png` (16-bit, metres = value / depth_factor, 0 = no reading),
- `rgb.txt`, `depth.txt`: `timestamp filename` lines, `#` comments (TUM writes 3 header lines),
- `groundtruth.txt` (optional): TUM trajectory `timestamp tx ty tz qx qy qz qw`,
- `camera.yaml` (optional): fx, fy, cx, cy, width, height, depth_factor, an optional 4x4 `base_T_cam`
  (camera mount on the robot base), optional OpenCV `distortion` coefficients and an optional
  `rolling_shutter_readout_s` (first-to-last row readout time; 0 or absent = global shutter).

Intrinsics: an explicit argument wins (with `distortion` as given, default none); else `camera.yaml`;
else TUM's fr1 calibration and distortion for fr1 sequences (recognised by name or by the `rgb.txt`
header), with TUM's published fr1 distortion and the Kinect's rolling-shutter readout (camera spec); else TUM's
default 525/525/319.5/239.5 pinhole.

RGB and depth images are paired exactly as TUM's `associate.py` does it: every (rgb, depth) pair whose
timestamps differ by less than `max_difference_s` (0.02 s) is a candidate, candidates are taken greedily
in order of increasing difference, each timestamp is used at most once, and the pairs come out sorted
by RGB timestamp. A frame's timestamp is its RGB (image acquisition) timestamp.

Frames are loaded lazily: `sequence[i]` reads two PNG files; nothing is cached.
"""

from __future__ import annotations

import bisect
import logging
import math
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from simulator.camera import KINECT_V1_RGB_READOUT_S, TUM_DEFAULT, TUM_FR1, CameraIntrinsics, CameraType
from simulator.errors import DataError
from simulator.input_files import read_text, read_yaml

log = logging.getLogger(__name__)

MAX_DIFFERENCE_S = 0.02  # associate.py default
# TUM's published fr1 RGB distortion (OpenCV k1 k2 p1 p2 k3); the images are not undistorted.
TUM_FR1_DISTORTION = (0.262383, -0.953104, -0.005358, 0.002628, 1.163314)
# Rolling-shutter readout (first to last row) of the Kinect v1 RGB camera of fr1 [s]: the camera's spec
# (simulator.camera), not a value fitted to a sequence.
TUM_FR1_ROLLING_SHUTTER_S = KINECT_V1_RGB_READOUT_S
_CAMERA_KEYS = ("fx", "fy", "cx", "cy", "width", "height")


def read_file_list(path: Path) -> dict[float, list[str]]:
    """Parse a TUM list file (`rgb.txt`, `depth.txt`, `groundtruth.txt`) as associate.py does.

    Commas and tabs count as spaces, `#` lines are skipped, and each line maps its float timestamp to
    the remaining fields.
    """
    text = read_text(path, error=DataError, max_bytes=MAX_LIST_BYTES)  # UTF-8, a regular file (input_files)
    entries: dict[float, list[str]] = {}
    for lineno, line in enumerate(text.replace(",", " ").replace("\t", " ").splitlines(), start=1):
        if not line or line[0] == "#":
            continue
        fields = line.split()
        if len(fields) < 2:
            continue
        try:
            stamp = float(fields[0])
        except ValueError as exc:
            raise DataError(f"{path}:{lineno}: bad timestamp {fields[0]!r}") from exc
        if not math.isfinite(stamp):
            raise DataError(f"{path}:{lineno}: the timestamp must be a finite number, got {fields[0]!r}")
        entries[stamp] = fields[1:]
    return entries


def associate(
    first: Sequence[float], second: Sequence[float], offset_s: float = 0.0, max_difference_s: float = MAX_DIFFERENCE_S
) -> list[tuple[float, float]]:
    """One-to-one nearest-timestamp association, identical in result to TUM's `associate.py`.

    Candidates are pairs with |a - (b + offset)| < max_difference; they are accepted greedily by
    (difference, a, b) and the matches are returned sorted. Only pairs inside the window are formed
    (a sorted search), so long sequences cost O(N log N) rather than O(N·M).
    """
    second_sorted = sorted(set(second))
    shifted = [b + offset_s for b in second_sorted]
    candidates: list[tuple[float, float, float]] = []
    for a in sorted(set(first)):
        lo = bisect.bisect_left(shifted, a - max_difference_s)
        hi = bisect.bisect_right(shifted, a + max_difference_s)
        for j in range(lo, hi):
            diff = abs(a - shifted[j])
            if diff < max_difference_s:
                candidates.append((diff, a, second_sorted[j]))
    candidates.sort()
    used_a: set[float] = set()
    used_b: set[float] = set()
    matches: list[tuple[float, float]] = []
    for _, a, b in candidates:
        if a in used_a or b in used_b:
            continue
        used_a.add(a)
        used_b.add(b)
        matches.append((a, b))
    matches.sort()
    return matches


@dataclass(frozen=True)
class FrameRef:
    """Where one associated RGB-D frame lives on disk."""

    timestamp_s: float  # RGB acquisition time
    depth_timestamp_s: float
    rgb_path: Path
    depth_path: Path


@dataclass
class RgbdFrame:
    index: int
    timestamp_s: float
    rgb: np.ndarray  # (H, W, 3) uint8, RGB channel order
    depth_m: np.ndarray  # (H, W) float32 metres, 0 = no reading


def _intrinsics_from_yaml(path: Path) -> tuple[CameraIntrinsics, np.ndarray | None, np.ndarray | None, float]:
    data = read_yaml(path, error=DataError)  # bounded, UTF-8, no NaN / inf intrinsics (input_files)
    if not isinstance(data, dict):
        raise DataError(f"{path}: expected a mapping, got {type(data).__name__}")
    missing = [k for k in _CAMERA_KEYS if k not in data]
    if missing:
        raise DataError(f"{path}: missing keys {', '.join(missing)}")
    try:
        intr = CameraIntrinsics(
            fx=float(data["fx"]),
            fy=float(data["fy"]),
            cx=float(data["cx"]),
            cy=float(data["cy"]),
            width=int(data["width"]),
            height=int(data["height"]),
            depth_factor=float(data.get("depth_factor", TUM_DEFAULT.depth_factor)),
        )
    except (TypeError, ValueError) as exc:
        raise DataError(f"{path}: bad intrinsics value: {exc}") from exc
    base_T_cam = None
    if data.get("base_T_cam") is not None:
        base_T_cam = np.asarray(data["base_T_cam"], dtype=np.float64)
        if base_T_cam.shape != (4, 4):
            raise DataError(f"{path}: base_T_cam must be 4x4, got shape {base_T_cam.shape}")
    distortion = None
    if data.get("distortion") is not None:
        distortion = np.asarray(data["distortion"], dtype=np.float64).reshape(-1)
        if len(distortion) not in (4, 5, 8):
            raise DataError(f"{path}: distortion must have 4, 5 or 8 coefficients, got {len(distortion)}")
    readout = float(data.get("rolling_shutter_readout_s", 0.0) or 0.0)
    if readout < 0:
        raise DataError(f"{path}: rolling_shutter_readout_s must be >= 0, got {readout}")
    return intr, base_T_cam, distortion, readout


def _is_fr1(directory: Path) -> bool:
    if re.search(r"(fr1|freiburg1)", directory.name):
        return True
    rgb_txt = directory / "rgb.txt"
    try:
        with rgb_txt.open() as fh:
            head = "".join(fh.readline() for _ in range(3))
    except OSError:
        return False
    return "freiburg1" in head


MAX_LIST_BYTES = 256 * 2**20  # rgb.txt, depth.txt, groundtruth.txt


class TumSequence:
    """A TUM RGB-D layout sequence: associated frames, intrinsics, optional groundtruth and mount."""

    camera_type = CameraType.RGBD

    def __init__(
        self,
        directory: str | Path,
        intrinsics: CameraIntrinsics | None = None,
        max_difference_s: float = MAX_DIFFERENCE_S,
        distortion: np.ndarray | None = None,
    ) -> None:
        self.directory = Path(directory)
        if not self.directory.is_dir():
            raise DataError(f"sequence directory not found: {self.directory}")
        for name in ("rgb.txt", "depth.txt"):
            if not (self.directory / name).is_file():
                raise DataError(f"{self.directory}: missing {name} (not a TUM RGB-D layout sequence)")
        rgb = read_file_list(self.directory / "rgb.txt")
        depth = read_file_list(self.directory / "depth.txt")
        pairs = associate(list(rgb), list(depth), 0.0, max_difference_s)
        if not pairs:
            raise DataError(f"{self.directory}: no RGB and depth timestamps within {max_difference_s} s")
        self.frames: list[FrameRef] = [
            FrameRef(a, b, self.directory / rgb[a][0], self.directory / depth[b][0]) for a, b in pairs
        ]
        self.base_T_cam: np.ndarray | None = None
        self.distortion: np.ndarray | None = None  # OpenCV coefficients of the RGB camera, None = pinhole
        self.rolling_shutter_readout_s = 0.0  # 0 = global shutter (rendered data)
        camera_yaml = self.directory / "camera.yaml"
        if camera_yaml.is_file():
            file_intr, self.base_T_cam, self.distortion, self.rolling_shutter_readout_s = _intrinsics_from_yaml(
                camera_yaml
            )
        elif _is_fr1(self.directory):
            file_intr = TUM_FR1
            self.distortion = np.array(TUM_FR1_DISTORTION)
            self.rolling_shutter_readout_s = TUM_FR1_ROLLING_SHUTTER_S
        else:
            file_intr = TUM_DEFAULT
        if intrinsics is not None:
            self.intrinsics: CameraIntrinsics = intrinsics
            self.distortion = distortion
        else:
            self.intrinsics = file_intr
            if distortion is not None:
                self.distortion = distortion
        log.debug("%s: %d associated frames", self.directory, len(self.frames))

    @property
    def name(self) -> str:
        return self.directory.name

    @property
    def groundtruth_path(self) -> Path | None:
        path = self.directory / "groundtruth.txt"
        return path if path.is_file() else None

    @property
    def timestamps_s(self) -> np.ndarray:
        return np.array([f.timestamp_s for f in self.frames])

    def __len__(self) -> int:
        return len(self.frames)

    def __getitem__(self, index: int) -> RgbdFrame:
        if not -len(self.frames) <= index < len(self.frames):
            raise IndexError(f"frame index {index} out of range for {len(self.frames)} frames")
        index %= len(self.frames)
        ref = self.frames[index]
        bgr = cv2.imread(str(ref.rgb_path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise DataError(f"cannot read RGB image {ref.rgb_path}")
        raw_depth = cv2.imread(str(ref.depth_path), cv2.IMREAD_UNCHANGED)
        if raw_depth is None:
            raise DataError(f"cannot read depth image {ref.depth_path}")
        if raw_depth.ndim != 2 or raw_depth.dtype != np.uint16:
            raise DataError(f"{ref.depth_path}: expected 16-bit single-channel depth, got {raw_depth.dtype}")
        if raw_depth.shape != bgr.shape[:2]:
            raise DataError(f"{ref.depth_path}: depth shape {raw_depth.shape} != RGB shape {bgr.shape[:2]}")
        depth_m = raw_depth.astype(np.float32) * np.float32(1.0 / self.intrinsics.depth_factor)
        return RgbdFrame(index, ref.timestamp_s, cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), depth_m)

    def __iter__(self) -> Iterator[RgbdFrame]:
        for i in range(len(self.frames)):
            yield self[i]


def read_tum_trajectory(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a TUM trajectory file -> (timestamps (N,), poses (N, 4, 4) camera-to-world)."""
    entries = read_file_list(Path(path))
    stamps = sorted(entries)
    poses = np.empty((len(stamps), 4, 4))
    for i, t in enumerate(stamps):
        fields = entries[t]
        if len(fields) != 7:
            raise DataError(f"{path}: line for t={t} has {len(fields) + 1} fields, expected 8")
        try:
            values = [float(v) for v in fields]
        except ValueError as exc:
            raise DataError(f"{path}: bad number near t={t}: {exc}") from exc
        poses[i] = np.eye(4)
        poses[i, :3, :3] = Rotation.from_quat(values[3:7]).as_matrix()  # scipy order = TUM (x y z w)
        poses[i, :3, 3] = values[:3]
    return np.array(stamps), poses


def format_tum_line(timestamp_s: float, pose: np.ndarray) -> str:
    q = Rotation.from_matrix(pose[:3, :3]).as_quat()
    if q[3] < 0:
        q = -q
    t = pose[:3, 3]
    return f"{timestamp_s:.6f} {t[0]:.7f} {t[1]:.7f} {t[2]:.7f} {q[0]:.7f} {q[1]:.7f} {q[2]:.7f} {q[3]:.7f}"


def write_tum_trajectory(path: str | Path, timestamps_s: Sequence[float] | np.ndarray, poses: np.ndarray) -> None:
    """Write poses (N, 4, 4) camera-to-world as a TUM trajectory `timestamp tx ty tz qx qy qz qw`."""
    if len(timestamps_s) != len(poses):
        raise ValueError(f"{len(timestamps_s)} timestamps but {len(poses)} poses")
    lines = ["# timestamp tx ty tz qx qy qz qw"]
    lines += [format_tum_line(float(t), p) for t, p in zip(timestamps_s, poses, strict=True)]
    Path(path).write_text("\n".join(lines) + "\n")
