"""Write one agent's recording in the TUM RGB-D layout (the same layout the reader takes for real
TUM sequences): `rgb/`, `depth/`, `rgb.txt`, `depth.txt`, `groundtruth.txt`, `camera.yaml`."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from simulator.slam.camera import CameraIntrinsics

EPOCH_S = 1000.0  # timestamp of frame 0
# Fast lossless PNG settings (measured on rendered frames: ~3x faster than the defaults, similar size).
RGB_PNG_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_NONE]
DEPTH_PNG_PARAMS = [
    cv2.IMWRITE_PNG_COMPRESSION,
    1,
    cv2.IMWRITE_PNG_FILTER,
    cv2.IMWRITE_PNG_FILTER_SUB,
    cv2.IMWRITE_PNG_STRATEGY,
    cv2.IMWRITE_PNG_STRATEGY_RLE,
]


def frame_timestamp(index: int, rate_hz: float) -> str:
    """The TUM timestamp string of frame `index` (6 decimals, also its file name)."""
    return f"{EPOCH_S + index / rate_hz:.6f}"


def tum_pose_line(timestamp: str, world_T_cam: np.ndarray) -> str:
    """`timestamp tx ty tz qx qy qz qw` (Hamilton quaternion, scalar last, qw >= 0)."""
    q = Rotation.from_matrix(world_T_cam[:3, :3]).as_quat()
    if q[3] < 0.0:
        q = -q
    t = world_T_cam[:3, 3]
    vals = [*t, *q]
    return timestamp + " " + " ".join(f"{v:.7f}" for v in vals)


class SequenceWriter:
    """Collects frames into `directory`; `finish()` writes the index files and the camera."""

    def __init__(
        self, directory: Path, intrinsics: CameraIntrinsics, base_T_cam: np.ndarray, title: str
    ) -> None:
        self.directory = directory
        self.intrinsics = intrinsics
        self.base_T_cam = base_T_cam
        self.title = title
        (directory / "rgb").mkdir(parents=True, exist_ok=True)
        (directory / "depth").mkdir(parents=True, exist_ok=True)
        self._rgb: list[str] = []
        self._depth: list[str] = []
        self._gt: list[str] = []

    def add(self, timestamp: str, rgb: np.ndarray, depth_u16: np.ndarray, world_T_cam: np.ndarray) -> None:
        """One frame: RGB uint8 (H, W, 3) in RGB order, depth uint16 (H, W), camera-to-world pose."""
        if depth_u16.dtype != np.uint16:
            raise TypeError(f"depth must be uint16, got {depth_u16.dtype}")
        rgb_name, depth_name = f"rgb/{timestamp}.png", f"depth/{timestamp}.png"
        _imwrite(self.directory / rgb_name, cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), RGB_PNG_PARAMS)
        _imwrite(self.directory / depth_name, depth_u16, DEPTH_PNG_PARAMS)
        self._rgb.append(f"{timestamp} {rgb_name}")
        self._depth.append(f"{timestamp} {depth_name}")
        self._gt.append(tum_pose_line(timestamp, world_T_cam))

    def finish(self) -> int:
        """Write rgb.txt, depth.txt, groundtruth.txt and camera.yaml; returns the frame count."""
        d, t = self.directory, self.title
        _write_list(
            d / "rgb.txt",
            [f"# color images of {t}", "# file: rendered by slamsim", "# timestamp filename"],
            self._rgb,
        )
        _write_list(
            d / "depth.txt",
            [f"# depth maps of {t}", "# file: rendered by slamsim", "# timestamp filename"],
            self._depth,
        )
        _write_list(
            d / "groundtruth.txt",
            [
                f"# ground truth trajectory of {t}",
                "# camera optical frame (x right, y down, z forward) in the world frame (z up)",
                "# timestamp tx ty tz qx qy qz qw",
            ],
            self._gt,
        )
        k = self.intrinsics
        camera = {
            "fx": float(k.fx),
            "fy": float(k.fy),
            "cx": float(k.cx),
            "cy": float(k.cy),
            "width": int(k.width),
            "height": int(k.height),
            "depth_factor": float(k.depth_factor),
            "base_T_cam": [[round(float(v), 12) for v in row] for row in self.base_T_cam],
        }
        (d / "camera.yaml").write_text(yaml.safe_dump(camera, sort_keys=False))
        return len(self._rgb)


def _imwrite(path: Path, image: np.ndarray, params: list[int]) -> None:
    ok, buf = cv2.imencode(".png", image, params)
    if not ok:
        raise OSError(f"cannot encode {path}")
    path.write_bytes(buf.tobytes())


def _write_list(path: Path, header: list[str], lines: list[str]) -> None:
    path.write_text("\n".join([*header, *lines]) + "\n")
