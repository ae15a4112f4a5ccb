"""Write one agent's stereo recording in EuRoC's ASL layout (the layout `euroc.StereoSequence` reads for
real EuRoC data): `mav0/cam{0,1}/data/<ns>.png`, `data.csv`, `sensor.yaml` (T_BS, pinhole intrinsics,
zero radial-tangential distortion: rendered pairs are rectified), `state_groundtruth_estimate0/data.csv`
(the robot base, which is the body, in the world) and `body.yaml`."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from simulator.camera import StereoCamera
from simulator.world.sequence_writer import EPOCH_S

ROOT = "mav0"
# Lossless PNG at zlib level 1 without row filter: as the RGB-D writer's colour images (fast, small enough).
PNG_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_NONE]


def frame_timestamp_ns(index: int, rate_hz: float) -> int:
    """Frame `index`'s timestamp [ns]: EPOCH_S + index / rate_hz, as the RGB-D recordings."""
    return round(EPOCH_S * 1e9) + round(index * 1e9 / rate_hz)


def prepare_stereo_dir(directory: Path) -> None:
    for cam in ("cam0", "cam1"):
        (directory / ROOT / cam / "data").mkdir(parents=True, exist_ok=True)


def write_stereo_frame(directory: Path, timestamp_ns: int, left: np.ndarray, right: np.ndarray) -> None:
    """One pair: grey (H, W) or RGB (H, W, 3) uint8 images -> cam0/data/<ns>.png, cam1/data/<ns>.png."""
    for cam, image in (("cam0", left), ("cam1", right)):
        bgr = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
        ok, buf = cv2.imencode(".png", bgr, PNG_PARAMS)
        if not ok:
            raise OSError(f"cannot encode frame {timestamp_ns} of {cam}")
        (directory / ROOT / cam / "data" / f"{timestamp_ns}.png").write_bytes(buf.tobytes())


def _sensor_yaml(comment: str, body_T_cam: np.ndarray, camera: StereoCamera, rate_hz: float) -> str:
    k = camera.intrinsics
    data = {
        "sensor_type": "camera",
        "comment": comment,
        "T_BS": {"cols": 4, "rows": 4, "data": [float(v) for v in np.asarray(body_T_cam).reshape(-1)]},
        "rate_hz": float(rate_hz),
        "resolution": [int(k.width), int(k.height)],
        "camera_model": "pinhole",
        "intrinsics": [float(k.fx), float(k.fy), float(k.cx), float(k.cy)],
        "distortion_model": "radial-tangential",
        "distortion_coefficients": [0.0, 0.0, 0.0, 0.0],
    }
    return "%YAML:1.0\n" + yaml.safe_dump(data, sort_keys=False)


def write_stereo_index(
    directory: Path,
    timestamps_ns: list[int],
    world_T_body: np.ndarray,
    body_T_left: np.ndarray,
    camera: StereoCamera,
    rate_hz: float,
    title: str,
) -> None:
    """data.csv and sensor.yaml of both cameras, the body's ground truth and body.yaml."""
    if len(timestamps_ns) != len(world_T_body):
        raise ValueError(f"{len(timestamps_ns)} timestamps but {len(world_T_body)} poses")
    root = directory / ROOT
    left_T_right = np.eye(4)
    left_T_right[0, 3] = camera.baseline_m
    for cam, mount in (("cam0", body_T_left), ("cam1", body_T_left @ left_T_right)):
        lines = ["#timestamp [ns],filename", *(f"{t},{t}.png" for t in timestamps_ns)]
        (root / cam / "data.csv").write_text("\n".join(lines) + "\n")
        (root / cam / "sensor.yaml").write_text(_sensor_yaml(f"{title} {cam}, rendered by slamsim", mount, camera,
                                                             rate_hz))
    q = Rotation.from_matrix(world_T_body[:, :3, :3]).as_quat()  # x y z w
    q[q[:, 3] < 0] *= -1.0
    rows = [
        f"{t},{p[0]:.9f},{p[1]:.9f},{p[2]:.9f},{w:.9f},{x:.9f},{y:.9f},{z:.9f}"
        for t, p, (x, y, z, w) in zip(timestamps_ns, world_T_body[:, :3, 3], q, strict=True)
    ]
    gt = root / "state_groundtruth_estimate0"
    gt.mkdir(parents=True, exist_ok=True)
    header = "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z []"
    (gt / "data.csv").write_text("\n".join([header, *rows]) + "\n")
    (root / "body.yaml").write_text(f"%YAML:1.0\ncomment: {title} (the robot base), rendered by slamsim\n")
