"""Write one agent's recording in the TUM RGB-D layout (the same layout the reader takes for real
TUM sequences): `rgb/`, `depth/`, `rgb.txt`, `depth.txt`, `groundtruth.txt`, `camera.yaml`."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from simulator.camera import CameraIntrinsics

EPOCH_S = 1000.0  # timestamp of frame 0
# Lossless PNG settings chosen by measurement on rendered 640x480 frames: colour at zlib level 1 with
# no row filter (~6 ms, ~100 KB, smaller and faster than the defaults); noisy depth is nearly
# incompressible (level 1 took ~15 ms for 600 -> 430 KB), so it is stored uncompressed (~1.5 ms).
RGB_PNG_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_NONE]
DEPTH_PNG_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 0]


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


def prepare_sequence_dir(directory: Path) -> None:
    (directory / "rgb").mkdir(parents=True, exist_ok=True)
    (directory / "depth").mkdir(parents=True, exist_ok=True)


def write_frame(directory: Path, timestamp: str, rgb: np.ndarray, depth_u16: np.ndarray) -> None:
    """One frame's images: RGB uint8 (H, W, 3) in RGB order -> rgb/<t>.png, uint16 depth -> depth/<t>.png."""
    if depth_u16.dtype != np.uint16:
        raise TypeError(f"depth must be uint16, got {depth_u16.dtype}")
    _imwrite(directory / "rgb" / f"{timestamp}.png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), RGB_PNG_PARAMS)
    _imwrite(directory / "depth" / f"{timestamp}.png", depth_u16, DEPTH_PNG_PARAMS)


def write_index(
    directory: Path,
    timestamps: list[str],
    world_T_cam: np.ndarray,
    intrinsics: CameraIntrinsics,
    base_T_cam: np.ndarray,
    title: str,
) -> None:
    """rgb.txt, depth.txt (3 header lines, `timestamp filename`), groundtruth.txt and camera.yaml."""
    if len(timestamps) != len(world_T_cam):
        raise ValueError(f"{len(timestamps)} timestamps but {len(world_T_cam)} poses")
    source = "# file: rendered by slamsim"
    _write_list(
        directory / "rgb.txt",
        [f"# color images of {title}", source, "# timestamp filename"],
        [f"{t} rgb/{t}.png" for t in timestamps],
    )
    _write_list(
        directory / "depth.txt",
        [f"# depth maps of {title}", source, "# timestamp filename"],
        [f"{t} depth/{t}.png" for t in timestamps],
    )
    _write_list(
        directory / "groundtruth.txt",
        [
            f"# ground truth trajectory of {title}",
            "# camera optical frame (x right, y down, z forward) in the world frame (z up)",
            "# timestamp tx ty tz qx qy qz qw",
        ],
        [tum_pose_line(t, pose) for t, pose in zip(timestamps, world_T_cam, strict=True)],
    )
    k = intrinsics
    camera = {
        "fx": float(k.fx),
        "fy": float(k.fy),
        "cx": float(k.cx),
        "cy": float(k.cy),
        "width": int(k.width),
        "height": int(k.height),
        "depth_factor": float(k.depth_factor),
        "base_T_cam": [[round(float(v), 12) for v in row] for row in base_T_cam],
    }
    (directory / "camera.yaml").write_text(yaml.safe_dump(camera, sort_keys=False))


def _imwrite(path: Path, image: np.ndarray, params: list[int]) -> None:
    ok, buf = cv2.imencode(".png", image, params)
    if not ok:
        raise OSError(f"cannot encode {path}")
    path.write_bytes(buf.tobytes())


def _write_list(path: Path, header: list[str], lines: list[str]) -> None:
    path.write_text("\n".join([*header, *lines]) + "\n")
