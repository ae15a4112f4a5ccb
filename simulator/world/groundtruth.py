"""Ground-truth trajectories and the frame they are given in (the camera, or a body carrying it).

TUM sequences give the camera's trajectory; EuRoC gives the body's (the IMU, `state_groundtruth_estimate0`),
with every camera's pose in the body (`T_BS` of its sensor.yaml). An estimate of the camera is scored in
the ground truth's own frame: moved onto the body through the (known, fixed) camera mount, never the other
way round, so the ground truth is used as published.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from simulator.errors import DataError
from simulator.input_files import finite_numbers, text_lines

NS_PER_S = 1e9
_NS_TIMESTAMPS_ABOVE = 1e12  # a TUM file with timestamps this large holds nanoseconds (ORB-SLAM3's EuRoC files)


class GroundTruthFrame(StrEnum):
    CAMERA = "camera"  # the tracked camera's optical frame
    BODY = "body"  # a body the camera is mounted on (EuRoC: the IMU)


@dataclass(frozen=True)
class GroundTruth:
    timestamps_s: np.ndarray  # (N,)
    poses: np.ndarray  # (N, 4, 4) frame-to-world
    frame: GroundTruthFrame
    camera_mount: np.ndarray  # (4, 4) body_T_cam of the tracked camera (identity for camera-frame ground truth)
    source: Path

    def estimate_in_frame(self, world_T_cam: np.ndarray) -> np.ndarray:
        """Camera-to-world estimates (N, 4, 4) -> estimates of this ground truth's frame."""
        poses = np.asarray(world_T_cam, dtype=np.float64)
        if self.frame is GroundTruthFrame.CAMERA:
            return poses
        return poses @ np.linalg.inv(self.camera_mount)

    def camera_poses(self) -> np.ndarray:
        """The ground truth as camera-to-world poses (body poses times the mount)."""
        if self.frame is GroundTruthFrame.CAMERA:
            return self.poses
        return self.poses @ self.camera_mount


def pose_matrix(xyz: np.ndarray, quat_xyzw: np.ndarray) -> np.ndarray:
    """(N, 3) positions and (N, 4) unit quaternions (x y z w) -> (N, 4, 4)."""
    poses = np.tile(np.eye(4), (len(xyz), 1, 1))
    poses[:, :3, :3] = Rotation.from_quat(quat_xyzw).as_matrix()
    poses[:, :3, 3] = xyz
    return poses


def _rows(path: Path, columns: int, delimiter: str | None, what: str) -> np.ndarray:
    rows = []
    for n, line in text_lines(path, error=DataError, max_bytes=2**30, comment="#"):
        fields = line.replace(",", " ").split() if delimiter == "," else line.split()
        if len(fields) < columns:
            raise DataError(f"{path}:{n}: expected {what} ({columns} numbers), got {line[:60]!r}")
        rows.append(finite_numbers(fields[:columns], f"{path}:{n}", what, error=DataError))
    if not rows:
        raise DataError(f"{path}: no poses")
    table = np.array(rows)
    if np.any(np.diff(table[:, 0]) <= 0):
        pose = int(np.flatnonzero(np.diff(table[:, 0]) <= 0)[0]) + 2
        raise DataError(f"{path}: timestamps must increase (pose {pose} is not after the one before)")
    return table


def _unit_quaternions(path: Path, quat: np.ndarray) -> np.ndarray:
    norms = np.linalg.norm(quat, axis=1)
    if np.any(np.abs(norms - 1.0) > 1e-3):
        bad = int(np.flatnonzero(np.abs(norms - 1.0) > 1e-3)[0])
        raise DataError(f"{path}: pose {bad + 1} has a quaternion of norm {norms[bad]:.4f}, not 1")
    return quat / norms[:, None]


def read_tum_groundtruth(path: Path, frame: GroundTruthFrame = GroundTruthFrame.CAMERA,
                         body_T_cam: np.ndarray | None = None) -> GroundTruth:
    """A TUM trajectory `timestamp tx ty tz qx qy qz qw`; timestamps in seconds, or in nanoseconds (as in
    ORB-SLAM3's EuRoC ground-truth files), recognised by their size."""
    table = _rows(Path(path), 8, None, "timestamp tx ty tz qx qy qz qw")
    stamps = table[:, 0] / NS_PER_S if table[0, 0] > _NS_TIMESTAMPS_ABOVE else table[:, 0]
    poses = pose_matrix(table[:, 1:4], _unit_quaternions(Path(path), table[:, 4:8]))
    return GroundTruth(stamps, poses, frame, np.eye(4) if body_T_cam is None else body_T_cam, Path(path))


def read_asl_groundtruth(path: Path, body_T_cam: np.ndarray) -> GroundTruth:
    """EuRoC's `state_groundtruth_estimate0/data.csv`: `timestamp [ns], p_x, p_y, p_z, q_w, q_x, q_y, q_z`
    (further columns, velocity and biases, are ignored) of the body in the world."""
    table = _rows(Path(path), 8, ",", "timestamp_ns, p_xyz, q_wxyz")
    quat = _unit_quaternions(Path(path), table[:, [5, 6, 7, 4]])
    return GroundTruth(table[:, 0] / NS_PER_S, pose_matrix(table[:, 1:4], quat), GroundTruthFrame.BODY,
                       np.asarray(body_T_cam, dtype=np.float64), Path(path))
